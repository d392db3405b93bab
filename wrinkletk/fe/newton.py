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

Linear solvers (:mod:`.solver_protocol`, the contract of every backend): with stabilisation
the mass M* is handed to the solver as its shift metric (``set_shift_metric``: the
preconditioner of an indefinite tangent is built from A + sigma M*); the linear iteration
count of every solve and whether it met a direction of non-positive curvature (p^T A p <= 0,
a proof that the (stabilised) tangent is indefinite) are recorded per iteration and summed in
the result.

Indefinite tangent (past a bifurcation).  A solver with ``modified_newton`` true is asked for
``solve_descent``: the exact Newton step while the (stabilised) tangent A is SPD and otherwise
the modified-Newton direction (A + sigma M*)^-1 (-R) with A + sigma M* SPD (Nocedal & Wright,
*Numerical Optimization*, Sec. 3.4): always a descent direction, so the Armijo line search
drives the iteration to a minimum of the energy, not to a saddle; once the iterate is in the
basin of a stable minimum (A SPD) the steps are exact Newton steps again (quadratic
convergence).  Otherwise ``solve`` solves A du = -R as it is.

Inexact Newton (``forcing = "ew"``, the default; iterative linear solvers, i.e. a solver whose
``rtol`` is not None): the Krylov tolerance of iteration k is the forcing term eta_k of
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
components, which are what Newton needs, unresolved.  ``forcing = None`` solves every step to
the solver's ``rtol``.  The step after a modified-Newton direction (``solve_descent`` with a
shift: linear, not Newton, convergence, for which the choice-2 ratio does not hold) gets eta_max:
any CG iterate of the SPD shifted system is a descent direction, and the outer iteration's own
linear rate (sigma / (lambda + sigma) along the soft modes) dwarfs the eta_max a loose solve adds
(Dembo, Eisenstat & Steihaug 1982); the choice-2 ratios restart at the next exact step.

Ill-posed increments (``reject_indefinite_start``, stabilised increments of :mod:`.loading`): if the
first linear solve proves the stabilised tangent K + s M* at the predictor indefinite (a Krylov
direction with p^T A p <= 0), c/dt is below -lambda_min(K) there and the viscous step does not
follow the flow (:mod:`.stabilize`, equation (3)); Newton stops after that one solve with a
SolverError whose ``ill_posed`` is True, so that the increment is cut at once instead of
after ``max_iter`` iterations.

Curvature: for every Newton direction (once the constraints hold) the Rayleigh quotient of
the static tangent, q = du^T K du / du^T M du (M: ``curvature_metric``, default M* if
stabilised, else the identity), is recorded; q < 0 is negative curvature of E (the
tangent is indefinite: past a bifurcation or on an unstable branch).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from ..errors import SolverError
from .assembly import Assembler
from .bcs import apply_dirichlet, fixed_mask
from .bsr import add_scaled
from .solver_protocol import LinearSolver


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
    """Context manager: ``solver.rtol = max(eta, rtol)`` inside, the solver's own rtol restored on
    exit (no-op for a solver whose ``rtol`` is None: direct solves are exact)."""

    def __init__(self, solver: LinearSolver, eta: float | None):
        self.solver, self.eta = solver, eta

    def __enter__(self):
        self.saved = self.solver.rtol
        if self.saved is not None and self.eta is not None:
            self.solver.rtol = max(float(self.eta), float(self.saved))
        return self

    def __exit__(self, *exc):
        if self.saved is not None:
            self.solver.rtol = self.saved
        return False


class _Viscous:
    """The viscous term s/2 (u - u_n)^T M* (u - u_n) of ``stab = (s, M_data, u_n)`` and its gradient."""

    def __init__(self, asm: Assembler, stab: tuple | None):
        self.s, self.M_data, self.Mv = 0.0, None, None
        if stab is not None:
            self.s, self.M_data, u_ref = stab
            self.Mv = asm.bsr(self.M_data)
            self.u_ref = np.asarray(u_ref, dtype=np.float64).reshape(asm.n_dof)

    def __call__(self, w: np.ndarray) -> tuple[float, np.ndarray]:
        v = w - self.u_ref
        Mw = self.Mv @ v
        return 0.5 * self.s * float(v @ Mw), self.s * Mw


def _state(asm: Assembler, u: np.ndarray, visc: _Viscous, fixed: np.ndarray, tgt: np.ndarray, it: int):
    """(E, R, d, res) at u: energy and residual (viscous terms included), the remaining prescribed
    displacement d and ||R_f||_inf; SolverError if E is not finite (an inverted element)."""
    E = asm.assemble(u, tangent=True)
    if not np.isfinite(E):
        raise SolverError(f"Newton: energy is not finite at iteration {it} (inverted element)")
    R = asm.R.reshape(asm.n_dof)
    if visc.s:
        Ev, Rv = visc(u)
        E, R = E + Ev, R + Rv
    d = np.where(fixed, tgt - u, 0.0)
    res = float(np.abs(R[~fixed]).max()) if (~fixed).any() else 0.0
    return E, R, d, res


def _linear_system(asm: Assembler, fixed: np.ndarray, d: np.ndarray, R: np.ndarray, visc: _Viscous):
    """A = K + s M* with identity Dirichlet rows (sharing ``asm.data``) and rhs = -R - A d on the free
    DOFs, d (the remaining prescribed displacement) on the constrained ones."""
    A = asm.matrix()
    if visc.s:
        add_scaled(asm.data, visc.s, visc.M_data)
    rhs = -R - (A @ d if d.any() else 0.0)
    apply_dirichlet(asm.indptr, asm.indices, asm.data, fixed)
    return A, np.where(fixed, d, rhs)


def _solve(solver: LinearSolver, rhs: np.ndarray, eta: float | None, modified: bool) -> np.ndarray:
    """The Newton direction: ``solve_descent`` (modified Newton) or ``solve``, at the tolerance eta."""
    with linear_tolerance(solver, eta):
        return solver.solve_descent(rhs) if modified else solver.solve(rhs)


def _curvature(du: np.ndarray, A, visc: _Viscous, metric) -> float:
    """du^T K du / du^T M du (K = A - s M* on the free DOFs; M = ``metric`` or the identity)."""
    dd = float(du @ du)
    if dd <= 0.0:
        return np.nan
    quad = float(du @ (A @ du))
    if visc.s:
        quad -= visc.s * float(du @ (visc.Mv @ du))
    return quad / (float(du @ (metric @ du)) if metric is not None else dd)


def _line_search(merit, u, du, E: float, slope: float, armijo: bool, max_cuts: int, e_floor: float):
    """alpha = 1, 1/2, ... until ``merit(u + alpha du)`` is finite and (``armijo``) satisfies the
    Armijo condition or changes E by less than its round-off floor; None if no alpha does."""
    alpha = 1.0
    for _ in range(max_cuts):
        E1 = merit(u + alpha * du)
        if np.isfinite(E1):
            if not armijo:
                return alpha
            if E1 <= E + 1e-4 * alpha * slope or abs(E1 - E) <= e_floor:
                return alpha
        alpha *= 0.5
    return None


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
    reject_indefinite_start: bool = False,
) -> NewtonResult:
    """Solve R(u) = 0 with u = target on ``fixed_dofs`` (target: full-size array or None = 0).

    ``stab = (s, M_data, u_n)``: solve R(u) + s M*(u - u_n) = 0 instead (M_data: the scalar
    block values m_ab of M* = m_ab I3 on the assembler's pattern, :meth:`Assembler.mass_data`).  ``energy`` is then E + viscous term.
    ``forcing``: "ew" (inexact Newton, module docstring) or None.  A SolverError raised inside
    carries the work done so far (``iterations``, ``krylov_iterations``, ``krylov_negative``, ``ill_posed``).
    ``reject_indefinite_start``: stop with ``ill_posed`` after the first solve if it proves the
    (stabilised) tangent at ``u0`` indefinite (module docstring).
    """
    if forcing not in ("ew", None):
        raise ValueError(f"forcing = {forcing!r}: must be 'ew' or None")
    n = asm.n_dof
    u, fixed = np.array(u0, dtype=np.float64).reshape(n).copy(), fixed_mask(n, fixed_dofs)
    tgt = np.zeros(n) if target is None else np.asarray(target, dtype=np.float64).reshape(n)
    visc = _Viscous(asm, stab)
    if stab is not None:
        solver.set_shift_metric(visc.Mv, key=id(visc.M_data))  # M*: the metric of the shifted solves
    metric = curvature_metric if curvature_metric is not None else visc.Mv
    e_floor, eta_min = 64.0 * np.finfo(float).eps * asm.energy_scale, solver.rtol
    inexact = forcing == "ew" and eta_min is not None
    merit, hist = functools.partial(_merit, asm, visc), []
    r0 = res_prev = eta_prev = None
    E, kmin, kits, kneg, shifted_last, it = np.nan, np.inf, 0, False, False, 0
    try:
        for it in range(max_iter + 1):
            E, R, d, res = _state(asm, u, visc, fixed, tgt, it)
            if r0 is None and not d.any():
                r0 = res
            if r0 is not None and not d.any() and res <= max(atol, rtol * r0):
                hist.append({"res": res, "energy": E, "alpha": 0.0, "descent": True})
                return NewtonResult(u.reshape(-1, 3), True, it, E, res, hist, R[fixed].copy(), kmin, kits, kneg)
            if it == max_iter:
                break
            A, rhs = _linear_system(asm, fixed, d, R, visc)
            solver.setup(A)
            modified, eta = solver.modified_newton, None
            if inexact and r0 is not None and not d.any():
                if shifted_last:  # after a modified-Newton direction: eta_max (see the module docstring)
                    eta = max(EW_ETA_MAX, eta_min)
                else:
                    eta = forcing_term(res, res_prev, eta_prev, max(atol, rtol * r0), eta_min)
                    res_prev, eta_prev = res, eta
            try:
                du = _solve(solver, rhs, eta, modified)
            finally:
                kits += int(solver.info["iterations"])  # also the work of a failed solve
            kneg = kneg or bool(solver.info["negative_curvature"])
            if reject_indefinite_start and it == 0 and kneg:
                err = SolverError("ill-posed increment: the stabilised tangent at the predictor is indefinite "
                                  "(c/dt below -lambda_min)")
                err.ill_posed, it = True, 1
                raise err
            # a modified-Newton direction (shifted operator) converges linearly, not as Newton: the
            # forcing terms do not apply; the next solves use the solver's rtol until an exact step
            shifted_last = modified and float(solver.info["sigma"]) > 0.0
            if shifted_last:
                res_prev = eta_prev = None
            du[fixed] = d[fixed]  # exact on the constraints (an iterative solve leaves round-off there)
            curv = _curvature(du, A, visc, metric) if not d.any() else np.nan  # du_c = 0: A_ff is the tangent
            kmin = min(kmin, curv)
            slope = float(R @ du)
            alpha = _line_search(merit, u, du, E, slope, slope < 0.0 and not d.any(), max_cuts, e_floor)
            if alpha is None:
                raise SolverError(f"Newton: line search failed at iteration {it} (residual {res:.3e})")
            hist.append({"res": res, "energy": E, "alpha": alpha, "descent": slope < 0.0, "curvature": curv,
                         "krylov": solver.info["iterations"], "eta": eta,
                         "krylov_negative": bool(solver.info["negative_curvature"])})
            u += alpha * du
    except SolverError as exc:
        exc.ill_posed = getattr(exc, "ill_posed", False)
        exc.iterations, exc.krylov_iterations = it, kits
        exc.krylov_negative = kneg or bool(solver.info["negative_curvature"])
        raise
    return NewtonResult(u.reshape(-1, 3), False, max_iter, E, res, hist, None, kmin, kits, kneg)


def _merit(asm: Assembler, visc: _Viscous, w: np.ndarray) -> float:
    """E(w), plus the viscous term if stabilised: the function the line search decreases."""
    E1 = asm.energy(w)
    if visc.s and np.isfinite(E1):
        E1 += visc(w)[0]
    return E1
