"""``wrinkletk design``: the window of eps_p/eps_c where a target pattern is stable (issue 18).

    wrinkletk design [SCENE.toml] [--set key=value]... [--mu 5,10,100 | --mu 5:1000:4]
        [--target hexagons|stripes|labyrinth] [--protocol both|one-step|sequential]
        [--grid 0.9,1.02,1.1,1.25,1.5] [--seeds 3] [--stretch-fractions 0.6,0.8] [--wavelengths 8]
        [--tol 0.02] [--max-rounds 8] [--fe-table CSV|none] [--workers N] [--scheduler ADDRESS|local]
        [--retries N] [--resume] [--out DIR] [--json]

For every modulus ratio and protocol the reduced model runs on a small periodic box (--wavelengths
onset wavelengths a side, commensurate with the hexagonal lattice) at the eps_p/eps_c values of
--grid, --seeds noise seeds each; the window's edges are then refined by bisection to --tol.
Sequential loading uses a stretch_y of a fraction of the stripe-stage limit, the best of
--stretch-fractions per material.  Writes into --out: design_points.csv, recommendation.json,
design_map.png, design.json and one sweep folder per round (round_NN/, journal + resume as
``wrinkletk sweep``).  --scene keys set by every point (mu_ratio, loading, Lx, Ly, seed) are
refused in --set.  Method, outputs and thresholds: docs/design.md.  The logic lives in
:mod:`wrinkletk.design`; this module only parses, checks, calls and reports.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from wrinkletk.errors import InputError

from .common import add_scene_arguments, check_out, number_text, print_json

# the request's field names in the library's messages -> the options that set them
OPTION_OF = {"mu_ratios": "--mu", "target": "--target", "protocols": "--protocol", "x_grid": "--grid",
             "seeds": "--seeds", "stretch_fractions": "--stretch-fractions", "wavelengths": "--wavelengths",
             "tol": "--tol", "max_rounds": "--max-rounds"}
PROTOCOL_CHOICES = {"both": ("monotonic", "sequential"), "one-step": ("monotonic",), "sequential": ("sequential",)}


def register(sub) -> None:
    from wrinkletk.design import TARGETS, Request

    d = Request()
    p = sub.add_parser("design", help="design map: the eps_p/eps_c window of a stable target pattern",
                       description="Map modulus ratio x eps_p/eps_c with the reduced model (both loading protocols, "
                       "several noise seeds per point), find the window where the target pattern is stable by "
                       "bisection of its edges, and recommend an operating point (docs/design.md).")
    add_scene_arguments(p)
    p.add_argument("--mu", default=",".join(f"{m:g}" for m in d.mu_ratios), metavar="LIST|LO:HI:N",
                   help="modulus ratios mu_f/mu_s: a list (5,10,100) or LO:HI:N log-spaced values (default %(default)s)")
    p.add_argument("--target", default=d.target, choices=list(TARGETS), help="pattern to keep (default %(default)s)")
    p.add_argument("--protocol", default="both", choices=list(PROTOCOL_CHOICES),
                   help="loading protocols to map (default %(default)s)")
    p.add_argument("--grid", default=",".join(f"{x:g}" for x in d.x_grid), metavar="LIST",
                   help="starting eps_p/eps_c values, increasing (default %(default)s)")
    p.add_argument("--seeds", type=int, default=d.seeds, metavar="N", help="noise seeds per point (default %(default)s)")
    p.add_argument("--stretch-fractions", default=",".join(f"{f:g}" for f in d.stretch_fractions), metavar="LIST",
                   help="candidate sequential stretches as fractions of the stripe-stage limit (default %(default)s)")
    p.add_argument("--wavelengths", type=int, default=d.wavelengths, metavar="N",
                   help="box side in onset wavelengths (default %(default)s)")
    p.add_argument("--tol", type=float, default=d.tol, metavar="T",
                   help="edge tolerance in eps_p/eps_c: bracket width at which bisection stops (default %(default)s)")
    p.add_argument("--max-rounds", type=int, default=d.max_rounds, metavar="N",
                   help="bisection rounds at most (default %(default)s)")
    p.add_argument("--fe-table", default=None, metavar="CSV",
                   help="cross-model CSV whose FE points to mark on the map (default: the repository's "
                        "validation/report/cross/cross_models.csv when present; 'none': no FE points)")
    p.add_argument("--workers", type=int, default=0, metavar="N",
                   help="worker processes of the local pool or of --scheduler local (default: cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run on a dask.distributed cluster (tcp://HOST:PORT or 'local'; as wrinkletk sweep)")
    p.add_argument("--retries", type=int, default=1, metavar="N", help="reruns of a failed run (default 1)")
    p.add_argument("--resume", action="store_true", help="complete an interrupted map in --out (same arguments)")
    p.add_argument("--out", default="wrinkletk-design", metavar="DIR",
                   help="output folder (must be new or empty unless --resume)")
    p.add_argument("--json", action="store_true", help="print {csv, json, png, recommendation} as one JSON object")
    p.set_defaults(func=run)


EXAMPLES = {"--mu": "5,10,100 or LO:HI:N such as 5:1000:4", "--grid": "0.9,1.02,1.1,1.25,1.5",
            "--stretch-fractions": "0.6,0.8"}


def floats(option: str, text: str) -> list[float]:
    """A comma list of numbers; InputError naming the option (and an example of it) otherwise."""
    try:
        vals = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        vals = []
    if not vals or not all(math.isfinite(v) for v in vals):
        raise InputError(f"{option} {text!r}: expected comma-separated numbers (e.g. {EXAMPLES.get(option, '1,2,3')})")
    return vals


def mu_values(text: str) -> list[float]:
    """--mu: a list, or LO:HI:N log-spaced values."""
    if ":" not in text:
        return floats("--mu", text)
    parts = text.split(":")
    try:
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
        if len(parts) != 3 or not (0 < lo < hi and 2 <= n <= 50):
            raise ValueError
    except (ValueError, IndexError):
        raise InputError(f"--mu {text!r}: expected LO:HI:N with 0 < LO < HI and 2 <= N <= 50 "
                         "(e.g. 5:1000:4), or a list (5,10,100)") from None
    return [lo * (hi / lo) ** (i / (n - 1)) for i in range(n)]


def default_fe_table() -> Path | None:
    """The repository's committed cross-model table, when this is a source checkout that has one."""
    import wrinkletk

    p = Path(wrinkletk.__file__).resolve().parent.parent / "validation" / "report" / "cross" / "cross_models.csv"
    return p if p.is_file() else None


def request_of(args):
    """The :class:`wrinkletk.design.Request` of the options (checked later, with the scene)."""
    from wrinkletk.design import Request

    return Request(mu_ratios=tuple(mu_values(args.mu)), target=args.target,
                   protocols=PROTOCOL_CHOICES[args.protocol], x_grid=tuple(floats("--grid", args.grid)),
                   seeds=args.seeds, stretch_fractions=tuple(floats("--stretch-fractions", args.stretch_fractions)),
                   wavelengths=args.wavelengths, tol=args.tol, max_rounds=args.max_rounds)


def check(args):
    """Everything checked before any work: (request, base scene, out folder)."""
    from wrinkletk import design

    if args.workers < 0:
        raise InputError(f"--workers {args.workers}: must be >= 1 (0 = one per core)")
    if args.retries < 0:
        raise InputError(f"--retries {args.retries}: must be >= 0")
    req = request_of(args)
    base = design.base_scene(args.scene, args.overrides)
    try:
        design.check_request(req, base)
    except InputError as exc:
        text = str(exc)
        for name, option in OPTION_OF.items():
            if text.startswith(name + " = "):
                raise InputError(f"{option} {text[len(name) + 3:]}") from None
        raise
    out = check_out(args.out, resume=args.resume, resume_file=design.DEFINITION)
    from .cmd_screen import check_memory

    for mu in req.mu_ratios:
        check_memory(design.point_scene(base, float(mu), "monotonic", None, req.x_grid[-1], 0, req.wavelengths)[0])
    return req, base, out


def window_text(w: dict) -> str:
    if not w.get("found"):
        return "no window"

    def side(e):
        return (f"open at {e['eps_over_c']:.3g}" if e["open"] else f"{e['eps_over_c']:.3f} +- {e['uncertainty']:.3f}")

    return (f"{side(w['lower'])} .. {side(w['upper'])} eps_c (eps_p {number_text(w['eps_p'][0], '.4g')} .. "
            f"{number_text(w['eps_p'][1], '.4g')})")


def report(rec: dict, files: dict, failed: int) -> None:
    for m in rec["materials"]:
        line = f"mu_f/mu_s {m['mu_ratio']:g} (eps_c {m['eps_c']:.4g}): one-step {window_text(m['one_step'])}" \
            if "one_step" in m else f"mu_f/mu_s {m['mu_ratio']:g} (eps_c {m['eps_c']:.4g}):"
        if "sequential" in m:
            line += f"; sequential (stretch {m['sequential']['fraction']:g} s_max) {window_text(m['sequential'])}"
        print(line)
    print(f"{rec['runs']} runs in {rec['rounds']} rounds ({rec['ran_now']} run now, {failed} seed rows failed); "
          f"wrote {files['csv']}, {files['json']} and {files['png']}")


def run(args) -> int:
    import contextlib

    from tqdm import tqdm

    from wrinkletk import design, sweep

    req, base, out = check(args)
    table = None if (args.fe_table or "").lower() == "none" else (args.fe_table or default_fe_table())
    fe_points = design.read_fe_points(table)
    executor = (sweep.dask_executor(args.scheduler, args.workers) if args.scheduler
                else contextlib.nullcontext(None))
    with executor as ex, tqdm(desc="design", unit="run", file=sys.stderr) as bar:
        def progress(r, i, row):
            if row["status"] != "ok":
                tqdm.write(f"round {r} point_{i:03d} {row.get('mu_ratio')}: {row['status']}", file=sys.stderr)
            bar.update(1)

        result = design.run_design(req, base, out, workers=args.workers, executor=ex, retries=args.retries,
                                   resume=args.resume, progress=progress,
                                   notify=lambda text: tqdm.write(text, file=sys.stderr))
    files = design.write_outputs(result, out, fe_points=fe_points)
    rec = result["recommendation"]
    if args.json:
        print_json({**files, "recommendation": rec, "failed": result["failed"]})
    else:
        report(rec, files, result["failed"])
    if result["failed"]:
        print(f"design: {result['failed']} seed runs failed (status column of {files['csv']})", file=sys.stderr)
        return 1
    return 0
