"""Newton's method for the static equilibrium R(u) = dE/du = 0 with Dirichlet constraints.

Iteration k (Wriggers, *Nonlinear Finite Element Methods*, Sec. 5.1):

    K(u_k) du = -R(u_k)   (constrained DOFs: du_c = target_c - u_c, see :mod:`.bcs`)
    u_{k+1} = u_k + alpha du

with a backtracking line search on the total energy E (Nocedal & Wright, Alg. 3.1):
alpha = 1, 1/2, ... until E(u + alpha du) is finite (no inverted element) and satisfies the
Armijo condition E(u + alpha du) <= E(u) + c1 alpha R.du, c1 = 1e-4.  When the change of E
is below the round-off floor of its evaluation (|dE| <= 64 eps_mach sum_e (mu_e + K_e) V_e:
W is a difference of O(mu) terms, so E carries an absolute error of that order), the full
step is taken: near convergence the energy cannot discriminate, the quadratic rate of
Newton does.  If du is
not a descent direction (R.du >= 0: indefinite tangent, e.g. past a bifurcation) the full
step is taken when E stays finite and this is reported in the history.

Convergence: ||R_f||_inf <= max(atol, rtol ||R_f(u_0)||_inf) on the free DOFs, with
R_f(u_0) evaluated after the constraints are applied to u_0 (a first step that only
imposes prescribed displacements is not counted as converged).

Viscous stabilisation (``stab = (s, M, u_n)``, :mod:`.stabilize`; ABAQUS "automatic
stabilization"): one implicit-Euler increment of the viscous regularisation
R(u) + (c / dt) M* (u - u_n) = 0, s = c / dt, solved as the minimum of
Pi(u) = E(u) + s/2 (u - u_n)^T M* (u - u_n) with Jacobian K + s M*, so the same Newton and
line search apply to Pi.  On return ``asm.R`` and ``asm.data`` hold the static residual and
tangent at the solution (without the viscous terms).

Krylov solvers (:mod:`.linsolve`): with stabilisation the mass M* is handed to an iterative
solver as its ``shift_metric`` (the preconditioner of an indefinite tangent is built from
A + sigma M*, :class:`.linsolve._IterativeSolver`); the Krylov iteration count of every linear solve and
whether it met a direction of non-positive curvature (p^T A p <= 0, a proof that the
(stabilised) tangent is indefinite) are recorded per iteration and summed in the result.

Indefinite tangent (past a bifurcation).  An iterative solver with ``solve_descent``
(:meth:`.linsolve._IterativeSolver.solve_descent`) and ``modified_newton`` true returns the exact Newton step while the
(stabilised) tangent A is SPD and otherwise the modified-Newton direction (A + sigma M*)^-1 (-R)
with A + sigma M* SPD (Nocedal & Wright, *Numerical Optimization*, Sec. 3.4): always a descent
direction, so the Armijo line search drives the iteration to a minimum of the energy, not to
a saddle; once the iterate is in the basin of a stable minimum (A SPD) the steps are exact
Newton steps again (quadratic convergence).  The direct solver solves A du = -R as it is.

Inexact Newton (``forcing = "ew"``, the default; iterative linear solvers, i.e. a solver with
an ``rtol`` attribute): the Krylov tolerance of iteration k is the forcing term eta_k of
Eisenstat & Walker (SIAM J. Sci. Comput. 17 (1996) 16, choice 2, gamma = 0.9, alpha = 2):

    eta_k = min(eta_max, gamma (||R_k|| / ||R_{k-1}||)^2),  eta_0 = eta_max = 1e-2,

safeguarded by max(eta_k, gamma eta_{k-1}^2) when gamma eta_{k-1}^2 > 0.1 (no sudden
tightening) and by max(eta_k, 0.5 tol / ||R_k||) (tol the Newton stopping threshold: no
oversolving of the last step; Kelley, *Iterative Methods for Linear and Nonlinear Equations*,
SIAM 1995, Sec. 6.3), never below the solver's own ``rtol`` (restored on return).  The
nonlinear residual decides convergence, so the answer is unchanged; the early iterations,
far from the solution, get a few Krylov iterations instead of a solve to 1e-10.  eta_max is
1e-2, not the customary 0.1-0.9: the relative 2-norm residual of a multigrid-preconditioned CG
drops by 10 in one iteration by removing the stiff components, leaving the soft (wrinkling)
components, which are what Newton needs, unresolved (measured on the 1.3 eps_c saddle of
tests/test_fe_indefinite.py with modified Newton: eta_max 0.1 did not converge in 60
iterations, a one-iteration step threw the residual from 5e-3 to 0.5; 1e-2: 47 iterations /
2,428 Krylov; 1e-3: 53 / 2,672; exact solves: 56 / 3,271; the same minimum to 1e-15).
``forcing = None`` solves every step to the solver's ``rtol``; so does the step after a
modified-Newton direction (``solve_descent`` with a shift: linear, not Newton, convergence;
measured on the 1.3 eps_c saddle of tests/test_fe_indefinite.py: with forcing terms there the
escape needed > 60 iterations instead of 56).

Curvature: for every Newton direction (once the constraints hold) the Rayleigh quotient of
the static tangent, q = du^T K du / du^T M du (M: ``curvature_metric``, default M* if
stabilised, else the identity), is recorded; q < 0 is negative curvature of E (the
tangent is indefinite: past a bifurcation or on an unstable branch).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import SolverError
from .assembly import Assembler
from .bcs import apply_dirichlet, fixed_mask
from .linsolve import LinearSolver


@dataclass
class NewtonResult:
    u: np.ndarray
    converged: bool
    iterations: int
    energy: float
    residual: float  # ||R_f||_inf at the end
    history: list = field(default_factory=list)  # per iteration: dict(res, energy, alpha, descent, curvature)
    reactions: np.ndarray | None = None  # internal forces R at the constrained DOFs (= reactions)
    min_curvature: float = np.inf  # smallest Rayleigh quotient du^T K du / du^T M du over the iterations
    krylov_iterations: int = 0  # iterative linear solvers: total Krylov iterations
    krylov_negative: bool = False  # a Krylov direction had p^T A p <= 0 (indefinite (stabilised) tangent)


EW_GAMMA, EW_ALPHA, EW_ETA_MAX = 0.9, 2.0, 1e-2


def forcing_term(res: float, res_prev: float | None, eta_prev: float | None, tol: float, eta_min: float,
                 eta_max: float = EW_ETA_MAX) -> float:
    """Eisenstat-Walker forcing term (choice 2) with the safeguards of the module docstring:
    the relative Krylov tolerance for the step at nonlinear residual ``res``."""
    if res_prev is None or eta_prev is None or res_prev <= 0.0:
        eta = eta_max
    else:
        eta = EW_GAMMA * (res / res_prev) ** EW_ALPHA
        floor = EW_GAMMA * eta_prev ** EW_ALPHA
        if floor > 0.1:
            eta = max(eta, floor)
        eta = min(eta, eta_max)
    if res > 0.0:
        eta = max(eta, min(eta_max, 0.5 * tol / res))
    return max(eta, eta_min)


class linear_tolerance:
    """Context manager: ``solver.rtol = eta`` inside, the solver's own rtol restored on exit
    (no-op for solvers without an ``rtol``: direct solves are exact)."""

    def __init__(self, solver, eta: float | None):
        self.solver, self.eta = solver, eta

    def __enter__(self):
        self.saved = getattr(self.solver, "rtol", None)
        if self.saved is not None and self.eta is not None:
            self.solver.rtol = max(float(self.eta), float(self.saved))
        return self

    def __exit__(self, *exc):
        if self.saved is not None:
            self.solver.rtol = self.saved
        return False


def newton(
    asm: Assembler,
    u0: np.ndarray,
    fixed_dofs: np.ndarray,
    solver: LinearSolver,
    target: np.ndarray | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-14,
    max_iter: int = 30,
    max_cuts: int = 12,
    stab: tuple | None = None,
    curvature_metric=None,
    forcing: str | None = "ew",
) -> NewtonResult:
    """Solve R(u) = 0 with u = target on ``fixed_dofs`` (target: full-size array or None = 0).

    ``stab = (s, M_data, u_n)``: solve R(u) + s M*(u - u_n) = 0 instead (M_data: BSR values of
    M* on the assembler's pattern, :meth:`Assembler.mass_data`).  ``energy`` is then E + viscous term.
    ``forcing``: "ew" (inexact Newton, module docstring) or None.  A SolverError raised inside
    carries the work done so far as ``iterations`` and ``krylov_iterations`` attributes and
    ``krylov_negative`` (a negative curvature met on the way).
    """
    if forcing not in ("ew", None):
        raise ValueError(f"forcing = {forcing!r}: must be 'ew' or None")
    n = asm.n_dof
    u = np.array(u0, dtype=np.float64).reshape(n).copy()
    fixed = fixed_mask(n, fixed_dofs)
    tgt = np.zeros(n) if target is None else np.asarray(target, dtype=np.float64).reshape(n)
    hist: list = []
    r0 = None
    E = np.nan
    e_floor = 64.0 * np.finfo(float).eps * asm.energy_scale
    if stab is not None:
        s_visc, M_data, u_ref = stab
        Mv = asm.bsr(M_data)
        u_ref = np.asarray(u_ref, dtype=np.float64).reshape(n)
        if hasattr(solver, "shift_metric") and getattr(solver, "_metric_key", None) != id(M_data):
            solver.shift_metric = Mv  # iterative solvers: shift metric of the indefinite path (M*)
            solver._metric_key = id(M_data)
    else:
        s_visc = 0.0
    metric = curvature_metric if curvature_metric is not None else (Mv if stab is not None else None)
    kmin = np.inf
    kits, kneg = 0, False
    eta_min = getattr(solver, "rtol", None)
    inexact = forcing == "ew" and eta_min is not None
    res_prev = eta_prev = None
    shifted_last = False
    it = 0

    def viscous(w):
        v = w - u_ref
        Mw = Mv @ v
        return 0.5 * s_visc * float(v @ Mw), s_visc * Mw

    try:
        for it in range(max_iter + 1):
            E = asm.assemble(u, tangent=True)
            if not np.isfinite(E):
                raise SolverError(f"Newton: energy is not finite at iteration {it} (inverted element)")
            R = asm.R.reshape(n)
            if s_visc:
                Ev, Rv = viscous(u)
                E, R = E + Ev, R + Rv
            d = np.where(fixed, tgt - u, 0.0)  # remaining prescribed displacement
            res = float(np.abs(R[~fixed]).max()) if (~fixed).any() else 0.0
            if r0 is None and not d.any():
                r0 = res
            if r0 is not None and not d.any() and res <= max(atol, rtol * r0):
                hist.append({"res": res, "energy": E, "alpha": 0.0, "descent": True})
                return NewtonResult(u.reshape(-1, 3), True, it, E, res, hist, R[fixed].copy(), kmin, kits, kneg)
            if it == max_iter:
                break
            A = asm.matrix()
            if s_visc:
                asm.data += s_visc * M_data
            rhs = -R - (A @ d if d.any() else 0.0)
            apply_dirichlet(asm.indptr, asm.indices, asm.data, fixed)
            rhs = np.where(fixed, d, rhs)
            solver.setup(A)
            modified = getattr(solver, "modified_newton", False) and hasattr(solver, "solve_descent")
            eta = None
            if inexact and r0 is not None and not d.any() and not shifted_last:
                eta = forcing_term(res, res_prev, eta_prev, max(atol, rtol * r0), eta_min)
                res_prev, eta_prev = res, eta
            try:
                with linear_tolerance(solver, eta):
                    du = solver.solve_descent(rhs) if modified else solver.solve(rhs)
            except SolverError:
                kits += int(solver.info.get("iterations", 0) or 0)  # the failed solve's work
                raise
            kits += int(solver.info.get("iterations", 0) or 0)
            kneg = kneg or bool(solver.info.get("negative_curvature", False))
            # a modified-Newton direction (shifted operator) converges linearly, not as Newton: the
            # forcing terms do not apply; the next solves use the solver's rtol until an exact step
            shifted_last = modified and float(solver.info.get("sigma", 0.0) or 0.0) > 0.0
            if shifted_last:
                res_prev = eta_prev = None
            du[fixed] = d[fixed]  # exact on the constraints (an iterative solve leaves round-off there)
            curv = np.nan
            if not d.any():  # du_c = 0: the free-free block of A is the (stabilised) tangent
                dd = float(du @ du)
                if dd > 0.0:
                    quad = float(du @ (A @ du))
                    if s_visc:
                        quad -= s_visc * float(du @ (Mv @ du))
                    curv = quad / (float(du @ (metric @ du)) if metric is not None else dd)
                    kmin = min(kmin, curv)
            slope = float(R @ du)
            descent = slope < 0.0
            alpha = 1.0
            for _ in range(max_cuts):
                E1 = asm.energy(u + alpha * du)
                if s_visc and np.isfinite(E1):
                    E1 += viscous(u + alpha * du)[0]
                if np.isfinite(E1):
                    if not descent or d.any():
                        break
                    if E1 <= E + 1e-4 * alpha * slope or abs(E1 - E) <= e_floor:
                        break
                alpha *= 0.5
            else:
                raise SolverError(f"Newton: line search failed at iteration {it} (residual {res:.3e})")
            hist.append({"res": res, "energy": E, "alpha": alpha, "descent": descent, "curvature": curv,
                         "krylov": solver.info.get("iterations"), "eta": eta,
                         "krylov_negative": bool(solver.info.get("negative_curvature", False))})
            u += alpha * du
    except SolverError as exc:
        exc.iterations, exc.krylov_iterations = it, kits
        exc.krylov_negative = kneg or bool(solver.info.get("negative_curvature", False))
        raise
    return NewtonResult(u.reshape(-1, 3), False, max_iter, E, res, hist, None, kmin, kits, kneg)
