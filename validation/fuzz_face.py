"""Property-based fuzz of the command line: scenes drawn from the scene schema, ``scene check`` and a
capped ``screen`` on each (issue 17 item 15).

Every drawn scene is a TOML file whose keys come from :data:`wrinkletk.scene.SCHEMA` itself: values in
range, at and beyond the bounds, extreme but valid (1e-300, 1e300, the smallest float), wrong types
(strings, booleans, lists, tables), non-finite (nan, inf), unknown keys and sections, and tiny boxes.
Each is run through the CLI entry point in-process (``wrinkletk_cli.main.main``):

1. ``wrinkletk scene check FILE --quiet``;
2. if the scene is valid, ``wrinkletk screen FILE --out DIR --json --quiet`` with a cap
   (``reduced.max_steps``, no PNG; a box whose grid would exceed CAP_POINTS but fits in memory is
   shrunk to that grid, so that the refusal paths of huge boxes are still exercised).

The property: every run exits 0 or 2 (1 only for a solver failure that says why: "solver failed:
<reason>"), with no traceback (an exception out of ``main``), and no NaN in an output (no NaN/Infinity
token in summary.json or on stdout, no non-finite number in a field npz).  Strings "nan" in
summary.json are counted apart (``nan_strings``).

    python validation/fuzz_face.py [--examples 10000] [--seed 0] [--out validation/report-full/fuzz]

writes ``fuzz_face.json`` and ``fuzz_face.md`` (the counts, and the first failing examples) into --out.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

CAP_STEPS = 60
CAP_POINTS = 2 ** 15
WRONG = ['"abc"', "true", "[1.0, 2.0]", "{ a = 1 }", '""', "1979-05-27"]
NONFINITE = ["nan", "inf", "-inf", "+inf"]
EXTREME = [1e-300, 5e-324, 1e300, 1.7976931348623157e308, 1e-12, 1e12]
TINY_BOX = [1e-3, 0.5, 2.0, 5.0, 11.0, 15.0, 25.0]


def _mostly(valid: st.SearchStrategy, invalid: st.SearchStrategy, percent: int = 85) -> st.SearchStrategy:
    """``valid`` in about ``percent`` % of the draws, else ``invalid``."""
    return st.integers(0, 99).flatmap(lambda i: valid if i < percent else invalid)


def _toml_float(x: float) -> str:
    t = repr(float(x))
    return t if ("." in t or "e" in t or "n" in t) else t + ".0"


def _in_range_float(spec) -> st.SearchStrategy:
    lo = -1e6 if spec.lo is None else spec.lo
    hi = (spec.lo or 0.0) + 1e4 if spec.hi is None else spec.hi
    return st.floats(lo, hi, exclude_min=spec.lo_open, exclude_max=spec.hi_open, allow_nan=False,
                     allow_infinity=False)


def _float_value(spec) -> st.SearchStrategy[str]:
    edges = [x for x in (spec.lo, spec.hi) if x is not None]
    beyond = [x - 1.0 for x in edges] + [x * 10 + 1 for x in edges] + [-1.0, 0.0]
    inside = [x for x in edges if not ((x == spec.lo and spec.lo_open) or (x == spec.hi and spec.hi_open))]
    if spec.fixed is not None:
        inside = [float(spec.fixed)]
    valid = (st.one_of(_in_range_float(spec), st.sampled_from(inside)) if inside else _in_range_float(spec))
    valid = valid.map(_toml_float)
    return _mostly(valid, st.one_of(st.sampled_from(EXTREME + beyond).map(_toml_float),
                                    st.sampled_from(NONFINITE + WRONG), st.integers(-10, 10**6).map(str)))


def _int_value(spec) -> st.SearchStrategy[str]:
    lo, hi = int(spec.lo or 0), int(spec.hi if spec.hi is not None else 10**6)
    return _mostly(st.integers(lo, hi).map(str), st.sampled_from([str(lo - 1), str(hi + 1), "1.5", "-0"] + WRONG))


def _list_value(spec) -> st.SearchStrategy[str]:
    item = _in_range_float(spec)
    good = st.lists(item, min_size=1, max_size=4, unique=True).map(sorted)
    anyl = st.lists(st.one_of(item, st.sampled_from([0.0, -0.1, 2.0, math.nan, math.inf])), max_size=4)
    show = (lambda xs: "[" + ", ".join(_toml_float(x) for x in xs) + "]")
    return _mostly(good.map(show), st.one_of(anyl.map(show),
                                             st.sampled_from(["0.08", '["a"]', "[[0.1]]", "[]"] + NONFINITE)))


def value_strategy(spec) -> st.SearchStrategy[str]:
    """TOML text of a value for the key ``spec`` (:class:`wrinkletk.scene.Key`): valid or not."""
    if spec.kind in ("float", "float_or_auto"):
        return _float_value(spec)
    if spec.kind == "int":
        return _int_value(spec)
    if spec.kind == "bool":
        return _mostly(st.sampled_from(["true", "false"]), st.sampled_from(["1", '"yes"', "0.5"]))
    if spec.kind == "str":
        choices = [json.dumps(c) for c in (spec.choices or ())]
        return _mostly(st.sampled_from(choices or ['"x"']),
                       st.one_of(st.text(max_size=8).map(json.dumps), st.sampled_from(["1", "true", "[]"])))
    if spec.kind == "float_list":
        return _list_value(spec)
    return st.sampled_from(WRONG)


@st.composite
def scene_texts(draw) -> str:
    """A scene file: a subset of the schema's keys with drawn values, sometimes an unknown key or
    section, often a tiny or a valid box and mu_ratio so that many scenes reach ``screen``."""
    from wrinkletk.scene import SCHEMA

    body: dict[str, dict[str, str]] = {}
    for section, (_, keys) in SCHEMA.items():
        for name, spec in keys.items():
            if draw(st.integers(0, 11)) == 0:  # each key in about 1 of 12 scenes
                body.setdefault(section, {})[name] = draw(value_strategy(spec))
    if draw(st.booleans()):
        L = draw(st.one_of(st.sampled_from(TINY_BOX + [40.0, 60.0]), st.floats(1e-3, 1e3)))
        body.setdefault("geometry", {}).update(Lx=_toml_float(L), Ly=_toml_float(draw(st.sampled_from([L, 2 * L, 30.0]))))
    if draw(st.integers(0, 19)) == 0:
        body.setdefault(draw(st.sampled_from(["geometry", "nonsense"])), {})["unknown_key"] = "1.0"
    lines = []
    for section, kv in body.items():
        lines.append(f"[{section}]")
        lines += [f"{k} = {v}" for k, v in kv.items()]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------- one example
def _cli(argv: list[str]) -> tuple[int | None, str, str, str | None]:
    """(exit code, stdout, stderr, traceback text or None) of ``wrinkletk ARGV`` in this process."""
    from wrinkletk_cli.main import main

    out, err = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), \
                np.errstate(all="ignore"):
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                rc = main(argv)
    except SystemExit as exc:  # argparse
        rc = exc.code if isinstance(exc.code, int) else 2
    except BaseException as exc:  # noqa: BLE001 - what the property forbids
        return None, out.getvalue(), err.getvalue(), f"{type(exc).__name__}: {exc}"
    return rc, out.getvalue(), err.getvalue(), None


def _no_nan_tokens(text: str) -> bool:
    def bad(_c):
        raise ValueError("non-finite token")

    try:
        json.loads(text, parse_constant=bad)
    except ValueError as exc:
        return "non-finite" not in str(exc)  # not JSON at all is judged elsewhere
    return True


def _capped(path: Path) -> list[str]:
    """--set caps of the screen run: few steps, no PNG, a grid of at most CAP_POINTS points unless the
    box is refused for its memory anyway."""
    from wrinkletk.reduced.grid import memory_estimate
    from wrinkletk.reduced.model import grid_shape
    from wrinkletk.scene import Scene
    from wrinkletk.fe.model import available_memory

    caps = [f"reduced.max_steps={CAP_STEPS}", "output.plots=false", "reduced.threads=1"]
    try:
        sc = Scene.load(str(path), caps)
        ny, nx = grid_shape(sc)
    except Exception:  # noqa: BLE001 - the CLI run judges it
        return caps
    if nx * ny > CAP_POINTS and memory_estimate(nx, ny) <= 0.8 * available_memory():
        f = math.sqrt(CAP_POINTS / (nx * ny))
        caps += [f"geometry.Lx={float(sc.geometry.Lx) * f!r}", f"geometry.Ly={float(sc.geometry.Ly) * f!r}"]
    return caps


def check_run(tag: str, rc, out: str, err: str, tb, folder: Path | None, counts: Counter) -> str | None:
    """Judge one run; returns why it breaks the property (None: fine) and counts what it saw."""
    counts[f"{tag}_exit_{rc if tb is None else 'traceback'}"] += 1
    if tb is not None:
        return f"{tag}: traceback {tb}"
    if rc not in (0, 1, 2):
        return f"{tag}: exit {rc}"
    if rc == 1 and "solver failed:" not in err:
        return f"{tag}: exit 1 without a solver reason: {err.strip()[-200:]}"
    if rc == 1:
        reason = err.split("solver failed:", 1)[1].strip().splitlines()[0]
        counts[f"{tag}_solver_reason: {' '.join(reason.split()[:8])}"] += 1
    if rc == 2 and not err.strip():
        return f"{tag}: exit 2 without a message"
    if out.strip() and not _no_nan_tokens(out):
        return f"{tag}: NaN/Infinity on stdout"
    if folder is not None and folder.is_dir():
        s = folder / "summary.json"
        if s.is_file():
            text = s.read_text()
            if not _no_nan_tokens(text):
                return f"{tag}: NaN/Infinity in summary.json"
            if '"nan"' in text:
                counts["nan_strings"] += 1
        for f in folder.glob("*.npz"):
            with np.load(f, allow_pickle=False) as z:
                for k in z.files:
                    a = z[k]
                    if a.dtype.kind in "fc" and not np.isfinite(a).all():
                        return f"{tag}: non-finite values in {f.name}:{k}"
    return None


def run_example(text: str, counts: Counter, screen: bool = True) -> str | None:
    """``scene check`` then (valid scene) a capped ``screen`` of one scene text; None or why it failed."""
    with tempfile.TemporaryDirectory(prefix="wrinkletk-fuzz-") as d:
        path = Path(d) / "scene.toml"
        path.write_text(text)
        rc, out, err, tb = _cli(["scene", "check", str(path), "--quiet"])
        why = check_run("check", rc, out, err, tb, None, counts)
        if why or rc != 0 or not screen:
            return why
        folder = Path(d) / "out"
        caps = sum((["--set", c] for c in _capped(path)), [])
        rc, out, err, tb = _cli(["screen", str(path), *caps, "--out", str(folder), "--json", "--quiet"])
        return check_run("screen", rc, out, err, tb, folder, counts)


# ---------------------------------------------------------------------------- driver
def fuzz(examples: int, seed: int = 0, screen: bool = True) -> tuple[Counter, list[dict]]:
    counts: Counter = Counter()
    failures: list[dict] = []
    solver_failures: list[str] = []  # scenes whose screen exited 1 (allowed; kept so that they can be looked at)

    @settings(max_examples=examples, deadline=None, database=None, derandomize=False,
              suppress_health_check=list(HealthCheck))
    @given(scene_texts())
    def one(text):
        counts["examples"] += 1
        before = counts["screen_exit_1"]
        why = run_example(text, counts, screen)
        if counts["screen_exit_1"] > before and len(solver_failures) < 5:
            solver_failures.append(text)
        if why:
            counts["failures"] += 1
            if len(failures) < 20:
                failures.append({"why": why, "scene": text})

    from hypothesis import seed as hseed

    hseed(seed)(one)()
    return counts, failures, solver_failures


def write_report(out: Path, counts: Counter, failures: list[dict], wall: float, args,
                 solver_failures: list[str] = ()) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "fuzz_face.json").write_text(json.dumps({"examples": args.examples, "seed": args.seed,
                                                    "wall_s": round(wall, 1), "counts": dict(sorted(counts.items())),
                                                    "failures": failures, "solver_failures": list(solver_failures)},
                                                   indent=2) + "\n")
    lines = ["# Fuzz of the command line (scene check + capped screen)", "",
             f"`python validation/fuzz_face.py --examples {args.examples} --seed {args.seed}`: "
             f"{counts['examples']} scenes in {wall:.0f} s, {counts['failures']} breaking the property.", "",
             "| count | n |", "|---|---|"] + [f"| {k} | {v} |" for k, v in sorted(counts.items())]
    for f in failures:
        lines += ["", f"- {f['why']}", "", "```toml", f["scene"].rstrip(), "```"]
    if solver_failures:
        lines += ["", "Scenes whose capped screen exited 1 (a solver failure with its reason; allowed by the "
                  "property, listed to be looked at):"]
    for text in solver_failures:
        lines += ["", "```toml", text.rstrip(), "```"]
    (out / "fuzz_face.md").write_text("\n".join(lines) + "\n")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--examples", type=int, default=10_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-screen", action="store_true", help="scene check only")
    p.add_argument("--out", default="validation/report-full/fuzz")
    args = p.parse_args(argv)
    t = time.perf_counter()
    counts, failures, solver_failures = fuzz(args.examples, args.seed, screen=not args.no_screen)
    write_report(Path(args.out), counts, failures, time.perf_counter() - t, args, solver_failures)
    print(f"fuzz_face: {counts['examples']} examples, {counts['failures']} failures; {dict(sorted(counts.items()))}")
    return 1 if counts["failures"] else 0


if __name__ == "__main__":
    sys.exit(main())
