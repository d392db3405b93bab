"""``wrinkletk screen``: run the reduced (spectral FvK) model on a scene (docs/architecture.md, Command line).

Writes, in --out (only what the scene's [output] asks for): a field npz and a PNG per snapshot and
summary.json.  Without --out nothing is written to disk.  --json prints the summary on stdout;
progress goes to stderr.
"""

from __future__ import annotations

import sys
import time

from wrinkletk.reduced.model import Progress as ModelProgress

from .common import add_scene_arguments, check_out, print_json, print_summary, scene_from_args, warn_box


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


def _size(n: int) -> str:
    return f"{n:,}" if n < 10**9 else f"~1e{len(str(n)) - 1}"


def check_memory(scene) -> None:
    """Refuse (InputError, exit 2), before anything is allocated, a scene whose reduced-model grid
    would need more than 80 % of the available memory (:func:`wrinkletk.reduced.grid.memory_estimate`
    on the grid of :func:`wrinkletk.reduced.model.grid_shape`)."""
    from wrinkletk.errors import InputError
    from wrinkletk.fe.model import available_memory
    from wrinkletk.reduced.grid import memory_estimate
    from wrinkletk.reduced.model import grid_shape

    ny, nx = grid_shape(scene)
    need, have = memory_estimate(nx, ny), available_memory()
    if need > 0.8 * have:
        gib = f"about {need / 2**30:.3g}" if need < 2**30 * 10**15 else "more than 1e15"
        raise InputError(f"scene needs {gib} GiB (reduced-model grid {_size(nx)} x {_size(ny)} points), more "
                         f"than 80 % of the available {have / 2**30:.1f} GiB: reduce geometry.Lx/Ly or "
                         "reduced.points_per_wavelength")


def run_scene(scene, out=None, progress: Progress | None = None):
    """Run the reduced model (output folder and memory checked first), write the requested outputs;
    returns (Result, summary dict)."""
    from wrinkletk.reduced.model import run_scene as _run

    if out is not None:
        check_out(out)
    warn_box(scene, "wrinkletk")
    check_memory(scene)
    return _run(scene, out, progress or Progress(False))


def run(args) -> int:
    scene = scene_from_args(args)
    progress = Progress(not args.quiet)
    result, summary = run_scene(scene, args.out, progress)  # checks --out, the box and the memory first
    if args.json:
        print_json(summary)
    else:
        print_summary(summary, args.out)
    return 0
