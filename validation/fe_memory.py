"""Measured memory of the FE model by component (RSS), for the model in fe/model.py:memory_estimate.

Two kinds of case, each in a fresh subprocess (imports + a tiny warm-up assembly first, so the
Numba cache is loaded):

- ``kind:L`` (the pre-onset cases of the first table): FEModel(scene).build() (mesh, assembler
  pattern, scatter map, solver object), one assembly at the homogeneous state + the stabilisation
  mass, the linear-solver set-up (sparse LU, or the p-multigrid hierarchy with its coarse LU) and
  one solve.  Scene mu_ratio 5, L x L h, rollers, Hex20, 10 elements per wavelength, depth 1.5
  wavelengths, solver kind.
- ``onset:kind:L:epw[:coarse]`` (past the onset, the indefinite path): the Fig. 4-like scene of
  validation/bench_fe_fig4.py (mu_ratio 5, noise 0.01 h, rollers, depth 1.5 wavelengths, ``epw``
  Hex20 per wavelength, or ``kind = amg8``/``direct8``: Hex8), the static tangent at the flat state
  at 1.1 eps_c (indefinite: the wrinkling modes have negative stiffness), M* handed to the solver
  as its shift metric (as fe.newton does), then two Newton-like linear solves (set-up + solve):
  CG meets negative curvature, the hierarchy of A + sigma M* is built, MINRES runs, sigma is raised
  and the hierarchy rebuilt while it does not converge (SolverError after the budget is expected
  and caught: the arrays are what is measured); the second set-up reuses/rebuilds with the first
  hierarchy alive.  ``coarse = sa`` forces the SA coarse level of pmg (default: the model's rule,
  sparse LU below PMG_COARSE_DIRECT_BELOW coarse DOF).  Krylov budget 400 iterations per solve
  (``--maxiter``): enough to take the shifted path (and, in the second solve, a hierarchy rebuild
  next to the old one); the default 2000 only repeats the same arrays for minutes.

Recorded: VmRSS after each stage and the peak of each stage (VmHWM reset through
/proc/self/clear_refs before the stage), the overall peak, and a census of the arrays the built
solver holds (:func:`held_bytes`, .nbytes of every distinct numpy buffer reachable from the
solver, grouped as the parts of memory_estimate), next to the estimate's parts.

    python validation/fe_memory.py [--cases direct:8,pmg:12,onset:pmg:12:6] [--out DIR]

writes DIR/fe_memory.csv (DIR/fe_memory_onset.csv for the onset cases) and prints the table;
``--from-csv CSV`` rebuilds a table from earlier measurements with the current estimate.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import time
import types
from pathlib import Path

HERE = Path(__file__).resolve().parent


def rss() -> tuple[int, int]:
    """(VmRSS, VmHWM) of this process in bytes."""
    d = {}
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(("VmRSS:", "VmHWM:")):
            k, v = line.split(":")
            d[k] = int(v.split()[0]) * 1024
    return d["VmRSS"], d["VmHWM"]


def reset_peak() -> bool:
    """Reset VmHWM to the current RSS (Linux >= 4.0: write 5 to /proc/self/clear_refs)."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
        return True
    except OSError:
        return False


def held_bytes(obj, skip=()) -> tuple[int, dict]:
    """Bytes of the distinct numpy buffers reachable from ``obj`` (attributes of wrinkletk / pyamg /
    scipy.sparse objects, containers, bound methods, closures), not counting those reachable from
    the objects in ``skip``; returns (bytes, {"superlu_nnz": nnz(L + U) of every SuperLU met}).

    An array is counted once, through its owning base (views share it)."""
    import numpy as np
    import scipy.sparse as sp

    seen_obj, seen_buf = set(), set()
    extra = {"superlu_nnz": 0}

    def root(a):
        while isinstance(a.base, np.ndarray):
            a = a.base
        return a

    def walk(o, count):
        if id(o) in seen_obj:
            return 0
        seen_obj.add(id(o))
        if isinstance(o, np.ndarray):
            r = root(o)
            if id(r) in seen_buf:
                return 0
            seen_buf.add(id(r))
            return r.nbytes if count else 0
        if sp.issparse(o):
            return sum(walk(getattr(o, k), count) for k in ("data", "indices", "indptr", "row", "col", "coords")
                       if isinstance(getattr(o, k, None), (np.ndarray, tuple)))
        if isinstance(o, dict):
            return sum(walk(v, count) for v in o.values())
        if isinstance(o, (list, tuple, set)):
            return sum(walk(v, count) for v in o)
        if isinstance(o, (types.MethodType, types.BuiltinMethodType)):
            return walk(getattr(o, "__self__", None), count)
        if isinstance(o, (types.FunctionType, types.LambdaType)):
            cells = [c.cell_contents for c in (o.__closure__ or ()) if _cell_ok(c)]
            return walk(cells, count) + walk(o.__defaults__ or (), count)
        if type(o).__name__ == "SuperLU":
            if count:
                extra["superlu_nnz"] += int(o.L.nnz + o.U.nnz)
            return walk((o.perm_r, o.perm_c), count)
        mod = type(o).__module__ or ""
        if mod.startswith(("wrinkletk", "pyamg", "scipy.sparse")) and hasattr(o, "__dict__"):
            return walk(vars(o), count)
        return 0

    for s in skip:
        walk(s, False)
    return walk(obj, True), extra


def _cell_ok(c) -> bool:
    try:
        c.cell_contents
        return True
    except ValueError:
        return False


def scene_for(kind: str, L: float):
    from wrinkletk.scene import Scene

    return Scene.default().with_overrides([f"geometry.Lx={L}", f"geometry.Ly={L}", "material.mu_ratio=5.0",
                                           "fe.depth_wavelengths=1.5", "fe.grading=1.3", "fe.max_aspect=1.0",
                                           f"fe.solver='{kind}'",
                                           "loading.eps_p=[0.05]", "output.plots=false"])


def onset_scene(kind: str, L: float, epw: float):
    """The Fig. 4-like scene of validation/bench_fe_fig4.py (``kind`` amg8/direct8: Hex8)."""
    from wrinkletk import theory
    from wrinkletk.scene import Scene

    lam = theory.onset(5.0).wavelength
    element = "hex8" if kind.endswith("8") else "hex20"
    return Scene.from_dict({
        "geometry": {"Lx": L, "Ly": L, "depth": round(1.5 * lam, 6)},
        "material": {"mu_ratio": 5.0},
        "loading": {"protocol": "monotonic", "eps_p": [0.13]},
        "imperfection": {"amplitude": 0.01, "seed": 0},
        "fe": {"element": element, "boundary": "rollers", "elements_per_wavelength": epw, "film_layers": 3,
               "grading": 1.3, "max_aspect": 2.0, "solver": kind.rstrip("8")},
        "output": {"fields": True, "plots": False, "vtu": False},
    }, source="fe_memory")


def warm_up(element: str) -> None:
    import numpy as np

    from wrinkletk.fe import assembly as fa
    from wrinkletk.fe import elements as el
    from wrinkletk.fe import mesh as fm

    m0 = fm.box_mesh(2.0, 2.0, 2.0, 1, 1, element=element)  # Numba cache load
    a0 = fa.Assembler(m0, el.scene_rule(element))
    a0.assemble(np.zeros((m0.n_nodes, 3)))
    a0.mass_data()


def run_case(kind: str, L: float) -> dict:
    import numpy as np

    from wrinkletk.fe.bcs import apply_dirichlet, fixed_mask
    from wrinkletk.fe.model import FEModel

    warm_up("hex20")
    out = {"kind": kind, "L": L}
    out["rss_base"], _ = rss()
    model = FEModel(scene_for(kind, L), progress=lambda s: None)
    est = model.memory
    model.build()
    asm = model.asm
    out["rss_build"], _ = rss()
    u = np.asarray(model.load(0.05).u_hom)
    asm.set_layers(**model.layer(0.05))
    asm.assemble(u, tangent=True)
    M = asm.mass_data()
    out["rss_assembled"], _ = rss()
    A = asm.matrix()
    apply_dirichlet(asm.indptr, asm.indices, asm.data, fixed_mask(asm.n_dof, model.fixed))
    s = model.solver
    s.setup(A)
    out["rss_setup"], _ = rss()
    b = np.random.default_rng(0).standard_normal(asm.n_dof)
    b[model.fixed] = 0.0
    s.solve(b)
    out["rss_solved"], out["peak"] = rss()
    lu = getattr(s, "_lu", None)
    if lu is None and getattr(s, "pmg", None) is not None and s.pmg.ml is None:
        lu = s.pmg._coarse.__self__
        out["coarse_dof"] = int(s.pmg.Ac.shape[0])
        out["coarse_nnz"] = int(s.pmg.Ac.nnz)
    out["lu_nnz"] = int(lu.L.nnz + lu.U.nnz) if lu is not None else 0
    out.update(dof=int(asm.n_dof), nodes=int(model.size["nodes"]), elements=int(model.size["elements"]),
               nnzb=int(asm.indices.size), tangent_bytes=int(asm.data.nbytes), mass_bytes=int(M.nbytes),
               scatter_bytes=int(asm.scat.nbytes), estimate=int(est["total"]),
               estimate_parts={k: int(v) for k, v in est.items() if k != "available"})
    return out


def run_onset_case(kind: str, L: float, epw: float, coarse: str = "auto", maxiter: int = 400) -> dict:
    """Past-onset case (module docstring): stage RSS / stage peaks, solver census, estimate parts."""
    import numpy as np

    from wrinkletk.errors import SolverError
    from wrinkletk.fe.bcs import apply_dirichlet, fixed_mask
    from wrinkletk.fe.model import FEModel

    sc = onset_scene(kind, L, epw)
    warm_up(sc.fe.element)
    out = {"case": f"onset:{kind}:{L:g}:{epw:g}" + (f":{coarse}" if coarse != "auto" else ""), "kind": kind, "L": L,
           "epw": epw, "coarse_rule": coarse}
    out["rss_base"], _ = rss()
    stages = {}
    model = FEModel(sc, progress=lambda s: None)

    def stage(name, fn):
        reset_peak()
        t0 = time.process_time()
        try:
            r = fn()
        except SolverError as exc:  # the indefinite solve may run out of budget: its arrays were built
            r = None
            stages[name + "_error"] = str(exc)[:120]
        stages[name + "_rss"], stages[name + "_peak"] = rss()
        stages[name + "_cpu_s"] = round(time.process_time() - t0, 2)
        return r

    stage("build", model.build)
    s = model.solver
    if coarse == "sa" and hasattr(s, "pmg"):
        s.pmg.coarse_direct_below = 0
    if hasattr(s, "shift_maxiter"):  # a Krylov budget per solve: the arrays are built within it
        s.maxiter, s.shift_maxiter = maxiter, min(s.shift_maxiter, maxiter)
    asm = model.asm
    eps = 1.1 * model.onset.eps_c
    lp = model.load(eps)
    mask = fixed_mask(asm.n_dof, model.fixed)

    def assemble():
        asm.set_layers(**lp.layer)
        asm.assemble(np.asarray(lp.u_hom), tangent=True)
        apply_dirichlet(asm.indptr, asm.indices, asm.data, mask)

    stage("assemble", assemble)
    M = stage("mass", asm.mass_data)
    if hasattr(s, "shift_metric"):
        s.shift_metric = asm.bsr(M)  # as fe.newton: M* is the metric of the shifted operator
    A = asm.matrix()
    b = np.random.default_rng(0).standard_normal(asm.n_dof)
    b[model.fixed] = 0.0
    stage("setup1", lambda: s.setup(A))
    stage("solve1", lambda: s.solve(b))
    stage("setup2", lambda: (assemble(), s.setup(A)))
    stage("solve2", lambda: s.solve(b))
    out["rss_end"], out["peak"] = rss()
    out["peak"] = max(v for k, v in stages.items() if k.endswith("_peak"))
    out.update(stages)
    out["solver_info"] = {k: (v if isinstance(v, (int, float, str, bool)) else str(v))
                          for k, v in getattr(s, "info", {}).items() if k in (
                              "setups", "method", "sigma", "iterations", "coarse", "coarse_dof", "levels",
                              "operator_complexity", "nnz_LU", "residual")}
    held, extra = held_bytes(s, skip=(asm, M))
    out["solver_held"] = held
    out["superlu_nnz"] = extra["superlu_nnz"]
    out["asm_held"], _ = held_bytes(asm)
    out["mass_bytes"] = int(M.nbytes)
    est = estimate_for(model, coarse)
    sz = model.size
    out.update(dof=int(asm.n_dof), nodes=int(sz["nodes"]), elements=int(sz["elements"]),
               nnzb=int(asm.indices.size), solver=model.solver_kind, estimate=int(est["total"]),
               estimate_parts={k: int(v) for k, v in est.items()})
    return out


def estimate_for(model, coarse: str = "auto", shape: bool = True) -> dict:
    """memory_estimate of a model's mesh (with its box shape for the LU fill unless ``shape`` is
    false; ``coarse = "sa"``: the SA coarse branch of pmg)."""
    from wrinkletk.fe.model import memory_estimate

    sz = model.size
    return memory_estimate(sz["nodes"], sz["elements"], sz["npe"], model.solver_kind, model.scene.fe.stabilize > 0,
                           corner_nodes=(sz["nx"] + 1) * (sz["ny"] + 1) * (sz["nz"] + 1),
                           periodic=model.scene.fe.boundary == "periodic",
                           shape=(sz["nx"], sz["ny"], sz["nz"]) if shape else None,
                           symmetric=getattr(model.solver, "symmetric", True) if hasattr(model, "solver") else True,
                           **({"coarse_direct_below": 0} if coarse == "sa" else {}))


def onset_estimate(d: dict, shape: bool = True) -> dict:
    """The current estimate of an onset case row (for --from-csv)."""
    from wrinkletk.fe.model import FEModel

    model = FEModel(onset_scene(d["kind"], float(d["L"]), float(d["epw"])), progress=lambda s: None)
    return estimate_for(model, d.get("coarse_rule", "auto"), shape)


def _read_csv(path) -> list[dict]:
    def conv(k, v):
        if k in ("L", "epw"):
            return float(v)
        try:
            return int(v)
        except ValueError:
            return v

    with open(path) as fh:
        return [{k: conv(k, v) for k, v in r.items() if v != ""} for r in csv.DictReader(fh)]


def _write_csv(path: Path, rows: list[dict]) -> None:
    keys: list = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="direct:8,direct:12,pmg:12,pmg:16,pmg:20")
    ap.add_argument("--out", default=str(HERE / "report" / "fe"))
    ap.add_argument("--case", help=argparse.SUPPRESS)
    ap.add_argument("--from-csv", help="rebuild the table (with the current estimate) from an earlier CSV")
    ap.add_argument("--maxiter", type=int, default=400, help="Krylov budget per solve of the onset cases")
    a = ap.parse_args(argv)
    if a.case:
        if a.case.startswith("onset:"):
            parts = a.case.split(":")
            print(json.dumps(run_onset_case(parts[1], float(parts[2]), float(parts[3]),
                                            parts[4] if len(parts) > 4 else "auto", a.maxiter)))
        else:
            kind, L = a.case.split(":")
            print(json.dumps(run_case(kind, float(L))))
        return 0
    rows, onset_rows = [], []
    if a.from_csv:
        for r in _read_csv(a.from_csv):
            (onset_rows if str(r.get("case", "")).startswith("onset:") else rows).append(r)
    else:
        for c in a.cases.split(","):
            r = subprocess.run([sys.executable, __file__, "--case", c, "--maxiter", str(a.maxiter)],
                               capture_output=True, text=True)
            if r.returncode != 0:
                print(f"case {c} failed:\n{r.stderr[-2000:]}", file=sys.stderr)
                continue
            d = json.loads(r.stdout.strip().splitlines()[-1])
            ep = d.pop("estimate_parts")
            if c.startswith("onset:"):
                d.update({f"est_{k}": v for k, v in ep.items()})
                d.pop("solver_info", None)
                onset_rows.append(d)
            else:
                rows.append(d)
            print(json.dumps(d), flush=True)
    from wrinkletk.fe.model import FEModel

    for d in rows:  # the estimate of the current model (a measured row may predate a change of the model)
        m = FEModel(scene_for(d["kind"], d["L"]), progress=lambda s: None)
        d["estimate"] = m.memory["total"]
        d["estimate_shape"] = estimate_for(m)["total"]
    for d in onset_rows:
        ep = onset_estimate(d)
        d["estimate"] = onset_estimate(d, shape=False)["total"]
        d["estimate_shape"] = ep["total"]
        d.update({f"est_{k}": v for k, v in ep.items()})
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    MB = 1e6
    lines = []
    if rows:
        _write_csv(out / "fe_memory.csv", rows)
        lines += ["| case | DOF | coarse DOF | LU nnz | base | build | assembled | set-up | peak | estimate | "
                  "estimate/peak | with shape | /peak |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for d in rows:
            lines.append(f"| {d['kind']}:{d['L']:g} | {d['dof']} | {d.get('coarse_dof', '-')} | "
                         f"{d['lu_nnz'] / 1e6:.1f}M | {d['rss_base'] / MB:.0f} | {d['rss_build'] / MB:.0f} | "
                         f"{d['rss_assembled'] / MB:.0f} | {d['rss_setup'] / MB:.0f} | {d['peak'] / MB:.0f} | "
                         f"{d['estimate'] / MB:.0f} | {d['estimate'] / d['peak']:.2f} | "
                         f"{d['estimate_shape'] / MB:.0f} | {d['estimate_shape'] / d['peak']:.2f} |")
        lines.append("")
    if onset_rows:
        _write_csv(out / "fe_memory_onset.csv", onset_rows)
        lines += ["| case | DOF | base | build | assemble+mass | set-up 1 | solve 1 | set-up 2 | solve 2 | peak | "
                  "solver held (est.) | estimate | estimate/peak | with shape | /peak |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for d in onset_rows:
            def pk(s):
                return f"{d[s + '_peak'] / MB:.0f}"
            est_solver = sum(d.get(f"est_{k}", 0) for k in ("solver", "shifted"))
            lines.append(f"| {d['case']} | {d['dof']} | {d['rss_base'] / MB:.0f} | {pk('build')} | "
                         f"{max(d['assemble_peak'], d['mass_peak']) / MB:.0f} | {pk('setup1')} | {pk('solve1')} | "
                         f"{pk('setup2')} | {pk('solve2')} | {d['peak'] / MB:.0f} | "
                         f"{d.get('solver_held', 0) / MB:.0f} ({est_solver / MB:.0f}) | {d['estimate'] / MB:.0f} | "
                         f"{d['estimate'] / d['peak']:.2f} | {d['estimate_shape'] / MB:.0f} | "
                         f"{d['estimate_shape'] / d['peak']:.2f} |")
    print("\n".join(lines))
    (out / "fe_memory_table.md").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
