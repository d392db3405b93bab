"""FE checkpoint: the state of a run after every converged increment and every snapshot, so that a
killed run continues from its last increment with the same state (docs/architecture.md, "File
contracts", checkpoint).

``checkpoint.npz`` (atomic write): ``u`` (n_unknown_nodes, 3) float64, the unknown-node
displacement; ``meta`` a strict JSON string with ``scene`` (the resolved scene), ``step`` (index
of the analysis step), ``t`` (pseudo time of u), ``d_next`` (next increment), ``stab`` (viscous
stabilisation: c, dissipated, period, reductions, last_shift, ``settle``: the relax state of an
unfinished settle, :func:`wrinkletk.fe.relax.relax` ``resume``, with its ``t``; null without), ``history`` (the rows of
history.csv so far), ``snapshots`` (the snapshot records, :meth:`wrinkletk.results.Snapshot.record`:
summary entry + ``t`` + ``files``), ``runtime_s``; ``warm_start``: the warm start's record
(:meth:`.warmstart.WarmStart.info`) of a run that started from a reduced field, null without; ``warm_relax``:
the state of an unfinished warm-start relaxation (``t``, ``relax``: :func:`wrinkletk.fe.relax.relax`
``resume``), null once it has finished, so that a run killed in a long relaxation resumes in it.
"""

from __future__ import annotations

import json
import time
import zipfile
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..scene import Scene, model_inputs
from . import output as fo

CHECKPOINT = "checkpoint.npz"


class RelaxCheckpoints:
    """When a long relaxation (snapshot settle, warm-start relaxation) writes a checkpoint: after
    every ``steps``-th accepted step, or after an accepted step that ends more than ``seconds``
    after the last checkpoint (of this relaxation) or its start, whichever comes first.  On small
    meshes a step takes well under a second and the step rule decides; on the 240 h box (3.7 M DOF)
    a step takes 2-8 min, and the time rule bounds the work a kill loses."""

    def __init__(self, steps: int = 5, seconds: float = 300.0, clock=time.perf_counter):
        self.steps, self.seconds, self._clock = int(steps), float(seconds), clock
        self.accepted, self._last = 0, clock()

    def due(self) -> bool:
        """Count one accepted step; True if a checkpoint is due after it (then the clock restarts)."""
        self.accepted += 1
        now = self._clock()
        if self.accepted % self.steps == 0 or now - self._last > self.seconds:
            self._last = now
            return True
        return False


def stab_state(stab) -> dict | None:
    """The JSON state of a :class:`.stabilize.Stabilization` (None: no stabilisation)."""
    if stab is None:
        return None
    return {"c": stab.c, "dissipated": stab.dissipated, "period": stab.period, "reductions": len(stab.history),
            "last_shift": stab.last_shift, "settle": stab.settle_state}


def restore_stab(stab, state: dict | None) -> None:
    """Set a new Stabilization to the state of :func:`stab_state` (nothing if ``state`` is None)."""
    if stab is None or state is None:
        return
    stab.c, stab.dissipated = state["c"], state["dissipated"]
    stab.period = state["period"]
    stab.history = ["reduced"] * state.get("reductions", 0)
    stab.last_shift = float(state.get("last_shift", 0.0))  # absent in older checkpoints
    stab.settle_state = state.get("settle")  # absent in older checkpoints: the settle restarts its shift


def save_checkpoint(out: Path, scene_dict: dict, step: int, t: float, u, stab, d_next, history: list,
                    snapshots: list, runtime: float, warm_start: dict | None = None,
                    warm_relax: dict | None = None) -> None:
    meta = {"scene": scene_dict, "step": step, "t": t, "d_next": d_next, "stab": stab_state(stab),
            "history": history, "snapshots": [s.record() for s in snapshots], "runtime_s": runtime,
            "warm_start": warm_start, "warm_relax": warm_relax}
    fo.atomic_savez(Path(out) / CHECKPOINT, u=np.asarray(u, dtype=np.float64), meta=np.str_(fo.dumps(meta)))


def read_checkpoint(path: str | Path) -> tuple[dict, np.ndarray]:
    """(meta, u) of a checkpoint file; InputError if it is missing or unreadable."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"--resume: no {CHECKPOINT} in {str(p.parent)!r}")
    try:
        with np.load(p, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            u = z["u"].copy()
        meta["scene"]
    except (zipfile.BadZipFile, OSError, ValueError, KeyError, EOFError, TypeError) as exc:
        raise InputError(f"--resume: checkpoint {str(p)!r} is unreadable ({type(exc).__name__}: {exc}); "
                         "start the run again in a new folder") from None
    return meta, u


def _scene_difference(ours: dict, theirs: dict) -> list[str]:
    return sorted(f"{sec}.{k}" for sec in set(ours) | set(theirs)
                  for k in set(ours.get(sec, {})) | set(theirs.get(sec, {}))
                  if ours.get(sec, {}).get(k, "<absent>") != theirs.get(sec, {}).get(k, "<absent>"))


def check_state(out: Path, meta: dict, u: np.ndarray) -> None:
    """Refuse (InputError) a checkpoint that a resumed run cannot continue honestly: non-finite
    displacements, or a recorded snapshot whose files are not in ``out`` any more (the summary
    would list files that do not exist)."""
    bad = int(np.count_nonzero(~np.isfinite(u)))
    if bad:
        raise InputError(f"--resume: the checkpoint in {str(out)!r} holds {bad} NaN or inf displacement values; "
                         "it cannot be continued, start the run again in a new folder")
    for rec in meta.get("snapshots", []):
        for name in rec.get("files", []):
            if not (Path(out) / name).is_file():
                raise InputError(f"--resume: snapshot file {name!r} of the checkpoint is missing from {str(out)!r}; "
                                 "restore it, or start the run again in a new folder")


def load_checkpoint(out: Path, scene, n_nodes: int) -> dict:
    """The checkpoint's meta with ``u``, after checking that it belongs to ``scene`` (the sections the FE
    model reads, :func:`wrinkletk.scene.model_inputs`; keys added to the scene since it was written take
    today's defaults) and to a mesh of ``n_nodes`` unknown nodes."""
    p = Path(out) / CHECKPOINT
    meta, u = read_checkpoint(p)
    ours = json.loads(fo.dumps(scene.inputs("fe")))
    try:
        theirs = json.loads(fo.dumps(Scene.from_dict(meta["scene"], source=str(p)).inputs("fe")))
    except InputError:
        theirs = model_inputs(meta["scene"], "fe")
    if ours != theirs:
        raise InputError(f"--resume: the scene differs from the one of the checkpoint in {str(out)!r} "
                         f"(keys: {', '.join(_scene_difference(ours, theirs))})")
    if u.shape != (n_nodes, 3):
        raise InputError(f"--resume: checkpoint field shape {u.shape} does not match the mesh")
    check_state(out, meta, u)
    meta["u"] = u
    return meta
