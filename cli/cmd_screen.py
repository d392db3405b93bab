"""``wrinkletk screen``: run the reduced (spectral FvK) model on a scene (DESIGN.md, Command line).

Writes, in --out (only what the scene's [output] asks for): a field npz and a PNG per snapshot and
summary.json.  Without --out nothing is written to disk.  --json prints the summary on stdout;
progress goes to stderr.
"""

from __future__ import annotations

import sys
import time

from wrinkletk.reduced.model import Progress as ModelProgress

from .common import add_scene_arguments, check_out, print_json, scene_from_args


def register(sub) -> None:
    p = sub.add_parser("screen", help="reduced spectral model: fast pattern screening of a scene",
                       description="Run the reduced spectral FvK model (issue 3) on a scene: quasi-static "
                       "loading, snapshots at the scene's eps_p values.")
    add_scene_arguments(p)
    p.add_argument("--out", metavar="DIR", help="output folder (summary.json, field npz, PNG)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


class Progress(ModelProgress):
    """The reduced model's progress (:class:`wrinkletk.reduced.model.Progress`) on stderr: one line
    at most every ``every`` seconds (stage, step, energy, residual) and the notes."""

    def __init__(self, enabled: bool = True, every: float = 1.0):
        self.enabled, self.every = enabled and sys.stderr is not None, every
        self._t = 0.0
        self._t0 = time.perf_counter()

    def __call__(self, label, info, E, res):
        if not self.enabled:
            return
        t = time.perf_counter()
        if t - self._t >= self.every:
            self._t = t
            print(f"  [{t - self._t0:6.1f} s] {label}: step {info.steps}, E = {E:.6g}, residual = {res:.2e}",
                  file=sys.stderr, flush=True)

    def note(self, text: str) -> None:
        if self.enabled:
            print(text, file=sys.stderr, flush=True)


def run_scene(scene, out=None, progress: Progress | None = None):
    """Run the reduced model, write the requested outputs; returns (Result, summary dict)."""
    from wrinkletk.reduced.model import run_scene as _run

    return _run(scene, out, progress or Progress(False))


def run(args) -> int:
    scene = scene_from_args(args)
    if args.out is not None:
        check_out(args.out)
    progress = Progress(not args.quiet)
    result, summary = run_scene(scene, args.out, progress)
    if args.json:
        print_json(summary)
    else:
        for s in summary["snapshots"]:
            print(f"eps_p = {s['eps_p']:.5g}  stretch_y = {s['stretch_y']:g}  energy = {s['energy']:.4g}  "
                  f"rms = {s['amplitude_rms']:.3g} h  wavelength = {s['wavelength']:.4g} h  "
                  f"pattern = {s['pattern']}  ({s['stop']}, {s['steps']} steps)")
        print(f"runtime {summary['runtime_s']:.1f} s" + (f"; wrote {args.out}/summary.json" if args.out else ""))
    return 0
