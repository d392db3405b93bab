"""Faults that the tests inject from outside the product code (no hooks in wrinkletk).

- :class:`StopAfter`: a progress callback of :class:`wrinkletk.fe.model.FEModel` that raises
  ``SolverError("stopped after N increments")`` once N converged increments are reported (the
  model reports each one with a message starting "fe: step ", right after its checkpoint is
  written): a run cut after N increments, as a kill would leave it.
- :class:`DieAt`: a point runner for :func:`wrinkletk.sweep.run_sweep` (``point_runner=``) that
  kills its worker process (``os._exit``) or hangs on chosen points, then runs the point as usual.
- ``python tests/fault_injection.py stop-after N fe ARGS...``: ``wrinkletk fe ARGS...`` with
  :class:`StopAfter` (N) wrapped around the model's progress (also under ``mpirun``: every rank
  counts its increments and stops at the same one).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a script: the tests folder itself is not a package
    sys.path.insert(0, str(Path(__file__).resolve().parent))


class StopAfter:
    """Progress callback: passes each message on to ``inner`` (default: none), raises SolverError after
    ``n`` converged increments."""

    def __init__(self, n: int, inner=None):
        self.n, self.inner, self.count = int(n), inner, 0

    def __call__(self, msg: str) -> None:
        if self.inner is not None:
            self.inner(msg)
        if msg.startswith("fe: step "):
            self.count += 1
            if self.count >= self.n:
                from wrinkletk.errors import SolverError

                raise SolverError(f"stopped after {self.n} increments (fault injected by the test)")


class DieAt:
    """Sweep point runner: the worker running a point whose folder path ends with ``/SUFFIX`` of one of
    ``specs`` (``"SUFFIX"``, ``"SUFFIX:once"`` or ``"SUFFIX:hang"``) dies with ``os._exit(17)`` (``:once``:
    only the first time, marked by a flag file in the point folder; ``:hang``: sleeps 600 s instead);
    every other point runs with :func:`wrinkletk.sweep.run_model`.  Picklable (a module-level class),
    so that it reaches spawn and Dask workers."""

    def __init__(self, *specs: str):
        self.specs = [s.strip() for s in specs if s.strip()]

    def __call__(self, scene, folder, model):
        from wrinkletk import sweep

        if folder is not None:
            for spec in self.specs:
                suffix, _, mode = spec.partition(":")
                if not ("/" + str(folder).replace(os.sep, "/")).endswith("/" + suffix.strip("/")):
                    continue
                if mode == "hang":
                    time.sleep(600)
                    break
                flag = Path(folder) / ".test-exit-done"
                if mode == "once" and flag.exists():
                    break
                flag.touch()
                os._exit(17)
        return sweep.run_model(scene, folder, model)


def _cli_with_stop_after(n: int, argv: list[str]) -> int:
    """``wrinkletk ARGV`` with every FEModel's progress wrapped in StopAfter(n)."""
    from wrinkletk.fe import model as fm
    from wrinkletk_cli.main import main

    init = fm.FEModel.__init__

    def patched(self, scene, progress=None, **kw):
        default = progress or (lambda msg: print(msg, file=sys.stderr, flush=True))
        init(self, scene, progress=StopAfter(n, default), **kw)

    fm.FEModel.__init__ = patched
    return main(argv)


if __name__ == "__main__":
    if len(sys.argv) < 3 or sys.argv[1] != "stop-after":
        sys.exit("usage: python tests/fault_injection.py stop-after N COMMAND ARGS...")
    sys.exit(_cli_with_stop_after(int(sys.argv[2]), sys.argv[3:]))
