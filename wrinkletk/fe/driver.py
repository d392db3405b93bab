"""The protocol driver of the FE model: the analysis steps of the load path, marched one after
the other with checkpoints, snapshots and progress (docs/architecture.md, "Data path").

:class:`ProtocolDriver` runs an :class:`.model.FEModel` into an output folder: it restores a
checkpoint (resume) or starts from the homogeneous state (or the relaxed warm start), then for
every analysis step (:meth:`wrinkletk.loadpath.LoadPath.steps`) calibrates the viscous
stabilisation and marches to its pseudo-time targets (:func:`.loading.march`).  A checkpoint is
written after every converged increment, every failed attempt (with the cut-back increment to try
next), every snapshot and every few steps of a long settle (:mod:`.checkpoint`); snapshots are
written as they are reached (:meth:`.model.FEModel.snapshot`, the shared writer of
:mod:`wrinkletk.results`); history.csv and summary.json at the end.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..results import Result, Snapshot, write_summary
from . import output as fo
from .checkpoint import restore_stab
from .stabilize import Stabilization


class ProtocolDriver:
    """One run of ``model`` into ``out``."""

    def __init__(self, model, out: str | Path):
        self.model, self.out = model, Path(out)
        self.t_start = time.perf_counter()

    # ------------------------------------------------------------------ start
    def _start(self, resume: bool) -> None:
        """The state at the start: a checkpoint's, the relaxed warm start, or t = 0."""
        m = self.model
        state = m._load_checkpoint(self.out) if resume else None
        self.state = state
        self.history: list = state["history"] if state else []
        self.snaps: list = [Snapshot.from_record(r) for r in state["snapshots"]] if state else []
        self.step0 = state["step"] if state else 0
        self.t, self.u, self.d_next = (state["t"], state["u"], state["d_next"]) if state else (0.0, None, None)
        self.runtime0 = state.get("runtime_s", 0.0) if state else 0.0
        self.warm_t = None
        self.warm_info = state.get("warm_start") if state else (m.warm.info() if m.warm is not None else None)
        self.warm_relax = None
        unfinished = state.get("warm_relax") if state else None
        if state is None and m.warm is not None:
            self.t = m.warm.eps_p
            m.progress(f"fe: warm start from the reduced snapshot at eps_p {self.t:.6g} ({m.warm.pattern}, "
                       f"{Path(m.warm.field).name})")
            u0, resume_relax = m.warm_field(), None
        elif unfinished is not None:  # killed in the warm-start relaxation: go on with it
            m.progress(f"fe: resuming the warm-start relaxation at eps_p {self.t:.6g}")
            u0, resume_relax = self.u, unfinished["relax"]
        else:
            return
        self.k, self.stab, self.warm_t = 0, None, self.t
        self.u, self.warm_static = m.relax_warm_start(u0, self.t, self.history, on_relax=self.on_warm_relax,
                                                      resume=resume_relax)
        self.warm_relax = None

    def runtime(self) -> float:
        return self.runtime0 + time.perf_counter() - self.t_start

    def checkpoint(self, t, u, d_next, history=None) -> None:
        self.model._save_checkpoint(self.out, self.k, t, u, self.stab, d_next,
                                    self.history if history is None else history, self.snaps, self.runtime(),
                                    warm_start=self.warm_info, warm_relax=self.warm_relax)

    # ------------------------------------------------------------------ march callbacks
    def on_increment(self, row, u, t) -> None:
        """After a converged increment: history row, checkpoint, progress line."""
        row = dict(row, step=self.k)
        self.history.append(row)
        self.d_next = row.get("d_next", self.st.d_max)
        self.t_now, self.u_now = t, u
        self.checkpoint(t, u, self.d_next)
        eps, s = self.model._stretch(t)
        msg = f"fe: step {self.k + 1} t {t:.6g} eps_p {eps:.6g} stretch_y {s:.4g}: {row.get('iterations')} Newton its"
        if "ratio" in row:
            msg += f", ALLSD/ALLIE {row['ratio']:.2e}"
        if row.get("negative"):
            msg += ", negative curvature"
        self.model.progress(msg)

    def on_snapshot(self, t, u, last_row) -> None:
        """At a target: write the snapshot, checkpoint, progress line."""
        sn = self.model.snapshot(self.out, t, u, len(self.snaps), static=last_row.get("static", True))
        self.snaps.append(sn)
        self.checkpoint(t, u, self.d_next)
        self.model.progress(f"fe: snapshot {len(self.snaps)} at eps_p {sn.eps_p:.6g}, stretch_y {sn.stretch_y:.4g}: "
                            f"{sn.descriptors['pattern']}, amplitude_ptp {sn.descriptors['amplitude_ptp']:.3g}")

    def on_relax(self, u, t, row) -> None:
        """During a long settle: checkpoint of the partly relaxed state.  The work of the unfinished
        settle goes into the checkpoint's history (not into the running history: the finished
        settle's own row replaces it), so that a resumed run counts it."""
        partial = {"kind": "settle", "t_from": t, "t_to": t, "ok": False, "partial": True, "step": self.k,
                   "iterations": row.get("settle_steps", row["step"]),
                   "krylov_iterations": row.get("settle_krylov", 0),
                   "reason": "unfinished settle at the checkpoint (its work so far; a resumed run "
                             "relaxes on from its state)"}
        self.checkpoint(t, u, self.d_next, self.history + [partial])
        self.model.progress(f"fe: relaxing at eps_p {self.model._stretch(t)[0]:.6g}: step {row['step']}, static "
                            f"residual {row['residual_after']:.3g} (shift {row['shift']:.3g}), checkpoint written")

    def on_warm_relax(self, u, t, row) -> None:
        """During the warm-start relaxation: checkpoint of the partly relaxed state with the relax
        state (``warm_relax``), so that a killed run resumes in the relaxation on its uninterrupted
        path; its work so far goes into the checkpoint's history as a partial "warm" row (as
        :meth:`on_relax` does for a settle)."""
        self.warm_relax = {"t": t, "relax": row["resume"]}
        partial = {"kind": "warm", "t_from": t, "t_to": t, "ok": False, "partial": True, "step": 0,
                   "shift": row["shift"], "iterations": row["warm_steps"], "krylov_iterations": row["warm_krylov"],
                   "reason": "unfinished warm-start relaxation at the checkpoint (its work so far; a resumed run "
                             "relaxes on from its state)"}
        self.checkpoint(t, u, None, self.history + [partial])
        self.model.progress(f"fe: warm-start relaxation at eps_p {t:.6g}: static residual {row['residual_after']:.3g}"
                            f" (shift {row['shift']:.3g}), checkpoint written")

    def on_attempt(self, row) -> None:
        """A row that is not a converged increment (failed attempt, relaxation).  After a failed
        increment: checkpoint of the state it started from with the next increment to try
        (``d_next``, cut back; the stabilisation with a halved c), so that a run killed in the next
        attempt resumes there instead of repeating the failed one; progress line."""
        self.history.append(dict(row, step=self.k))
        if row.get("kind") != "increment" or row.get("ok") or "d_next" not in row:
            return
        self.d_next = row["d_next"]
        u = self.u_now if self.u_now is not None else np.zeros((self.model.asm.n_nodes, 3))  # march's start at t = 0
        self.checkpoint(self.t_now, u, self.d_next)
        self.model.progress(f"fe: step {self.k + 1} increment t {row['t_from']:.6g} -> {row['t_to']:.6g} failed "
                            f"({row.get('reason', 'no convergence')}, {row.get('iterations', 0)} Newton its); "
                            f"next increment {self.d_next:.3g}, checkpoint written")

    # ------------------------------------------------------------------ steps
    def _stabilization(self, st, M_data, resuming: bool):
        sc = self.model.scene
        if M_data is None:
            return None
        stab = Stabilization(M_data, fraction=sc.fe.stabilize, max_ratio=sc.fe.max_dissipation_ratio,
                             period=st.period)
        if resuming:
            restore_stab(stab, self.state["stab"])
        return stab

    def _targets(self, k: int, st, resuming: bool) -> tuple[float, list]:
        """(t0, the targets of step k still to reach): a resumed step starts at the checkpoint's t and
        repeats a target it stands on if its snapshot was not written."""
        t0 = self.t if resuming else max(st.t0 if k > 0 else 0.0, self.t)
        done_t = {s.t for s in self.snaps}
        return t0, [x for x in st.targets if x > t0 or (x == t0 and x not in done_t)]

    def run_step(self, k: int, st, M_data) -> None:
        """March analysis step k (:class:`wrinkletk.loadpath.Step`) to its targets."""
        m, sc = self.model, self.model.scene
        resuming = self.state is not None and k == self.step0
        self.k, self.st = k, st
        self.stab = self._stabilization(st, M_data, resuming)
        t0, targets = self._targets(k, st, resuming)
        if not targets:
            return
        d0 = self.d_next if (self.d_next and resuming) else st.d_max
        self.d_next = d0
        if self.warm_t is not None and k == 0 and targets[0] == self.warm_t:  # warm start at a snapshot load
            self.on_snapshot(self.warm_t, self.u, {"static": self.warm_static})  # as a snapshot settle's
            targets = targets[1:]
            if not targets:
                return
        base = len(self.history)
        self.t_now, self.u_now = t0, self.u
        res = m.march_to(targets, t0=t0, u0=self.u, stab=self.stab, d0=d0, d_max=st.d_max, d_min=1e-6 * st.d_max,
                      inertia=sc.fe.inertia, on_increment=self.on_increment, on_snapshot=self.on_snapshot,
                      on_attempt=self.on_attempt, on_relax=self.on_relax)
        # the complete record of this step (failed attempts, relaxation) replaces the callback rows
        self.history[base:] = [dict(h, step=k) for h in res.history]
        self.t, self.u = res.snapshots[-1][0], res.snapshots[-1][1]

    # ------------------------------------------------------------------ run
    def run(self, resume: bool = False) -> Result:
        """Build, march every analysis step, write history.csv and summary.json; the Result."""
        m = self.model
        m.check_memory()
        m.build()
        self._start(resume)
        steps = m.steps()
        M_data = m.asm.mass_data() if m.scene.fe.stabilize > 0 else None
        for k in range(self.step0, len(steps)):
            self.run_step(k, steps[k], M_data)
        fo.write_csv(self.out / "history.csv", self.history)
        result = Result(model="fe", scene=m.scene.to_dict(), snapshots=self.snaps, runtime_s=self.runtime(),
                        files=["history.csv"], info=m.run_info(self.history))
        # the warm start's record: the model's source, or the checkpoint's on a resume (no source read then)
        result.info["warm_start"] = self.warm_info
        # mesh.dof counts the unknowns (periodic images share their node's); node_dof every mesh node's three
        result.info["mesh"] = {**result.info["mesh"], "node_dof": 3 * m.size["nodes"]}
        write_summary(result, self.out, m.layout)
        return result
