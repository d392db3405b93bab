"""Adaptive load increments in the film expansion eps_p (paper Sec. 2: monotonic expansion).

Each increment eps -> eps + d solves R(u; eps + d) = 0 by :func:`newton.newton` from a
predictor: the previous solution plus the increment of the homogeneous state,
u_pred = u_n + u_hom(l(eps + d)) - u_hom(l(eps)) (:mod:`.states`; the homogeneous part of
the response is then exact and Newton only corrects the inhomogeneous part), when a film
stretch function ``stretch(eps_p) -> l`` is given, else the secant extrapolation
u_n + (u_n - u_{n-1}) d / d_{n-1}.  Step control (ABAQUS-like): a failed increment (no
convergence in ``max_iter`` or a SolverError) is cut back by ``cut``; an increment that
converges in at most ``easy_iterations`` grows the next one by ``grow``, up to ``d_max``;
the targets in ``eps_targets`` are hit exactly (snapshots).

:func:`march` is the general driver behind :func:`ramp`: a load path t -> (layer
constants, prescribed displacements, homogeneous state) on a pseudo time t, with
optional viscous stabilisation (:mod:`.stabilize`; ABAQUS automatic stabilization),
curvature / inertia monitoring of the static tangent (negative curvature = past a
bifurcation or on an unstable branch), relaxation at the snapshot targets and a callback
after every converged increment (checkpoints, progress).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..errors import SolverError
from .assembly import Assembler
from .checkpoint import RelaxCheckpoints
from .linsolve import LinearSolver
from .newton import newton
from .relax import relax
from .stabilize import Stabilization
from .states import homogeneous_displacement


@dataclass
class RampResult:
    snapshots: list = field(default_factory=list)  # (t, u copy, NewtonResult) at each target
    history: list = field(default_factory=list)  # per attempted increment: t_from, t_to, ok, iterations, ...


@dataclass
class LoadPoint:
    """The load at pseudo time t: ``layer`` kwargs of :meth:`Assembler.set_layers`; ``target``
    (n_unknown_nodes, 3) values of the prescribed displacements (only the fixed DOFs are
    used; None = 0); ``u_hom`` the homogeneous state (predictor; None = secant predictor)."""

    layer: dict
    target: np.ndarray | None = None
    u_hom: np.ndarray | None = None


def work_totals(history: list) -> dict:
    """Work of a run from its history rows (failed attempts included): converged increments,
    Newton iterations of the increments (converged or not) and of static solves (the warm
    start's first attempt), relaxation steps (snapshot settle, warm-start relaxation: one linear
    solve each), Krylov iterations of everything."""
    def its(h):
        v = h.get("iterations", 0)
        return int(v) if v is not None and v > 0 else 0

    return {"increments": sum(1 for h in history if h.get("kind") == "increment" and h.get("ok")),
            "failed_attempts": sum(1 for h in history if h.get("kind") == "increment" and not h.get("ok")),
            "newton_iterations": sum(its(h) for h in history if h.get("kind") in ("increment", "static")
                                     or (h.get("kind") == "warm" and not h.get("shift"))),
            "relax_steps": sum(its(h) for h in history if h.get("kind") == "settle"
                               or (h.get("kind") == "warm" and h.get("shift"))),
            "krylov_iterations": int(sum(h.get("krylov_iterations", 0) or 0 for h in history))}


def run_statistics(history: list) -> dict:
    """The run statistics of a history (summary.json): :func:`work_totals`, the largest ratio of
    dissipated to internal energy of a converged increment, whether a negative curvature was met."""
    return {**work_totals(history),
            "max_dissipation_ratio": max([h.get("ratio", 0.0) for h in history if h.get("ok")] or [0.0]),
            "negative_curvature": any(h.get("negative") for h in history)}


def _factor_negative(A, free) -> int:
    """Number of negative eigenvalues of the free-free block (symmetric LDL^T inertia)."""
    from .onset import _Factor

    Ac = A.tocsr()
    return _Factor(Ac[free][:, free].tocsc()).n_negative


class _March:
    """The state of one :func:`march` (the current t, u, increment d, last Newton / relaxation
    result) and its steps: one attempted increment (:meth:`attempt`), the advance to a target
    (:meth:`advance`), the relaxation and static check at a target (:meth:`finish`).

    History rows: t_from, t_to, ok, iterations, kind ("increment", "settle", "static"),
    shift (c/dt), dissipated (ALLSD), strain_energy (E), ratio (ALLSD/E), viscous_residual
    (||c/dt M* du||_inf on the free DOFs: how far from static equilibrium), curvature
    (Rayleigh quotient w^T K w / w^T M w of the static tangent along the inhomogeneous part
    w of the increment; < 0: negative curvature), negative (True if curvature < 0 or the
    inertia, if requested, is non-zero), n_negative (inertia of K_ff; direct LDL^T, only with
    ``inertia=True``), min_newton_curvature, krylov_iterations / krylov_negative (iterative
    linear solvers: Krylov iterations of the increment; a Krylov direction with p^T A p <= 0
    on the (stabilised) tangent, which then also sets ``negative``).
    """

    def __init__(self, asm, fixed_dofs, solver, load, stab, opts, inertia, on_attempt, t0, u0, d0, well_posed=False):
        self.asm, self.fixed_dofs, self.solver, self.load, self.stab = asm, fixed_dofs, solver, load, stab
        self.well_posed = bool(well_posed)  # cut ill-posed stabilised increments after one solve (.stabilize)
        self.opts, self.inertia, self.on_attempt = opts, inertia, on_attempt
        self.n = n = asm.n_dof
        self.fixed = np.zeros(n, dtype=bool)
        self.fixed[fixed_dofs] = True
        self.free = ~self.fixed
        self.u = np.zeros((asm.n_nodes, 3)) if u0 is None else np.array(u0, dtype=np.float64).reshape(-1, 3)
        self.Mv = asm.bsr(stab.M_data) if stab is not None else None
        self.u_prev, self.d_prev = None, None
        self.t, self.d = float(t0), float(d0)
        self.lp_t = load(self.t)
        self.out = RampResult()
        self.res = None
        self.failed_work = {}

    def solve(self, lp, pred, shift, u_ref):
        """Newton at the load ``lp`` from ``pred`` (viscous ``shift`` about ``u_ref``); (result, converged)."""
        self.asm.set_layers(**lp.layer)
        st = (shift, self.stab.M_data, u_ref) if shift > 0.0 else None
        try:
            r = newton(self.asm, pred, self.fixed_dofs, self.solver, target=lp.target, stab=st,
                       reject_indefinite_start=self.well_posed and st is not None, **self.opts)
            return r, r.converged
        except SolverError as exc:
            neg = bool(exc.krylov_negative)
            self.failed_work.update(iterations=exc.iterations, krylov_iterations=exc.krylov_iterations,
                                    reason=str(exc), ill_posed=exc.ill_posed,
                                    krylov_negative=neg, negative=neg)
            return None, False

    def attempt_row(self, row):
        self.out.history.append(row)
        if self.on_attempt is not None:
            self.on_attempt(row)

    def account(self, kind, t_from, t_to, lp_from, lp_to, r, u_old, shift):
        """Energies, dissipation, curvature of a converged increment; returns (row, dissipated energy)."""
        n, Mv, stab, fixed = self.n, self.Mv, self.stab, self.fixed
        du = (r.u - u_old).reshape(n)
        row = {"kind": kind, "t_from": t_from, "t_to": t_to, "ok": True, "iterations": r.iterations,
               "shift": shift, "min_newton_curvature": r.min_curvature,
               "krylov_iterations": r.krylov_iterations, "krylov_negative": r.krylov_negative}
        qM = float(du @ (Mv @ du)) if Mv is not None else float(du @ du)
        diss = shift * qM
        E = r.energy - 0.5 * diss  # Pi = E + shift/2 du^T M du
        row["strain_energy"] = E
        row["viscous_residual"] = float(np.abs(shift * (Mv @ du))[self.free].max()) if shift > 0 else 0.0
        if stab is not None:
            row["dissipated"] = stab.dissipated + diss
            row["ratio"] = row["dissipated"] / abs(E) if E else 0.0
        # curvature of the static tangent (asm.data = K at r.u on return) along the inhomogeneous increment
        w = du.copy()
        if lp_from.u_hom is not None and lp_to.u_hom is not None:
            w -= (lp_to.u_hom - lp_from.u_hom).reshape(n)
        w[fixed] = 0.0
        K = self.asm.matrix()
        ww = float(w @ (Mv @ w)) if Mv is not None else float(w @ w)
        row["curvature"] = float(w @ (K @ w)) / ww if ww > 1e-300 else np.nan
        row["n_negative"] = _factor_negative(K, self.free) if self.inertia else -1
        row["negative"] = bool((row["curvature"] < 0) or row["n_negative"] > 0 or r.krylov_negative)
        return row, diss

    def predictor(self, lp, step):
        """The start of Newton at the next load: u + the increment of the homogeneous state, else
        the secant extrapolation, else u."""
        if lp.u_hom is not None and self.lp_t.u_hom is not None:
            return self.u + (lp.u_hom - self.lp_t.u_hom)
        if self.u_prev is not None:
            return self.u + (self.u - self.u_prev) * (step / self.d_prev)
        return self.u.copy()

    def _failed_row(self, to, res):
        row = {"kind": "increment", "t_from": self.t, "t_to": to, "ok": False}
        if res is not None:  # Newton did not converge in max_iter
            row.update(iterations=res.iterations, krylov_iterations=res.krylov_iterations,
                       reason="no convergence", krylov_negative=res.krylov_negative,
                       negative=res.krylov_negative or res.min_curvature < 0)
        else:
            row.update(self.failed_work)
        self.failed_work.clear()
        return row

    def attempt(self, lp, to, step):
        """One attempt of the increment t -> to: (ok, row, shift, dissipated); ok None: the
        dissipation ratio was too high, c was halved, retry the same increment."""
        stab = self.stab
        pred = self.predictor(lp, step)
        calibrate = stab is not None and stab.c is None
        shift = stab.shift(step) if (stab is not None and not calibrate) else 0.0
        res, ok = self.solve(lp, pred, shift, self.u)
        self.res = res
        if not ok:
            return False, self._failed_row(to, res), shift, 0.0
        row, diss = self.account("increment", self.t, to, self.lp_t, lp, res, self.u, shift)
        if calibrate:
            stab.calibrate(row["strain_energy"], (res.u - self.u).reshape(self.n), self.Mv)
            row["c"] = stab.c
        if stab is not None and row["ratio"] > stab.max_ratio:
            if len([h for h in stab.history if h == "reduced"]) < stab.max_reductions:
                stab.c *= 0.5
                stab.history.append("reduced")
                row["ok"] = False
                row["reason"] = "ALLSD/ALLIE above max_ratio: c halved"
                row["d_next"] = self.d  # the same increment again (with the halved c)
                self.attempt_row(row)
                return None, row, shift, diss
            row["ratio_exceeded"] = True
        return True, row, shift, diss

    def advance(self, target, d_min, d_max, cut, grow, easy_iterations, on_increment, free_below=0.0):
        """Converged increments up to ``target`` (hit exactly, no sliver before it); a failed
        increment is cut back by ``cut`` (SolverError below ``d_min``), an easy one grows by ``grow``;
        increments that end at or below ``free_below`` are not capped by ``d_max``, and none that
        starts below it ends beyond max(free_below, t + d_max)."""
        while self.t < target:
            to = min(self.t + self.d, target)
            if to > free_below:
                to = min(to, max(free_below, self.t + d_max))
            if target - to < 0.25 * min(self.d, d_max):  # do not leave a sliver before a target
                to = target
            step = to - self.t
            lp = self.load(to)
            ok, row, shift, diss = self.attempt(lp, to, step)
            if ok is None:
                continue
            if not ok:
                self.d = row["d_next"] = cut * step
                self.attempt_row(row)
                if self.d < d_min:
                    raise SolverError(f"load stepping: increment below d_min = {d_min:g} at t = {self.t:.6g}")
                continue
            if self.stab is not None:
                self.stab.dissipated += diss
            self.out.history.append(row)
            self.u_prev, self.d_prev, self.u, self.t, self.lp_t = self.u, step, self.res.u, to, lp
            if self.stab is not None:
                self.stab.last_shift = shift  # checkpointed: a run resumed at a target settles from it
            cap = d_max if to >= free_below else np.inf
            self.d = min(grow * step, cap) if self.res.iterations <= easy_iterations else step
            row["d_next"] = self.d
            if on_increment is not None:
                on_increment(row, self.u, self.t)

    def finish(self, settle_steps, settle_factor, on_relax, on_settle_step=None, relaxer=None):
        """At a target: relax to a static equilibrium (stabilised runs, :func:`_settle`), or a
        static Newton solve if no increment led here (a resumed run); record the snapshot."""
        stab = self.stab
        if stab is not None and stab.c and settle_steps > 0:
            self.res = _settle(self.asm, self.fixed_dofs, self.solver, stab, self.lp_t, self.u, self.t,
                               stab.last_shift or stab.shift(self.d), settle_steps, settle_factor, self.opts,
                               self.account, self.out.history, self.res, self.on_attempt, on_relax,
                               on_settle_step=on_settle_step, relaxer=relaxer)
            self.u = self.res.u
        if self.res is None:  # started at the target (resumed run): equilibrium at the current load
            res, ok = self.solve(self.lp_t, self.u.copy(), 0.0, self.u)
            if not ok:
                raise SolverError(f"no static equilibrium at t = {self.t:.6g}")
            self.res, self.u = res, res.u
        self.out.snapshots.append((self.t, self.u.copy(), self.res))


def march(
    asm: Assembler,
    fixed_dofs: np.ndarray,
    solver: LinearSolver,
    load: Callable[[float], LoadPoint],
    t_targets,
    t0: float = 0.0,
    u0: np.ndarray | None = None,
    stab: Stabilization | None = None,
    d0: float = 0.01,
    d_min: float = 1e-6,
    d_max: float = 0.05,
    cut: float = 0.5,
    grow: float = 1.5,
    easy_iterations: int = 4,
    newton_options: dict | None = None,
    settle_steps: int = 100,
    settle_factor: float = 10.0,
    inertia: bool = False,
    on_increment: Callable[[dict, np.ndarray, float], None] | None = None,
    on_snapshot: Callable[[float, np.ndarray, dict], None] | None = None,
    on_attempt: Callable[[dict], None] | None = None,
    on_relax: Callable[[np.ndarray, float, dict], None] | None = None,
    on_settle_step: Callable[[dict], None] | None = None,
    relaxer: Callable | None = None,
    free_below: float = 0.0,
    well_posed: bool = False,
) -> RampResult:
    """Advance t from ``t0`` through the increasing ``t_targets`` with adaptive increments.

    Stabilised (``stab`` given): the first increment of the step is solved without viscous
    terms and calibrates c (``stab.c`` None; ``stab.period`` = the pseudo-time length of
    the step); then every increment solves R + (c/dt) M*(u - u_n) = 0.  At each target the
    state is relaxed at fixed load by pseudo-transient continuation (:func:`_settle`,
    :func:`.relax.relax`: at most ``settle_steps`` pseudo-time steps of one linear solve each,
    ``settle_factor`` the shift reduction f of a good step), so that snapshots are
    equilibria (rows kind "settle"/"static"; a snapshot whose relaxation did not reach a static
    equilibrium keeps the relaxed state and is flagged ``static = False`` in its last row).
    ``on_attempt(row)`` is called for every other row (failed attempts with the Newton and
    Krylov iterations they spent and ``d_next``, the increment the march tries next from the same
    state; relaxation rows), so that a checkpoint written then or at the next increment counts all
    the work and a resumed run does not repeat a failed attempt; ``on_relax(u, t, row)`` every 5
    accepted relaxation steps with the partly relaxed state at the snapshot load t and the step's row (checkpoints and progress
    of a long settle); ``on_settle_step(row)`` after every pseudo-time step of a settle, rejected
    ones included, with the step's row of :func:`.relax.relax` (shift, residuals, Krylov
    iterations, trust-region ratio: diagnostics of the settle's path).  ``relaxer``: the function
    that relaxes at a target, with the signature and result of :func:`.relax.relax` (default
    ``relax``; validation/fe_settle_rules.py compares relaxation rules through it).

    History rows: :class:`_March`.
    ``on_increment(row, u, t)`` is called after every converged increment.

    Increments: the first is ``d0``; an easy one (at most ``easy_iterations`` Newton iterations)
    lets the next grow by ``grow``, up to ``d_max``; a failed one is cut by ``cut``.  ``well_posed``: a
    stabilised increment whose first Newton solve proves K + (c/dt) M* indefinite at the predictor
    is ill posed (:mod:`.stabilize`, equation (3)) and is cut after that one solve (its row:
    ``ill_posed`` True).  Below
    ``free_below`` (the FE model passes its sub-critical load, :data:`.model.SUBCRITICAL_FRACTION`
    x eps_c) the growth is not capped by ``d_max``: there the equilibrium branch is unique and
    stable, so the equilibrium reached does not depend on the increments (docs/physics.md, 'Loading
    protocols').
    """
    opts = {"rtol": 1e-10, "atol": 1e-12, "max_iter": 12} | (newton_options or {})
    targets = [float(x) for x in t_targets]
    if targets[0] < t0 or any(b <= a for a, b in zip(targets, targets[1:])):
        raise ValueError("t_targets must be increasing and not before t0")
    m = _March(asm, fixed_dofs, solver, load, stab, opts, inertia, on_attempt, t0, u0, d0, well_posed)
    for target in targets:
        m.advance(target, d_min, d_max, cut, grow, easy_iterations, on_increment, free_below)
        m.finish(settle_steps, settle_factor, on_relax, on_settle_step, relaxer)
        if on_snapshot is not None:
            on_snapshot(m.t, m.u, m.out.history[-1])
    return m.out


def _settle(asm, fixed_dofs, solver, stab, lp, u, t, shift, max_steps, shrink, opts, account, history, res,
            on_attempt=None, on_relax=None, relax_every=5, on_settle_step=None, relaxer=None):
    """Relax at fixed load to a stable static equilibrium by pseudo-transient continuation
    (:func:`.relax.relax`: one linear solve per pseudo-time step, trust-region update of the
    shift from the last viscous shift c/dt of the ramp, energy line search,
    at most ``max_steps`` steps).  History rows: kind "settle" (steps, Krylov iterations,
    final residual) and "static" (``static`` True if the relaxed state is an equilibrium to
    the Newton tolerance; curvature / inertia of the static tangent as for increments).  A
    state that did not converge is returned flagged ``static = False``.  ``on_relax(u, t, row)`` every
    ``relax_every`` accepted steps (a checkpoint of the partly relaxed state at the target load:
    a resumed run relaxes on from it); ``row`` carries ``settle_steps`` / ``settle_krylov``, the
    work of this settle so far (rejected steps included), for the checkpoint's accounting;
    ``on_settle_step(row)`` after every step (the row of :func:`.relax.relax`).  With each
    ``on_relax`` the relax state goes into ``stab.settle_state`` (checkpointed with the
    stabilisation); a settle at the same t that finds it there continues from it (``relax(resume=)``:
    the shift, the stop test and the forcing memory of the uninterrupted path)."""
    asm.set_layers(**lp.layer)
    rows = []
    due = RelaxCheckpoints(relax_every)
    work = {"steps": 0, "krylov": 0}  # all steps so far (rejected included): the work of a killed settle

    def on_step(row):
        work["steps"] += 1
        work["krylov"] += int(row.get("krylov_iterations", 0) or 0)
        if on_settle_step is not None:
            on_settle_step(row)

    def on_state(uu, row):
        if due.due() and on_relax is not None:
            stab.settle_state = {"t": t, "relax": row["resume"]}  # checkpointed with stab: a resume goes on from it
            on_relax(uu, t, dict(row, step=due.accepted, settle_steps=work["steps"], settle_krylov=work["krylov"]))

    saved = stab.settle_state
    resume = saved["relax"] if saved and saved.get("t") == t else None
    try:
        r = (relaxer or relax)(asm, u, fixed_dofs, solver, stab.M_data, s0=shift, target=lp.target, rtol=opts["rtol"],
                  atol=opts["atol"], max_steps=max_steps, shrink=shrink, on_step=on_step, on_state=on_state,
                  resume=resume)
    except SolverError as exc:
        stab.settle_state = None
        row = {"kind": "settle", "t_from": t, "t_to": t, "ok": False, "static": False, "reason": str(exc),
               "iterations": exc.iterations, "shift": shift}
        history.append(row)
        if on_attempt is not None:
            on_attempt(row)
        if res is None:
            raise SolverError(f"no relaxed state at the snapshot t = {t:.6g}") from exc
        return res
    stab.settle_state = None
    rejected = sum(1 for h in r.history if not h.get("ok"))
    settle = {"kind": "settle", "t_from": t, "t_to": t, "ok": r.converged, "iterations": r.steps, "shift": shift,
              "krylov_iterations": r.krylov_iterations, "krylov_negative": r.negative_curvature,
              "rejected_steps": rejected, "residual": r.residual, "residual_floor": r.at_floor,
              "strain_energy": r.energy,
              "final_shift": r.history[-1]["shift"] if r.history else 0.0}
    rows.append(settle)
    row, _ = account("static", t, t, lp, lp, r, u, 0.0)
    # negative: the relaxed state (curvature along the relaxation, inertia if asked), not the path to it
    row.update(ok=r.converged, static=r.converged, iterations=0, krylov_iterations=0, residual=r.residual,
               negative=bool(row["curvature"] < 0 or row["n_negative"] > 0), negative_on_path=r.negative_curvature)
    rows.append(row)
    for h in rows:
        history.append(h)
        if on_attempt is not None:
            on_attempt(h)
    return r


def ramp(
    asm: Assembler,
    fixed_dofs: np.ndarray,
    solver: LinearSolver,
    eps_targets,
    layer: Callable[[float], dict],
    stretch: Callable[[float], float] | None = None,
    u0: np.ndarray | None = None,
    d0: float = 0.01,
    d_min: float = 1e-6,
    d_max: float = 0.05,
    cut: float = 0.5,
    grow: float = 1.5,
    easy_iterations: int = 4,
    newton_options: dict | None = None,
    stab: Stabilization | None = None,
    **march_options,
) -> RampResult:
    """Ramp eps_p from 0 through ``eps_targets`` (increasing) with adaptive increments.

    ``layer(eps)`` returns the keyword arguments of :meth:`Assembler.set_layers` at eps
    (e.g. ``lambda e: dict(mu_f=10.0, eps_p=e)``); ``stretch(eps)`` the film stretch l of
    the homogeneous state (predictor; :func:`.states.homogeneous_displacement`, reduced
    to the unknown nodes of a periodic assembler).  Pseudo time t = eps_p.
    """
    from .bcs import reduce_field

    mesh = asm.mesh
    targets = [float(x) for x in eps_targets]
    if any(b <= a for a, b in zip([0.0] + targets, targets)):
        raise ValueError("eps_targets must be positive and increasing")

    def load(t):
        uh = reduce_field(asm.node_map, homogeneous_displacement(mesh, stretch(t))) if stretch is not None else None
        return LoadPoint(layer(t), None, uh)

    if stab is not None and stab.c is None:
        stab.period = targets[-1]
    out = march(asm, fixed_dofs, solver, load, targets, u0=u0, stab=stab, d0=d0, d_min=d_min, d_max=d_max,
                cut=cut, grow=grow, easy_iterations=easy_iterations, newton_options=newton_options,
                **march_options)
    for h in out.history:
        h["eps_from"], h["eps_to"] = h["t_from"], h["t_to"]
    return out
