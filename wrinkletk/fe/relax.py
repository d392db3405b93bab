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
(median of diag K / diag M*); raised from at least 1e-6 of it.  The first version used switched
evolution relaxation, s_{k+1} = s_k ||R_{k+1}|| / ||R_k|| (Mulder & van Leer, J. Comput. Phys. 59
(1985) 232): on the stabilised strip of tests/test_fe_stabilize.py it locked into a period-2
cycle (residual x9 / x0.1, shift x9 / x0.1) and took 73 steps; (2) takes 13 to the same minimum
(energy equal to 1e-15; the earlier relaxation, a converged Newton solve per pseudo-time step and a
static Newton solve, took 40 linear solves).  The gentle re-growth after a raise (r): with f = 10
always, the shift of the settles of large boxes locked into a cycle "good step, s / 10, step cut by
the line search (alpha 1/8 - 1/2, the most Krylov iterations of the cycle), s x 4": at the L = 20 h
Fig. 4-like snapshot (31k DOF) 7 of 23 steps were cut, s falling by only 2.5 per cycle (at L = 60 h
the same, 100-200 CG iterations per cut step); with r = 2, 2 and 4 of 21 and 22 steps were cut, 737
and 714 instead of 816 and 788 Krylov iterations in two runs (the same minimum, |du| 1e-10 - 2e-10;
validation/report/fe/fe_settle_rules_L20e6.md is the second).  Round-off alone moves such counts by ~15 %
(the same L = 20 h settle took 27 steps / 899 iterations before an unrelated round-off-level change),
so the gain is the removed cut steps, not the totals; on the mu 1000 cross-model box (direct solver):
12 steps instead of 13 (16 Dec 2026; rerun: validation/fe_settle_rules.py, report/fe/
fe_settle_rules_*.md).  At the L = 20 h Fig. 4 snapshot: 28 steps / 905
Krylov iterations instead of 70 Newton iterations / 7,654 (validation/report/fe/bench_fe_fig4.md).

Globalisation on the energy E: if K + s M* is SPD, delta is a descent direction of E and pred < 0;
the step length alpha comes from Armijo backtracking on E (c1 = 1e-4; an energy change below its
round-off floor accepts alpha = 1, as in :func:`.newton.newton`); a direction that is not a
descent direction, or no acceptable alpha, rejects the step (s x4, same state).  With an iterative
pyamg solver (``solve_descent``) a direction of negative curvature of K + s M* found by CG makes
the solver add its own shift sigma (K + (s + sigma) M* SPD, :meth:`.linsolve._IterativeSolver.
solve_descent`), and s + sigma is the shift of the update: the iteration descends to a minimum,
never to a saddle.  Other solvers (direct, PETSc) solve (1) as it is; a non-descent direction
is rejected.

Inexact solves: the Krylov tolerance of each step is the Eisenstat-Walker forcing term
(:func:`.newton.forcing_term`) with the ratio taken against the best earlier residual,

    eta_k = min(eta_max, gamma (||R_k|| / min_{j<k} ||R_j||)^2)  (+ the safeguards of fe.newton),     (3)

not against ||R_{k-1}||: the max-norm residual of an energy-descent iteration is not monotone
(at L = 60 h it rose 0.008 -> 0.2 -> 0.6 in the first steps while the energy fell), and a step
that only recovers from such a rise got the choice-2 ratio of a quadratic convergence: at the
L = 10 h snapshot 4.6e-3 -> 0.275 -> 2.8e-3 gave eta = 9e-5 for the third step, whose residual
then did not fall (3.1e-3).  (The alternation of ~690- and 5-iteration CG solves, eta 1e-4 /
1e-2, at the end of the L = 60 h settles has another cause, not removed by (3): a loose solve
drops the max-norm residual to a true new best (2.0e-4 -> 1.6e-6 in 11 iterations: the stiff
components dominate that norm), the next, tight solve (333 iterations) then barely lowers it
(2.8e-4 -> 2.0e-4: the soft modes, curvature ~2e-3, converge linearly).  Choice 1 of Eisenstat &
Walker, which measures how well the linear model predicted the new residual, is the next thing
to try; ``forcing="choice1"`` is that experiment: eta_{k+1} = | ||R_{k+1}|| - ||R_k + alpha_k K_k
delta_k|| | / ||R_k|| (2-norms, safeguard eta_k^((1+sqrt 5)/2) when above 0.1; Eisenstat & Walker
1996, choice 1), measured with validation/fe_settle_rules.py; the default stays (3).)
A truncated CG iterate of an SPD system is a descent direction, so loose solves are safe while s
is large.

Stop: ||R_f||_inf <= max(atol, rtol ||R_f(u_0)||_inf), R_f the STATIC residual on the free
DOFs (whatever s is: the state is then an equilibrium; whether it is stable is what the
caller's curvature / inertia checks report); or at the attainable accuracy: ``floor_patience``
consecutive full Newton steps (s = 0, alpha = 1) that change E by less than its round-off floor
and do not halve the best residual, with the best residual <= ``floor_rtol`` ||R_f(u_0)||
(``at_floor``; the residual of a sum of O(mu_f) element forces carries a round-off error that
grows with mu_f / mu_s and K/mu: the mu_ratio 1000 stress strip stagnated at 7e-10, atol 1e-10,
for 80 Newton steps with |dE| at round-off).  History rows (one per step): kind, shift s,
alpha, residual, energy, eta,
krylov_iterations, descent, curvature (delta^T K delta / delta^T M* delta), rho, sigma (the
solver's extra shift, 0 if none).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import SolverError
from .assembly import Assembler
from .bcs import apply_dirichlet, fixed_mask
from .newton import EW_ETA_MAX, forcing_term, linear_tolerance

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


def relax(
    asm: Assembler,
    u0: np.ndarray,
    fixed_dofs: np.ndarray,
    solver,
    M_data: np.ndarray,
    s0: float | None = None,
    target: np.ndarray | None = None,
    rtol: float = 1e-8,
    atol: float = 1e-14,
    max_steps: int = 200,
    s0_fraction: float = 1e-2,
    max_cuts: int = 12,
    shrink: float = 10.0,
    floor_patience: int = 5,
    floor_rtol: float = 1e-6,
    on_step=None,
    on_state=None,
    regrow: float | None = 2.0,
    forcing: str = "best",
) -> RelaxResult:
    """Psi-tc iteration (1)-(2) from ``u0`` at the load currently set on ``asm``.

    ``s0``: the initial shift (e.g. the last c/dt of a stabilised ramp); None: ``s0_fraction``
    x the spectral scale of K at u0 (:func:`spectral_scale`).  ``target``: the prescribed
    displacements (full size; None = 0), imposed on u0.  ``shrink``, ``regrow``: F and r of (2)
    (``regrow`` None: f = F always, the rule before 16 Dec 2026).
    ``on_step(row)`` after every step, ``on_state(u, row)`` after every accepted step (u: the
    current state, a view: copy to keep; e.g. a checkpoint of a long relaxation).  Returns a
    :class:`RelaxResult`; ``converged`` False after ``max_steps`` steps (the last state is
    returned, not raised; failed linear solves and rejected steps raise the shift).
    SolverError only if the energy of the initial state is not finite (an inverted element).
    """
    n = asm.n_dof
    fixed = fixed_mask(n, fixed_dofs)
    free = ~fixed
    u = np.array(u0, dtype=np.float64).reshape(n).copy()
    if target is not None:
        u[fixed] = np.asarray(target, dtype=np.float64).reshape(n)[fixed]
    else:
        u[fixed] = 0.0
    Mv = asm.bsr(M_data)
    if hasattr(solver, "shift_metric") and getattr(solver, "_metric_key", None) != id(M_data):
        solver.shift_metric = Mv
        solver._metric_key = id(M_data)
    descent_solve = hasattr(solver, "solve_descent")
    eta_min = getattr(solver, "rtol", None)
    e_floor = 64.0 * np.finfo(float).eps * asm.energy_scale

    E = asm.assemble(u, tangent=True)
    if not np.isfinite(E):
        raise SolverError("relax: energy is not finite at the initial state (inverted element)")
    R = asm.R.reshape(n).copy()
    res = float(np.abs(R[free]).max()) if free.any() else 0.0
    r0 = res
    tol = max(atol, rtol * r0)
    scale = spectral_scale(asm, M_data, free)
    s = float(s0) if s0 is not None and s0 > 0 else s0_fraction * scale
    s_zero, s_floor = 1e-10 * scale, 1e-6 * scale
    out = RelaxResult(u.reshape(-1, 3), False, 0, E, res)
    res_ref = eta_prev = None
    steps = floor_steps = 0
    best = res
    raised, good = False, 0  # the shift was raised since the last full shrink; good steps since
    eta1 = None  # forcing "choice1": the next forcing term
    if forcing not in ("best", "choice1"):
        raise ValueError(f"relax: forcing = {forcing!r}: must be 'best' or 'choice1'")
    while steps < max_steps:
        if res <= tol:
            out.converged = True
            break
        steps += 1
        A = asm.matrix()
        if s > 0.0:
            asm.data += s * M_data
        apply_dirichlet(asm.indptr, asm.indices, asm.data, fixed)
        rhs = np.where(fixed, 0.0, -R)
        if eta_min is None:
            eta = None
        elif forcing == "choice1" and eta1 is not None:  # Eisenstat-Walker choice 1 (experimental, see below)
            eta = eta1
            if eta_prev is not None and eta_prev ** EW1_ALPHA > 0.1:
                eta = max(eta, eta_prev ** EW1_ALPHA)
            eta = max(min(eta, EW_ETA_MAX), min(EW_ETA_MAX, 0.5 * tol / res) if res > 0 else 0.0, eta_min)
        else:  # Eisenstat-Walker ratio against the best earlier residual (3): not fooled by a recovery
            eta = forcing_term(res, res_ref, eta_prev, tol, eta_min)
        row = {"kind": "relax", "shift": s, "residual": res, "energy": E, "eta": eta}
        try:
            solver.setup(A)
            with linear_tolerance(solver, eta):
                du = solver.solve_descent(rhs) if descent_solve else solver.solve(rhs)
            ok = True
        except SolverError as exc:
            ok, row["reason"] = False, str(exc)
        info = getattr(solver, "info", {})
        kits = int(info.get("iterations", 0) or 0)
        out.krylov_iterations += kits
        row["krylov_iterations"] = kits
        sigma = float(info.get("sigma", 0.0) or 0.0) if descent_solve else 0.0
        row["sigma"] = sigma
        if info.get("negative_curvature"):
            out.negative_curvature = True
        if not ok:  # linear solve failed: a larger shift is better conditioned
            row.update(ok=False, alpha=0.0)
            out.history.append(row)
            s = 4.0 * max(s, s_floor)
            raised, good = True, 0
            asm.assemble(u, tangent=True)  # asm.data was shifted and constrained in place
            if on_step is not None:
                on_step(row)
            continue
        du[fixed] = 0.0
        slope = float(R @ du)
        Mdu = Mv @ du
        qM = float(du @ Mdu)
        Kdu = A @ du - s * Mdu  # K du (A = K + s M* on the free DOFs, du_c = 0)
        qK = float(du @ Kdu)
        pred = slope + 0.5 * qK  # quadratic model of the energy change, (2)
        row.update(descent=slope < 0.0, curvature=qK / qM if qM > 0 else np.nan)
        alpha, rho = 1.0, -np.inf
        if slope < 0.0 and pred < 0.0:
            for _ in range(max_cuts):
                E1 = asm.energy(u + alpha * du)
                if np.isfinite(E1):
                    if abs(E1 - E) <= e_floor:  # below the round-off floor of E: trust Newton
                        rho = 1.0
                        break
                    if E1 <= E + 1e-4 * alpha * slope:  # Armijo
                        if alpha == 1.0:
                            rho = (E1 - E) / pred
                        break
                alpha *= 0.5
            else:
                alpha = 0.0
        else:
            alpha = 0.0
        s_eff = s + sigma
        if alpha == 0.0:  # reject: shorter pseudo-time step, same state
            row.update(ok=False, alpha=0.0)
            out.history.append(row)
            s = 4.0 * max(s_eff, s_floor)
            raised, good = True, 0
            asm.assemble(u, tangent=True)
            if on_step is not None:
                on_step(row)
            continue
        u += alpha * du
        E = asm.assemble(u, tangent=True)
        R_old, R = R, asm.R.reshape(n).copy()
        res_new = float(np.abs(R[free]).max())
        if forcing == "choice1":  # | ||R_new|| - ||R_old + alpha K du|| | / ||R_old||: how well the linear model predicted
            r2_old = float(np.linalg.norm(R_old[free]))
            lin2 = float(np.linalg.norm((R_old + alpha * Kdu)[free]))
            eta1 = abs(float(np.linalg.norm(R[free])) - lin2) / r2_old if r2_old > 0 else None
        row.update(ok=True, alpha=alpha, rho=rho, residual_after=res_new)
        out.history.append(row)
        if on_step is not None:
            on_step(row)
        if on_state is not None:
            on_state(u.reshape(-1, 3), row)
        res_ref, eta_prev = (res if res_ref is None else min(res_ref, res)), eta
        # round-off floor: full Newton steps (s = 0, alpha = 1) that change E by less than its
        # round-off and no longer halve the best residual
        if s == 0.0 and alpha == 1.0 and abs(E - row["energy"]) <= e_floor and res_new > 0.5 * best:
            floor_steps += 1
        else:
            floor_steps = 0
        best = min(best, res_new)
        if floor_steps >= floor_patience and best <= floor_rtol * r0:
            res = res_new
            out.converged = out.at_floor = True
            break
        if alpha < 1.0 or rho < 0.25:  # the quadratic model was poor: more damping
            s = 4.0 * max(s_eff, s_floor)
            raised, good = True, 0
        elif rho > 0.75:  # good model: longer pseudo-time step (towards Newton)
            if regrow is not None and raised:  # after a raise: shrink by regrow, regrow^2, ... up to shrink
                good += 1
                f = min(shrink, regrow ** good)
                raised = f < shrink
            else:
                f = shrink
            s = s_eff / f if s_eff / f > s_zero else 0.0
        else:
            s = s_eff
        res = res_new
    # on return asm.R / asm.data hold the static residual and tangent at u (as after newton())
    out.u, out.steps, out.energy, out.residual = u.reshape(-1, 3), steps, E, res
    if not out.converged and res <= tol:
        out.converged = True
    return out
