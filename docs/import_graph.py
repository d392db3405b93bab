"""Import graph of wrinkletk and its command line, drawn from the code, with the import rules checked.

Usage (from the repository root)::

    python docs/import_graph.py            # writes docs/import_graph.png and docs/import_graph_modules.png
    python docs/import_graph.py --no-plot  # only check the rules

It prints every rule violation, one per line, and exits 1 if there is any (0 otherwise).
The rules are those of docs/architecture.md, "Import rules":

1. the two models never import each other (``wrinkletk.fe`` <-> ``wrinkletk.reduced``);
2. the analysis never imports a model (``wrinkletk.analysis`` -> ``wrinkletk.fe`` / ``wrinkletk.reduced``);
3. the library never imports or names the command line (``wrinkletk`` -> ``wrinkletk_cli``,
   including the name ``wrinkletk_cli`` in a docstring, comment or string);
4. no import circle between modules.

Method: every ``.py`` file under ``wrinkletk/`` and ``cli/`` (installed as ``wrinkletk_cli``) is
parsed with :mod:`ast`; every ``import`` and ``from ... import`` anywhere in the file (module
level, inside functions, inside ``try``), and every ``importlib.import_module("...")`` with a
constant name, is an edge from the module to the imported module (``from P import name`` points
at ``P.name`` when that is a module, else at ``P``).  Importing ``a.b.c`` is an edge to ``a.b.c``
only, not to the packages above it.  Edges to modules outside the two packages are ignored.
Circles are the strongly connected components of the module graph (Tarjan).

The pictures: ``import_graph.png`` collapses the modules to their areas (:data:`AREAS`), with
the number of module-level imports on each arrow; ``import_graph_modules.png`` shows every
module, in one column per area, ordered by import depth.  Red arrows break a rule.
"""

from __future__ import annotations

import argparse
import ast
import math
import sys
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# package name -> source folder (pyproject.toml: package-dir)
PACKAGES = {"wrinkletk": "wrinkletk", "wrinkletk_cli": "cli"}

# Area of a module: the first matching prefix.  Top-level library modules not listed under
# another area are the theory level (the physics both models build on).
AREAS = [
    ("wrinkletk_cli", "cli"),
    ("wrinkletk.fe", "fe"),
    ("wrinkletk.reduced", "reduced"),
    ("wrinkletk.analysis", "analysis"),
    ("wrinkletk.sweep", "drivers"),
    ("wrinkletk.results", "results"),
    ("wrinkletk.plotting", "results"),
    ("wrinkletk", "theory"),
]
MODELS = ("fe", "reduced")
AREA_LABELS = {
    "cli": "wrinkletk_cli\n(cli/)",
    "drivers": "wrinkletk.sweep\n(drivers)",
    "fe": "wrinkletk.fe\n(FE model)",
    "reduced": "wrinkletk.reduced\n(reduced model)",
    "results": "wrinkletk.results,\nplotting (Result, files)",
    "analysis": "wrinkletk.analysis",
    "theory": "wrinkletk top level\n(theory level)",
}
# positions of the area picture: on a circle (no arrow passes through a box), the command line on
# top, the theory level at the bottom
_ANGLES = {"cli": 90.0, "drivers": 38.6, "reduced": -12.9, "results": -64.3, "theory": -115.7,
           "analysis": -167.1, "fe": 141.4}
AREA_POS = {a: (math.cos(math.radians(t)), math.sin(math.radians(t))) for a, t in _ANGLES.items()}


def area(module: str) -> str:
    for prefix, name in AREAS:
        if module == prefix or module.startswith(prefix + "."):
            return name
    return "other"


@dataclass
class Graph:
    """Modules (name -> file) and import edges (module -> set of modules), with line numbers."""

    files: dict[str, Path] = field(default_factory=dict)
    edges: dict[str, set[str]] = field(default_factory=lambda: defaultdict(set))
    lines: dict[tuple[str, str], int] = field(default_factory=dict)
    names_cli: dict[str, int] = field(default_factory=dict)  # library module -> line naming the CLI


def module_files(root: Path = ROOT) -> dict[str, Path]:
    """Dotted module name -> file for every .py file of the packages (``pkg/__init__.py`` -> ``pkg``)."""
    out = {}
    for pkg, folder in PACKAGES.items():
        base = root / folder
        for p in sorted(base.rglob("*.py")):
            rel = p.relative_to(base).with_suffix("")
            parts = [pkg, *rel.parts]
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = p
    return out


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    """Absolute name of the ``from`` part of an ImportFrom (relative levels resolved)."""
    if not node.level:
        return node.module or ""
    parts = module.split(".")
    if not is_package:
        parts = parts[:-1]
    parts = parts[: len(parts) - node.level + 1]
    return ".".join(parts + ([node.module] if node.module else []))


def _targets(module: str, is_package: bool, node: ast.AST, known: set[str]) -> list[str]:
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if isinstance(node, ast.ImportFrom):
        base = _resolve(module, is_package, node)
        subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in known]
        return subs + ([base] if len(subs) < len(node.names) else [])
    if (isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", None)) == "import_module"
            and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
        return [node.args[0].value]
    return []


def _known_target(name: str, known: set[str]) -> str | None:
    """The longest known module that ``name`` is or lies in (``a.b.func`` -> ``a.b``)."""
    while name:
        if name in known:
            return name
        name = name.rpartition(".")[0]
    return None


def build_graph(root: Path = ROOT) -> Graph:
    """Parse every module of :data:`PACKAGES` under ``root`` and collect its imports."""
    g = Graph(files=module_files(root))
    known = set(g.files)
    for mod, path in g.files.items():
        src = path.read_text()
        tree = ast.parse(src, filename=str(path))
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(tree):
            for t in _targets(mod, is_pkg, node, known):
                tgt = _known_target(t, known)
                if tgt is None or tgt == mod:
                    continue
                g.edges[mod].add(tgt)
                g.lines.setdefault((mod, tgt), node.lineno)
        if area(mod) != "cli":
            for i, line in enumerate(src.splitlines(), 1):
                if "wrinkletk_cli" in line:
                    g.names_cli[mod] = i
                    break
    return g


def cycles(g: Graph) -> list[list[str]]:
    """Strongly connected components with more than one module (import circles), sorted."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):  # Tarjan, recursive (the graph has < 200 modules)
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(g.edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(g.files):
        if v not in index:
            visit(v)
    return sorted(out)


def _edge_rule(a: str, b: str) -> str | None:
    """The rule an area edge a -> b breaks, or None."""
    if a in MODELS and b in MODELS and a != b:
        return "the two models never import each other"
    if a == "analysis" and b in MODELS:
        return "the analysis never imports a model"
    if a != "cli" and b == "cli":
        return "the library never imports the command line"
    return None


def violations(g: Graph) -> list[str]:
    """One line per broken rule (module edge, module naming the CLI, import circle)."""
    out = []
    for mod in sorted(g.edges):
        for tgt in sorted(g.edges[mod]):
            rule = _edge_rule(area(mod), area(tgt))
            if rule:
                line = g.lines[(mod, tgt)]
                out.append(f"{rule}: {mod} imports {tgt} ({_rel(g.files[mod])}:{line})")
    for mod, line in sorted(g.names_cli.items()):
        if area(mod) != "cli" and not any(area(t) == "cli" for t in g.edges.get(mod, ())):
            out.append(f"the library never names the command line: {mod} mentions wrinkletk_cli "
                       f"({_rel(g.files[mod])}:{line})")
    for comp in cycles(g):
        out.append("no import circle: " + " <-> ".join(comp))
    return out


def _rel(p: Path) -> str:
    try:
        return str(p.relative_to(ROOT))
    except ValueError:
        return str(p)


def cycle_edges(g: Graph) -> set[tuple[str, str]]:
    """Module edges inside an import circle."""
    out = set()
    for comp in cycles(g):
        cs = set(comp)
        out |= {(a, b) for a in comp for b in g.edges.get(a, ()) if b in cs}
    return out


def bad_edges(g: Graph) -> set[tuple[str, str]]:
    """Module edges that break a rule (forbidden direction or part of a circle)."""
    out = {(a, b) for a in g.edges for b in g.edges[a] if _edge_rule(area(a), area(b))}
    return out | cycle_edges(g)


def area_edges(g: Graph) -> dict[tuple[str, str], tuple[int, bool]]:
    """(area a, area b) -> (number of module imports a -> b, any of them breaks a rule)."""
    bad = bad_edges(g)
    out: dict[tuple[str, str], list] = {}
    for a in g.edges:
        for b in g.edges[a]:
            key = (area(a), area(b))
            if key[0] == key[1]:
                continue
            n, red = out.get(key, (0, False))
            out[key] = (n + 1, red or (a, b) in bad)
    return {k: tuple(v) for k, v in out.items()}


def depth(g: Graph) -> dict[str, int]:
    """Import depth of each module: 0 for a module importing no other module; circles share a level."""
    comp_of = {}
    for i, comp in enumerate(cycles(g)):
        for m in comp:
            comp_of[m] = i
    memo: dict[str, int] = {}

    def d(m, seen):
        if m in memo:
            return memo[m]
        seen = seen | {m}
        sub = [d(t, seen) + (0 if comp_of.get(t, -1) == comp_of.get(m, -2) else 1)
               for t in g.edges.get(m, ()) if t not in seen]
        memo[m] = max(sub, default=0)
        return memo[m]

    return {m: d(m, frozenset()) for m in g.files}


def _arrow(ax, p, q, color, lw, alpha=1.0, rad=0.0, shrink=18):
    from matplotlib.patches import FancyArrowPatch

    ax.add_patch(FancyArrowPatch(p, q, arrowstyle="-|>", mutation_scale=12, color=color, lw=lw, alpha=alpha,
                                 shrinkA=shrink, shrinkB=shrink, connectionstyle=f"arc3,rad={rad}"))


def draw_areas(g: Graph, path: Path) -> Path:
    """The area picture (see module docstring)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 8.0))
    FigureCanvasAgg(fig)
    ax = fig.add_axes([0.02, 0.06, 0.96, 0.86])
    ax.set_xlim(-1.35, 1.35)
    ax.set_ylim(-1.3, 1.3)
    ax.axis("off")
    edges = area_edges(g)
    for (a, b), (n, red) in sorted(edges.items()):
        if a not in AREA_POS or b not in AREA_POS:
            continue
        p, q = AREA_POS[a], AREA_POS[b]
        rad = 0.12 if (b, a) in edges else 0.0
        color = "#d62728" if red else "#555555"
        _arrow(ax, p, q, color, 2.6 if red else 1.1, rad=rad, shrink=40)
        # label 30 % along the arrow from its source, off the chord by the arc's bulge
        f = 0.3
        mx, my = p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1])
        bulge = rad * 4 * f * (1 - f)
        mx, my = mx + bulge * (q[1] - p[1]), my - bulge * (q[0] - p[0])
        ax.text(mx, my, str(n), fontsize=8, ha="center", va="center", color=color,
                bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.85))
    counts = defaultdict(int)
    for m in g.files:
        counts[area(m)] += 1
    circled = {area(c[0]) for c in cycles(g)}
    for a, (x, y) in AREA_POS.items():
        text = f"{AREA_LABELS[a]}\n{counts[a]} modules" + ("\nimport circle inside" if a in circled else "")
        ax.text(x, y, text, ha="center", va="center", fontsize=9, color="#d62728" if a in circled else "black",
                bbox=dict(boxstyle="round,pad=0.4", fc="#e8eef7" if a not in MODELS else "#f7efe0",
                          ec="#d62728" if a in circled else "#333333", lw=2.0 if a in circled else 1.0))
    nbad = len(violations(g))
    fig.suptitle("wrinkletk imports by area (arrow: imports; number: module imports)", fontsize=11)
    fig.text(0.5, 0.02, ("red: breaks an import rule; " if nbad else "") +
             f"{nbad} rule violation(s)  -  generated by docs/import_graph.py", ha="center", fontsize=9,
             color="#d62728" if nbad else "#2a7a2a")
    fig.savefig(path, dpi=110)
    return path


def draw_modules(g: Graph, path: Path) -> Path:
    """The module picture: one column per area, modules ordered by import depth (deepest on top)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    order = ["theory", "analysis", "results", "reduced", "fe", "drivers", "cli"]
    dep = depth(g)
    cols = {a: sorted((m for m in g.files if area(m) == a), key=lambda m: (dep[m], m)) for a in order}
    nrow = max(len(v) for v in cols.values())
    pos = {}
    for i, a in enumerate(order):
        for j, m in enumerate(cols[a]):
            pos[m] = (i * 2.0, j)
    fig = Figure(figsize=(16.0, 0.32 * nrow + 2.0))
    FigureCanvasAgg(fig)
    ax = fig.add_axes([0.01, 0.02, 0.98, 0.93])
    ax.set_xlim(-1.0, 2.0 * len(order) - 0.6)
    ax.set_ylim(-1.0, nrow + 0.5)
    ax.axis("off")
    bad = bad_edges(g)
    for a in sorted(g.edges):
        for b in sorted(g.edges[a]):
            red = (a, b) in bad
            _arrow(ax, pos[a], pos[b], "#d62728" if red else "#888888", 1.8 if red else 0.4,
                   alpha=1.0 if red else 0.25, rad=0.15, shrink=6)
    for m, (x, y) in pos.items():
        label = m.split(".", 1)[1] if "." in m else m
        ax.text(x, y, label, ha="center", va="center", fontsize=6.5,
                bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="#d62728" if any(m in e for e in bad) else "#999999",
                          lw=0.6))
    for i, a in enumerate(order):
        ax.text(i * 2.0, nrow - 0.2, AREA_LABELS[a].split("\n")[0], ha="center", va="bottom", fontsize=8,
                weight="bold")
    fig.suptitle("wrinkletk modules (columns: areas; upwards: import depth; red: breaks an import rule)",
                 fontsize=11)
    fig.savefig(path, dpi=100)
    return path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--no-plot", action="store_true", help="only check the rules")
    p.add_argument("--out", default=str(ROOT / "docs"), help="folder of the PNG files (default docs/)")
    args = p.parse_args(argv)
    g = build_graph()
    bad = violations(g)
    if not args.no_plot:
        out = Path(args.out)
        draw_areas(g, out / "import_graph.png")
        draw_modules(g, out / "import_graph_modules.png")
    n_edges = sum(len(v) for v in g.edges.values())
    print(f"{len(g.files)} modules, {n_edges} imports, {len(bad)} rule violation(s)")
    for line in bad:
        print("  " + line)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
