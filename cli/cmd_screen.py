"""``wrinkletk screen``: run the reduced (spectral FvK) model on a scene (DESIGN.md, Command line).

Writes, in --out (only what the scene's [output] asks for): a field npz and a PNG per snapshot and
summary.json.  Without --out nothing is written to disk.  --json prints the summary on stdout;
progress goes to stderr.
"""

from __future__ import annotations

import sys
import time

from wrinkletk.errors import InputError

from .common import add_scene_arguments, print_json, scene_from_args


def register(sub) -> None:
    p = sub.add_parser("screen", help="reduced spectral model: fast pattern screening of a scene",
                       description="Run the reduced spectral FvK model (issue 3) on a scene: quasi-static "
                       "loading, snapshots at the scene's eps_p values.")
    add_scene_arguments(p)
    p.add_argument("--out", metavar="DIR", help="output folder (summary.json, field npz, PNG)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


class Progress:
    """One line on stderr at most every ``every`` seconds (stage, step, energy, residual)."""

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
    from wrinkletk.reduced.model import ReducedModel
    from wrinkletk.results import write_result

    if scene.output.von_mises:
        raise InputError("output.von_mises = true: the reduced model has no 3D stress field (use it with fe); "
                         "set output.von_mises = false")
    if scene.output.vtu:
        raise InputError("output.vtu = true: VTU output is FE only; set output.vtu = false")
    progress = progress or Progress(False)
    model = ReducedModel(scene, progress=progress)
    g, info = model.grid, model.meta()
    progress.note(f"reduced model: {g.nx} x {g.ny} grid ({info['resolution']['points_per_wavelength']:.1f} points "
                  f"per wavelength {model.wavelength:.3g} h), eps_c = {model.eps_c:.5g} ({model.onset_source}), "
                  f"C3 = {model.C3:.3g}")
    result = model.run()
    if out is not None:
        write_result(result, out, fields=bool(scene.output.fields), plots=bool(scene.output.plots))
    else:
        for s in result.snapshots:
            s.analyse()
    return result, result.summary()


def run(args) -> int:
    scene = scene_from_args(args)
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
