"""``wrinkletk sweep``: run a scene over a grid of key values with parallel worker processes.

    wrinkletk sweep [SCENE.toml] --vary material.mu_ratio=10,100,1000 --vary loading.eps_p=... \\
        [--set key=value]... [--model reduced] [--workers N] [--out DIR] [--json]

Every combination of the --vary values is one point (its own scene; values parsed as TOML).  Each
point runs in a worker process and writes its outputs into DIR/point_NNN/ (what the scene's [output]
asks for, plus summary.json); DIR/sweep.csv has one row per point (the varied keys, then the final
snapshot's eps_p, stretch_y, energy, amplitude_rms, amplitude_ptp, wavelength, pattern, defects, psi6,
stop, steps, runtime_s), and DIR/phase_diagram.png plots mu_ratio x eps_p coloured by pattern (when
both vary or are present).  A progress bar goes to stderr.
"""

from __future__ import annotations

import csv
import itertools
import json
import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from wrinkletk.errors import InputError
from wrinkletk.scene import Scene, parse_override

from .common import add_scene_arguments, print_json, scene_from_args

ROW_KEYS = ["eps_p", "stretch_y", "energy", "amplitude_rms", "amplitude_ptp", "wavelength", "pattern",
            "defects", "psi6", "stop", "steps"]


def register(sub) -> None:
    p = sub.add_parser("sweep", help="run a scene over a grid of key values (parallel), CSV + phase diagram",
                       description="Sweep scene keys: every combination of the --vary values is run "
                       "by the reduced model in a pool of worker processes.")
    add_scene_arguments(p)
    p.add_argument("--vary", action="append", default=[], metavar="KEY=V1,V2,...", required=True,
                   help="a scene key and its values (repeatable; the grid is their product)")
    p.add_argument("--model", default="reduced", choices=["reduced", "fe"], help="model (default reduced)")
    p.add_argument("--workers", type=int, default=0, metavar="N", help="worker processes (default: cores)")
    p.add_argument("--out", default="wrinkletk-sweep", metavar="DIR", help="output folder")
    p.add_argument("--json", action="store_true", help="print {csv, png, points} as one JSON object")
    p.set_defaults(func=run)


def parse_vary(texts: list[str]) -> list[tuple[str, list]]:
    out = []
    for t in texts:
        name, sep, raw = t.partition("=")
        if not sep or not raw.strip():
            raise InputError(f"--vary {t!r}: expected section.key=v1,v2,... (e.g. material.mu_ratio=10,100)")
        values = []
        for item in _split(raw):
            _, _, v = parse_override(f"{name}={item}")
            values.append(v)
        out.append((name.strip(), values))
    return out


def _split(raw: str) -> list[str]:
    """Split on commas outside brackets (so [0.07, 0.08] stays one value)."""
    items, depth, cur = [], 0, ""
    for ch in raw:
        if ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
        if ch == "," and depth == 0:
            items.append(cur.strip())
            cur = ""
        else:
            cur += ch
    if cur.strip():
        items.append(cur.strip())
    return items


def _fmt_override(name, v) -> str:
    if isinstance(v, str):
        return f"{name}='{v}'"
    if isinstance(v, bool):
        return f"{name}={'true' if v else 'false'}"
    if isinstance(v, list):
        return f"{name}=[{', '.join(repr(float(x)) for x in v)}]"
    return f"{name}={v!r}"


def _run_point(args):
    scene_dict, out = args
    from wrinkletk.scene import Scene as _Scene

    from .cmd_screen import run_scene

    scene = _Scene.from_dict(scene_dict)
    _, summary = run_scene(scene, out)
    return summary


def _onset_curve(points) -> dict:
    """The exact onset eps_c(mu_ratio) over the swept ratios, if the other material keys are fixed."""
    import numpy as np

    from wrinkletk import theory

    scenes = [sc for _, sc in points]
    fixed = {(sc.material.K_over_mu, sc.material.energy_per, sc.geometry.depth) for sc in scenes}
    ratios = sorted({sc.material.mu_ratio for sc in scenes})
    if len(fixed) != 1 or len(ratios) < 2:
        return {}
    kom, conv, depth = fixed.pop()
    xs = np.geomspace(ratios[0], ratios[-1], 24)
    return {"exact onset eps_c": (xs, [theory.onset(r, kom, depth, conv).eps_c for r in xs])}


def run(args) -> int:
    if args.model != "reduced":
        raise InputError("--model fe: the FE model cannot be swept yet (not on this branch); use --model reduced")
    base = scene_from_args(args)
    vary = parse_vary(args.vary)
    points = []
    for combo in itertools.product(*[vals for _, vals in vary]):
        overrides = [_fmt_override(name, v) for (name, _), v in zip(vary, combo)]
        scene = base.with_overrides(overrides)  # validates every point before anything runs
        points.append((dict(zip([n for n, _ in vary], combo)), scene))
    out = Path(args.out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputError(f"--out = '{out}': exists and is not empty; choose a new folder (nothing is overwritten)")
    out.mkdir(parents=True, exist_ok=True)
    workers = args.workers or os.cpu_count() or 1
    if workers < 1:
        raise InputError(f"--workers {args.workers}: must be >= 1")
    from tqdm import tqdm

    rows = [None] * len(points)
    jobs = {}
    # spawn, not fork: the parent may hold FFTW/Numba thread pools, which fork does not copy safely
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(workers, len(points)), mp_context=ctx) as pool:
        for i, (vals, scene) in enumerate(points):
            jobs[pool.submit(_run_point, (scene.to_dict(), str(out / f"point_{i:03d}")))] = i
        with tqdm(total=len(points), desc="sweep", unit="point", file=sys.stderr) as bar:
            for fut in as_completed(jobs):
                i = jobs[fut]
                summary = fut.result()
                s = summary["snapshots"][-1]
                row = {k: (json.dumps(v) if isinstance(v, list) else v) for k, v in points[i][0].items()}
                row.update({k: s.get(k) for k in ROW_KEYS})
                row["runtime_s"] = summary["runtime_s"]
                row["point"] = f"point_{i:03d}"
                rows[i] = row
                bar.update(1)
    csv_path = out / "sweep.csv"
    with open(csv_path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    png = None
    prow = []
    for (vals, scene), r in zip(points, rows):
        pat = r["pattern"]
        if pat is None:  # no analysis installed: flat vs wrinkled only
            pat = "flat" if (r["amplitude_rms"] or 0.0) < 1e-3 else "unclassified"
        prow.append({"mu_ratio": scene.material.mu_ratio, "eps_p": r["eps_p"], "pattern": pat})
    if len({p["mu_ratio"] for p in prow}) > 1 or len({p["eps_p"] for p in prow}) > 1:
        from wrinkletk.plotting import phase_diagram

        png = str(phase_diagram(prow, out / "phase_diagram.png", title="reduced model sweep",
                                curves=_onset_curve(points)))
    result = {"csv": str(csv_path), "png": png, "points": rows}
    if args.json:
        print_json(result)
    else:
        print(f"{len(rows)} points; wrote {csv_path}" + (f" and {png}" if png else ""))
    return 0
