"""``wrinkletk sweep``: run a scene over a grid of key values with parallel worker processes.

    wrinkletk sweep [SCENE.toml] --vary material.mu_ratio=10,100,1000 --vary loading.eps_p=... \\
        [--set key=value]... [--model reduced] [--workers N] [--out DIR] [--json]

Every combination of the --vary values is one point (its own scene; values parsed as TOML).  Each
point runs in a worker process and writes its outputs into DIR/point_NNN/ (what the scene's [output]
asks for, plus summary.json); DIR/sweep.csv has one row per point (the varied keys, then the final
snapshot's eps_p, stretch_y, energy, amplitude_rms, amplitude_ptp, wavelength, pattern, defects, psi6,
stop, steps, runtime_s, point, status), and DIR/phase_diagram.png plots mu_ratio x eps_p coloured by
pattern (when either varies).  A progress bar goes to stderr.

A point that raises does not stop the sweep: its row has ``status`` = the one-line error (else
"ok") and empty values; the other points run, the CSV and the diagram are written, and the exit
code is 1 (0 when every point ran).  The sweep logic lives in :mod:`wrinkletk.sweep`; this module
only parses, calls and reports.
"""

from __future__ import annotations

import sys

from wrinkletk.errors import InputError
from wrinkletk.results import require_new_folder
from wrinkletk.scene import parse_override

from .common import add_scene_arguments, print_json, scene_from_args

from wrinkletk.sweep import ROW_KEYS  # noqa: F401  (re-exported)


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


def _onset_curve(points) -> dict:
    """Kept for callers of the old name: :func:`wrinkletk.sweep.onset_curve` of (values, scene) pairs."""
    from wrinkletk.sweep import Point, onset_curve

    return onset_curve([p if isinstance(p, Point) else Point(*p) for p in points])


def run(args) -> int:
    from wrinkletk import sweep

    if args.model != "reduced":
        raise InputError("--model fe: the FE model cannot be swept yet (not on this branch); use --model reduced")
    base = scene_from_args(args)
    points = sweep.expand(base, parse_vary(args.vary))  # validates every point before anything runs
    out = require_new_folder(args.out)
    if args.workers < 0:
        raise InputError(f"--workers {args.workers}: must be >= 1 (0 = one per core)")
    out.mkdir(parents=True, exist_ok=True)
    from tqdm import tqdm

    with tqdm(total=len(points), desc="sweep", unit="point", file=sys.stderr) as bar:
        def progress(i, row):
            if row["status"] != "ok":
                tqdm.write(f"point_{i:03d} {points[i].values}: {row['status']}", file=sys.stderr)
            bar.update(1)

        rows = sweep.run_sweep(points, out, workers=args.workers, model=args.model, progress=progress)
    csv_path = sweep.write_csv(rows, out / "sweep.csv")
    png = sweep.phase_diagram(points, rows, out / "phase_diagram.png")
    png = str(png) if png else None
    failed = [r for r in rows if r["status"] != "ok"]
    result = {"csv": str(csv_path), "png": png, "points": rows, "failed": len(failed)}
    if args.json:
        print_json(result)
    else:
        print(f"{len(rows)} points ({len(failed)} failed); wrote {csv_path}" + (f" and {png}" if png else ""))
    if failed:
        print(f"sweep: {len(failed)} of {len(rows)} points failed (status column of {csv_path})", file=sys.stderr)
        return 1
    return 0
