"""``wrinkletk sweep``: run a scene over a grid of key values, on local worker processes or a Dask cluster.

    wrinkletk sweep [SCENE.toml] --vary material.mu_ratio=10,100,1000 --vary loading.eps_p=... \\
        [--set key=value]... [--model reduced|fe] [--workers N] [--scheduler ADDRESS|local]
        [--retries N] [--resume] [--out DIR] [--json]

Every combination of the --vary values is one point (its own scene; values parsed as TOML).  Each
point runs in a worker (a spawn process pool by default; ``--scheduler tcp://HOST:PORT`` a running
dask.distributed scheduler, ``--scheduler local`` a LocalCluster of --workers processes started for
the sweep; Dask is optional: pip install 'dask[distributed]') and writes its outputs into
DIR/point_NNN/ (what the scene's [output] asks for, plus summary.json; on a cluster DIR must be a
folder the workers share).  ``--model fe`` runs the FE model per point (memory checked first).
DIR/sweep.csv has one row per point (the varied keys, then the final snapshot's eps_p, stretch_y,
energy, amplitude_rms, amplitude_ptp, wavelength, pattern, defects, psi6, stop, steps, runtime_s,
point, status, attempts), and DIR/phase_diagram.png plots mu_ratio x eps_p coloured by pattern
(when either varies).  A progress bar goes to stderr.

A point that raises does not stop the sweep: it is retried (--retries, default 1; an input error
is not retried), then its row has ``status`` = the one-line error (else "ok") and empty values; a
worker that dies is rerun the same way.  As points finish, DIR/journal.jsonl gets one line each
(fsync'ed) and DIR/sweep.csv is rewritten atomically, so a killed sweep loses nothing finished:
``--resume`` with the same arguments runs only its missing points (without --resume a non-empty DIR
is refused).  Exit code 1 when a point failed, 0 when every point ran.  The sweep logic lives in
:mod:`wrinkletk.sweep`; this module only parses, calls and reports.
"""

from __future__ import annotations

import sys

from wrinkletk.errors import InputError
from wrinkletk.scene import parse_override

from .common import add_scene_arguments, check_out, print_json, scene_from_args

from wrinkletk.sweep import ROW_KEYS  # noqa: F401  (re-exported)


def register(sub) -> None:
    p = sub.add_parser("sweep", help="run a scene over a grid of key values (parallel), CSV + phase diagram",
                       description="Sweep scene keys: every combination of the --vary values is run "
                       "by the reduced or FE model in a pool of worker processes, or on a Dask cluster "
                       "(--scheduler). Rows are journalled as points finish; --resume completes a killed sweep.")
    add_scene_arguments(p)
    p.add_argument("--vary", action="append", default=[], metavar="KEY=V1,V2,...", required=True,
                   help="a scene key and its values (repeatable; the grid is their product)")
    p.add_argument("--model", default="reduced", choices=["reduced", "fe"], help="model (default reduced)")
    p.add_argument("--workers", type=int, default=0, metavar="N",
                   help="worker processes of the local pool or of --scheduler local (default: cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run on a dask.distributed cluster: a scheduler address (tcp://HOST:PORT), or 'local' "
                        "to start a LocalCluster of --workers processes for this sweep (needs "
                        "pip install 'dask[distributed]'; default: the local process pool)")
    p.add_argument("--retries", type=int, default=1, metavar="N",
                   help="reruns of a failed point or one whose worker died (default 1; input errors: none)")
    p.add_argument("--resume", action="store_true",
                   help="complete a killed sweep in --out (same arguments): run only its missing points")
    p.add_argument("--out", default="wrinkletk-sweep", metavar="DIR", help="output folder (must be new "
                   "or empty unless --resume)")
    p.add_argument("--json", action="store_true", help="print {csv, png, points} as one JSON object")
    p.set_defaults(func=run)


def parse_vary(texts: list[str]) -> list[tuple[str, list]]:
    out = []
    for t in texts:
        name, sep, raw = t.partition("=")
        if not sep or not raw.strip():
            raise InputError(f"--vary {t!r}: expected section.key=v1,v2,... (e.g. material.mu_ratio=10,100)")
        if any(name.strip() == n for n, _ in out):
            raise InputError(f"--vary {name.strip()}: the key is given twice; give all its values in one "
                             f"--vary (e.g. {name.strip()}=v1,v2,v3)")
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
    import contextlib

    from wrinkletk import sweep

    if args.workers < 0:
        raise InputError(f"--workers {args.workers}: must be >= 1 (0 = one per core)")
    if args.retries < 0:
        raise InputError(f"--retries {args.retries}: must be >= 0")
    base = scene_from_args(args)
    points = sweep.expand(base, parse_vary(args.vary))  # validates every point before anything runs
    done = 0
    out = check_out(args.out, resume=args.resume)
    if args.resume:
        sweep.check_resume(out, points, args.model)
        done = sum(r.get("status") == "ok" for r in sweep.read_journal(out).values())
    if args.model == "fe":
        from wrinkletk.fe.model import FEModel

        for p in points:  # refuse a point that would not fit before anything runs
            FEModel(p.scene, progress=lambda msg: None).check_memory()
    else:
        from .cmd_screen import check_memory

        for p in points:
            check_memory(p.scene)
    from tqdm import tqdm

    executor = (sweep.dask_executor(args.scheduler, args.workers) if args.scheduler
                else contextlib.nullcontext(None))
    with executor as ex, tqdm(total=len(points), initial=done, desc="sweep", unit="point",
                                 file=sys.stderr) as bar:
        def progress(i, row):
            if row["status"] != "ok":
                tqdm.write(f"point_{i:03d} {points[i].values}: {row['status']}", file=sys.stderr)
            bar.update(1)

        def notify(text):
            tqdm.write(text, file=sys.stderr)

        rows = sweep.run_sweep(points, out, workers=args.workers, model=args.model, executor=ex,
                               progress=progress, retries=args.retries, resume=args.resume, notify=notify)
    csv_path = sweep.write_csv(rows, out / sweep.CSV_NAME)
    png = sweep.phase_diagram(points, rows, out / "phase_diagram.png", model=args.model)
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
