"""Relaxation to a stable static equilibrium at fixed load: pseudo-transient continuation.

Used where a state is not an equilibrium and the static tangent may be indefinite: the
snapshots of a stabilised ramp (:func:`.loading.march`: the viscous forces of the last
increments are not zero) and a field mapped from the reduced model (warm start).

Method: Psi-tc (Kelley & Keyes, SIAM J. Numer. Anal. 35 (1998) 508; Coffey, Kelley &
Keyes, SIAM J. Sci. Comput. 25 (2003) 553), ONE Newton iteration per pseudo-time step of
the gradient flow M* du/dtau = -R(u) (M* the unit-density mass of the stabilisation):

    (K(u_k) + s_k M*) delta_k = -R(u_k),    u_{k+1} = u_k + alpha_k delta_k,             (1)

s_k = 1/dtau_k.  The shift is updated by the trust-region (Levenberg-Marquardt) rule on the
energy, with the quadratic model of the static energy along the step,

    pred_k = R_k . delta_k + 1/2 delta_k^T K_k delta_k,   rho_k = (E(u_k + delta_k) - E_k) / pred_k,   (2)

    s_{k+1} = (s_k + sigma_k) / f_k  if rho_k > 3/4,   4 (s_k + sigma_k)  if rho_k < 1/4 or alpha_k < 1,
    s_k + sigma_k otherwise  (sigma_k the solver's extra shift below),

    f_k = min(F, r^j) for the j-th good step (rho > 3/4) after a raise of the shift, F otherwise
    (F = ``shrink``, default 10; r = ``regrow``, default 2),

(Nocedal & Wright, *Numerical Optimization*, 2nd ed., Alg. 4.1 and Sec. 10.3, with the shift in
place of the trust radius), so s -> 0 and (1) becomes Newton's method (quadratic convergence)
where the quadratic model is good, while s stays large, i.e. the gradient flow is followed with
short pseudo-time steps, where it is not.  s is set to 0 below 1e-10 of the spectral scale of K
(median of diag K / diag M*); raised from at least 1e-6 of it.  Switched evolution relaxation,
s_{k+1} = s_k ||R_{k+1}|| / ||R_k|| (Mulder & van Leer, J. Comput. Phys. 59 (1985) 232), can lock
into a period-2 cycle of residual and shift; (2) follows the energy instead.  The gentle re-growth
after a raise (r) avoids the cycle "good step, s / F, step cut by the line search, s x 4" on large
boxes (the rules are compared by validation/fe_settle_rules.py).

Globalisation on the energy E: if K + s M* is SPD, delta is a descent direction of E and pred < 0;
the step length alpha comes from Armijo backtracking on E (c1 = 1e-4; an energy change below its
round-off floor accepts alpha = 1, as in :func:`.newton.newton`); a direction that is not a
descent direction, or no acceptable alpha, rejects the step (s x4, same state).  (1) is solved by
the solver's ``solve_descent`` (:class:`.solver_protocol.LinearSolver`): where K + s M* is
indefinite the solver adds its own shift sigma (K + (s + sigma) M* SPD; the pyamg solvers from a
CG direction of negative curvature, the direct solver from the inertia of an LDL^T factorisation,
PETSc from CG's indefinite exit), and s + sigma is the shift of the update: the iteration descends
to a minimum, never to a saddle.

Inexact solves: the Krylov tolerance of each step is the Eisenstat-Walker forcing term
(:func:`.newton.forcing_term`) with the ratio taken against the best earlier residual,

    eta_k = min(eta_max, gamma (||R_k|| / min_{j<k} ||R_j||)^2)  (+ the safeguards of fe.newton),     (3)

not against ||R_{k-1}||: the max-norm residual of an energy-descent iteration is not monotone,
and a step that only recovers from a rise would get the choice-2 ratio of a quadratic convergence
(a tolerance far tighter than the step deserves).  ``forcing="choice1"``: Eisenstat & Walker's
choice 1, which measures how well the linear model predicted the new residual,
eta_{k+1} = | ||R_{k+1}|| - ||R_k + alpha_k K_k delta_k|| | / ||R_k|| (2-norms, safeguard
eta_k^((1+sqrt 5)/2) when above 0.1; Eisenstat & Walker 1996, choice 1); the default is (3).
The cap eta_max (``eta_max``) is Newton's 1e-2 by default.  A looser cap trades Krylov iterations
for steps: from the same unsettled state of the L = 20 h / 60 h Fig. 4 boxes, 0.1 gives 24 / 46
steps and 224 / 463 Krylov iterations against 22 / 35 and 309 / 753, but in whole L = 60 h runs the
extra steps and set-ups cost more wall time than the iterations save (validation/report/fe/
fe_at_scale.md, section 18).
A truncated CG iterate of an SPD system is a descent direction, so loose solves are safe while s
is large.

Stop: ||R_f||_inf <= max(atol, rtol ||R_f(u_0)||_inf), R_f the STATIC residual on the free
DOFs (whatever s is: the state is then an equilibrium; whether it is stable is what the
caller's curvature / inertia checks report); or at the attainable accuracy: ``floor_patience``
consecutive full Newton steps (s = 0, alpha = 1) that change E by less than its round-off floor
and do not halve the best residual, with the best residual <= ``floor_rtol`` ||R_f(u_0)||
(``at_floor``; the residual of a sum of O(mu_f) element forces carries a round-off error that
grows with mu_f / mu_s and K/mu).  History rows (one per step): kind, shift s, alpha, residual,
energy, eta, krylov_iterations, descent, curvature (delta^T K delta / delta^T M* delta), rho,
sigma (the solver's extra shift, 0 if none).

Resume: every accepted step hands out the iteration's state (the next shift and its re-growth
count, r0 of the stop test, the best residual, the forcing terms' memory); ``relax(resume=)``
continues from a saved state and that record on the uninterrupted path (same shifts, same stop
test), which a killed settle needs (:func:`.loading.march`, the FE checkpoint).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import SolverError
from .assembly import Assembler
from .bcs import apply_dirichlet, fixed_mask
from .bsr import add_scaled
from .newton import EW_ETA_MAX, forcing_term, linear_tolerance
from .solver_protocol import LinearSolver

EW1_ALPHA = 0.5 * (1.0 + 5.0 ** 0.5)  # safeguard exponent of Eisenstat-Walker choice 1


@dataclass
class RelaxResult:
    u: np.ndarray  # (n_nodes, 3)
    converged: bool  # a static equilibrium to the tolerance
    steps: int  # pseudo-time steps (= linear solves, rejected steps included)
    energy: float
    residual: float  # ||R_f||_inf at the end (static residual)
    krylov_iterations: int = 0
    negative_curvature: bool = False  # K + s M* was found indefinite on the way (a saddle region was crossed)
    history: list = field(default_factory=list)
    min_curvature: float = np.nan  # (NewtonResult interface: not measured here)
    at_floor: bool = False  # converged at the round-off floor of the residual (see the module docstring)

    @property
    def iterations(self) -> int:  # the name march/history rows use for the work of a solve
        return self.steps

    @property
    def krylov_negative(self) -> bool:
        return self.negative_curvature


def spectral_scale(asm: Assembler, M_data: np.ndarray, free: np.ndarray) -> float:
    """Median over the free DOFs of diag(K) / diag(M*) at the assembler's current tangent."""
    dK = asm.matrix().diagonal()
    dM = asm.bsr(M_data).diagonal()
    ok = free & (dM > 0)
    return float(np.median(np.abs(dK[ok]) / dM[ok])) if ok.any() else 1.0


def relax(asm: Assembler, u0: np.ndarray, fixed_dofs: np.ndarray, solver: LinearSolver, M_data: np.ndarray,
          s0: float | None = None, target: np.ndarray | None = None, rtol: float = 1e-8, atol: float = 1e-14,
          max_steps: int = 200, s0_fraction: float = 1e-2, max_cuts: int = 12, shrink: float = 10.0,
          floor_patience: int = 5, floor_rtol: float = 1e-6, on_step=None, on_state=None,
          regrow: float | None = 2.0, forcing: str = "best", resume: dict | None = None,
          eta_max: float = EW_ETA_MAX) -> RelaxResult:
    """Psi-tc iteration (1)-(2) from ``u0`` at the load currently set on ``asm``.

    ``s0``: the initial shift (e.g. the last c/dt of a stabilised ramp); None: ``s0_fraction``
    x the spectral scale of K at u0 (:func:`spectral_scale`).  ``target``: the prescribed
    displacements (full size; None = 0), imposed on u0.  ``shrink``, ``regrow``: F and r of (2)
    (``regrow`` None: f = F always).  ``forcing``: "best" (3) or "choice1"; ``eta_max`` its cap.
    ``on_step(row)`` after every step, ``on_state(u, row)`` after every accepted step (u: the
    current state, a view: copy to keep; e.g. a checkpoint of a long relaxation; ``row["resume"]``
    the iteration's state after the step, :meth:`_Iteration.record`: the next shift, the re-growth
    count, the reference residual r0 of the stop test, the best residual, the forcing terms' memory,
    the steps so far).
    ``resume``: such a record; the iteration continues from it at ``u0`` (the state the record
    came with) on the path it would have taken uninterrupted, instead of restarting the shift at
    ``s0`` and the stop test at the residual of ``u0``; ``max_steps`` counts the steps taken before
    (``RelaxResult.steps`` only this call's).  Returns a
    :class:`RelaxResult`; ``converged`` False after ``max_steps`` steps (the last state is
    returned, not raised; failed linear solves and rejected steps raise the shift).
    SolverError only if the energy of the initial state is not finite (an inverted element).
    """
    if forcing not in ("best", "choice1"):
        raise ValueError(f"relax: forcing = {forcing!r}: must be 'best' or 'choice1'")
    fixed = fixed_mask(asm.n_dof, fixed_dofs)
    free = ~fixed
    u, E, R, res = _initial_state(asm, u0, fixed, target)
    Mv = asm.bsr(M_data)
    solver.set_shift_metric(Mv, key=id(M_data))
    eta_min, e_floor = solver.rtol, 64.0 * np.finfo(float).eps * asm.energy_scale
    scale = spectral_scale(asm, M_data, free)
    sh = _Shift(float(s0) if s0 is not None and s0 > 0 else s0_fraction * scale, 1e-10 * scale, 1e-6 * scale,
                shrink, regrow)
    it = _Iteration(r0=res, best=res)
    if resume is not None:
        it.restore(resume, sh, res)
    tol = max(atol, rtol * it.r0)
    out = RelaxResult(u.reshape(-1, 3), False, 0, E, res)
    steps = 0
    while it.steps_before + steps < max_steps and res > tol:  # res <= tol: converged (set below)
        steps += 1
        eta = _forcing(forcing, eta_min, it.eta1, it.eta_prev, res, it.res_ref, tol, eta_max)
        row = {"kind": "relax", "shift": sh.s, "residual": res, "energy": E, "eta": eta}
        A, du = _shifted_solve(asm, solver, fixed, R, sh.s, M_data, eta, row)
        out.krylov_iterations += row["krylov_iterations"]
        if solver.info["negative_curvature"]:
            out.negative_curvature = True
        if du is None:  # linear solve failed: a larger shift is better conditioned
            sh.increase(sh.s)
            _reject(asm, u, row, out, on_step)
            continue
        du[fixed] = 0.0
        slope, Kdu, pred = _quadratic_model(R, du, A, Mv, sh.s, row)
        alpha, rho = _line_search(asm, u, du, E, slope, pred, max_cuts, e_floor)
        s_eff = sh.s + row["sigma"]
        if alpha == 0.0:  # reject: shorter pseudo-time step, same state
            sh.increase(s_eff)
            _reject(asm, u, row, out, on_step)
            continue
        u += alpha * du
        R_old, (E, R, res_new) = R, _assemble(asm, u, free)
        if forcing == "choice1":
            it.eta1 = _choice1_eta(R_old, R, alpha * Kdu, free)
        row.update(ok=True, alpha=alpha, rho=rho, residual_after=res_new)
        out.history.append(row)
        if on_step is not None:
            on_step(row)
        it.res_ref, it.eta_prev = (res if it.res_ref is None else min(it.res_ref, res)), eta
        # round-off floor: full Newton steps (s = 0, alpha = 1) that change E by less than its
        # round-off and no longer halve the best residual
        at_floor = sh.s == 0.0 and alpha == 1.0 and abs(E - row["energy"]) <= e_floor and res_new > 0.5 * it.best
        it.floor_steps = it.floor_steps + 1 if at_floor else 0
        it.best = min(it.best, res_new)
        done = it.floor_steps >= floor_patience and it.best <= floor_rtol * it.r0
        if not done:
            sh.update(s_eff, alpha, rho)
        res = res_new
        if on_state is not None:
            on_state(u.reshape(-1, 3), dict(row, resume=it.record(sh, steps)))
        if done:
            out.converged = out.at_floor = True
            break
    # on return asm.R / asm.data hold the static residual and tangent at u (as after newton())
    out.u, out.steps, out.energy, out.residual = u.reshape(-1, 3), steps, E, res
    if not out.converged and res <= tol:
        out.converged = True
    return out


def _assemble(asm: Assembler, u: np.ndarray, free: np.ndarray):
    """(E, R, ||R_f||_inf) at u (R a copy); asm then holds the tangent at u."""
    E = asm.assemble(u, tangent=True)
    R = asm.R.reshape(asm.n_dof).copy()
    return E, R, float(np.abs(R[free]).max())


def _initial_state(asm: Assembler, u0, fixed: np.ndarray, target):
    """u0 with the prescribed displacements imposed, its energy, residual and ||R_f||_inf."""
    n = asm.n_dof
    u = np.array(u0, dtype=np.float64).reshape(n).copy()
    u[fixed] = np.asarray(target, dtype=np.float64).reshape(n)[fixed] if target is not None else 0.0
    E = asm.assemble(u, tangent=True)
    if not np.isfinite(E):
        raise SolverError("relax: energy is not finite at the initial state (inverted element)")
    R = asm.R.reshape(n).copy()
    res = float(np.abs(R[~fixed]).max()) if (~fixed).any() else 0.0
    return u, E, R, res


@dataclass
class _Shift:
    """The shift s of (1) and its update rule (2)."""

    s: float
    s_zero: float  # below: s = 0 (Newton)
    s_floor: float  # a raise starts from at least this
    shrink: float  # F
    regrow: float | None  # r
    raised: bool = False  # the shift was raised since the last full shrink
    good: int = 0  # good steps since

    def increase(self, base: float) -> None:
        self.s = 4.0 * max(base, self.s_floor)
        self.raised, self.good = True, 0

    def update(self, s_eff: float, alpha: float, rho: float) -> None:
        """After an accepted step with shift s_eff = s + sigma, step length alpha and ratio rho."""
        if alpha < 1.0 or rho < 0.25:  # the quadratic model was poor: more damping
            self.increase(s_eff)
        elif rho > 0.75:  # good model: longer pseudo-time step (towards Newton)
            if self.regrow is not None and self.raised:  # after a raise: shrink by r, r^2, ... up to F
                self.good += 1
                f = min(self.shrink, self.regrow ** self.good)
                self.raised = f < self.shrink
            else:
                f = self.shrink
            self.s = s_eff / f if s_eff / f > self.s_zero else 0.0
        else:
            self.s = s_eff


@dataclass
class _Iteration:
    """What the iteration remembers between steps besides u and the shift: the reference residual
    r0 of the stop test, the best residual (the round-off floor test), the forcing terms' memory
    (res_ref, eta_prev of (3); eta1 of choice 1), the count of full steps at the floor and the
    steps taken before a resume (``max_steps`` counts them)."""

    r0: float
    best: float
    res_ref: float | None = None
    eta_prev: float | None = None
    eta1: float | None = None
    floor_steps: int = 0
    steps_before: int = 0

    def record(self, sh: _Shift, steps: int) -> dict:
        """A JSON-safe record of this and of the shift state, from which ``relax(resume=)`` goes on."""
        return {"s": sh.s, "raised": sh.raised, "good": sh.good, "r0": self.r0, "best": self.best,
                "res_ref": self.res_ref, "eta_prev": self.eta_prev, "eta1": self.eta1,
                "floor_steps": self.floor_steps, "steps": self.steps_before + steps}

    def restore(self, rec: dict, sh: _Shift, res: float) -> None:
        """Take the state of :meth:`record` (``res``: the residual at the state it came with)."""
        try:
            sh.s, sh.raised, sh.good = float(rec["s"]), bool(rec["raised"]), int(rec["good"])
            self.r0, self.best = float(rec["r0"]), min(float(rec["best"]), res)
            self.res_ref, self.eta_prev, self.eta1 = rec["res_ref"], rec["eta_prev"], rec["eta1"]
            self.floor_steps, self.steps_before = int(rec["floor_steps"]), int(rec["steps"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"relax: resume = {rec!r} is not a record of _Iteration.record ({exc})") from None


def _forcing(forcing: str, eta_min, eta1, eta_prev, res: float, res_ref, tol: float, eta_max: float):
    """The Krylov tolerance of the next step: None (direct solver), Eisenstat-Walker choice 1
    (``forcing = "choice1"`` once eta1 is known) or (3)."""
    if eta_min is None:
        return None
    if forcing == "choice1" and eta1 is not None:
        eta = eta1
        if eta_prev is not None and eta_prev ** EW1_ALPHA > 0.1:
            eta = max(eta, eta_prev ** EW1_ALPHA)
        return max(min(eta, eta_max), min(eta_max, 0.5 * tol / res) if res > 0 else 0.0, eta_min)
    return forcing_term(res, res_ref, eta_prev, tol, eta_min, eta_max)  # (3): not fooled by a recovery


def _choice1_eta(R_old: np.ndarray, R: np.ndarray, step_KR: np.ndarray, free: np.ndarray):
    """| ||R_new|| - ||R_old + alpha K du|| | / ||R_old|| (free 2-norms): how well the linear model
    predicted the new residual (Eisenstat & Walker 1996, choice 1); None if R_old = 0."""
    r2_old = float(np.linalg.norm(R_old[free]))
    lin2 = float(np.linalg.norm((R_old + step_KR)[free]))
    return abs(float(np.linalg.norm(R[free])) - lin2) / r2_old if r2_old > 0 else None


def _shifted_solve(asm: Assembler, solver: LinearSolver, fixed, R, s: float, M_data, eta, row: dict):
    """Solve (1) at shift s with ``solve_descent``: (A, delta), A = K + s M* with identity Dirichlet
    rows (sharing ``asm.data``), delta None if the linear solve failed (``row["reason"]``); ``row``
    gets the solver's iterations and extra shift sigma."""
    A = asm.matrix()
    if s > 0.0:
        add_scaled(asm.data, s, M_data)
    apply_dirichlet(asm.indptr, asm.indices, asm.data, fixed)
    rhs = np.where(fixed, 0.0, -R)
    du = None
    try:
        solver.setup(A)
        with linear_tolerance(solver, eta):
            du = solver.solve_descent(rhs)
    except SolverError as exc:
        row["reason"] = str(exc)
    row["krylov_iterations"] = int(solver.info["iterations"])
    row["sigma"] = float(solver.info["sigma"])
    return A, du


def _quadratic_model(R, du, A, Mv, s: float, row: dict):
    """slope R.du, K du and the predicted energy change pred of (2); ``row`` gets descent, curvature."""
    slope = float(R @ du)
    Mdu = Mv @ du
    qM = float(du @ Mdu)
    Kdu = A @ du - s * Mdu  # K du (A = K + s M* on the free DOFs, du_c = 0)
    qK = float(du @ Kdu)
    row.update(descent=slope < 0.0, curvature=qK / qM if qM > 0 else np.nan)
    return slope, Kdu, slope + 0.5 * qK


def _line_search(asm: Assembler, u, du, E: float, slope: float, pred: float, max_cuts: int, e_floor: float):
    """Armijo backtracking on E along a descent direction: (alpha, rho), alpha 0 = reject; rho of (2)
    for a full step (1 at the round-off floor of E, -inf for a cut step)."""
    alpha, rho = 1.0, -np.inf
    if not (slope < 0.0 and pred < 0.0):
        return 0.0, rho
    for _ in range(max_cuts):
        E1 = asm.energy(u + alpha * du)
        if np.isfinite(E1):
            if abs(E1 - E) <= e_floor:  # below the round-off floor of E: trust Newton
                return alpha, 1.0
            if E1 <= E + 1e-4 * alpha * slope:  # Armijo
                return alpha, ((E1 - E) / pred if alpha == 1.0 else rho)
        alpha *= 0.5
    return 0.0, rho


def _reject(asm: Assembler, u, row: dict, out: RelaxResult, on_step) -> None:
    """A rejected step: recorded, the tangent at the unchanged state reassembled (asm.data was
    shifted and constrained in place)."""
    row.update(ok=False, alpha=0.0)
    out.history.append(row)
    asm.assemble(u, tangent=True)
    if on_step is not None:
        on_step(row)
