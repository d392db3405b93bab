"""The linear-solver backends of the FE model behind the :class:`.solver_protocol.LinearSolver` contract.

- :class:`DirectSolver` ("direct"): sparse LU (SuperLU through scipy) for small problems and
  tests; by default in SuperLU's symmetric mode (MMD ordering of A^T + A, diagonal pivots
  preferred), the choice for a structurally symmetric FE tangent; ``symmetric=False``: COLAMD;
- :class:`AMGSolver` ("amg"): Krylov + pyamg smoothed aggregation with the six rigid-body modes
  as near-nullspace, BSR 3x3 blocks (Vanek, Mandel & Brezina, Computing 56 (1996) 179); good
  for Hex8, poor for Hex20;
- :class:`PMGSolver` ("pmg"): Krylov + two-level p-multigrid Hex20 -> Hex8 (Galerkin coarse
  operator) with SA-AMG (or sparse LU) below and Chebyshev smoothing of a vertical-line (default)
  or nodal block relaxation on the Hex20 level (:class:`.multigrid.PMultigrid`, :mod:`.smoothers`);
- the PETSc backend ("petsc", :mod:`.petsc_solver`), registered when that module is imported
  (it imports without petsc4py; :meth:`~.petsc_solver.PETScSolver.available` says whether it runs).

Krylov method (``krylov``): "cg", "minres", "gmres" or "auto" (CG, switching to the shifted
MINRES path when a direction of non-positive curvature shows the matrix indefinite; see
:class:`_IterativeSolver`).  Hierarchy reuse across Newton iterations: the (expensive) AMG
hierarchy is kept while solves converge within ``rebuild_iterations`` iterations; otherwise it
is rebuilt from the current matrix and the solve continued from the iterate (the total stays
within ``maxiter``); and a rebuild is scheduled for the next set-up once the reused
hierarchy's extra iterations (against the last fresh solve's iterations per decade of residual)
add up to the price of a rebuild in iterations (``rebuild_price``): the rent-or-buy rule, within
twice the best cost in hindsight (:meth:`_IterativeSolver._track_rate`).  How to add a backend: docs/architecture.md, 'How to add a linear solver'.
"""

from __future__ import annotations

import time
from contextlib import nullcontext

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import InputError, SolverError
from . import petsc_solver  # noqa: F401  (registers the "petsc" backend)
from .bsr import BSROperator, ScalarBSR, ShiftedView, dirichlet_mask
from .krylov import KRYLOV, krylov_solve, pcg, pminres
from .memory import coarse_lu_threshold
from .multigrid import PMultigrid, rigid_body_modes
from .solver_protocol import SOLVERS, LinearSolver, SolverBase, register_solver, solver_class
from .sparse_lu import symmetric_lu

__all__ = ["AMGSolver", "DirectSolver", "KRYLOV", "LinearSolver", "PMGSolver", "SOLVERS", "make_solver",
           "rigid_body_modes", "solver_for_mesh"]


@register_solver
class DirectSolver(SolverBase):
    """Sparse LU (scipy.sparse.linalg.splu); exact up to round-off.

    Ordering: ``symmetric=True`` (the default) SuperLU's symmetric mode: MMD ordering of A^T + A
    and diagonal pivots preferred (threshold 0.1; SuperLU user guide, Sec. 2.5 'SymmetricMode'),
    which on the structurally symmetric FE tangent of a box mesh fills less than COLAMD from
    ~10k DOF on, and factorises faster (:func:`.memory.lu_fill`, validation/report/fe/fe_memory.md);
    ``symmetric=False``: COLAMD (scipy's default).  Both solve A x = b exactly (to round-off).

    ``solve_descent(b)`` (used by :func:`.relax.relax`): the solution of (A + sigma M_f) x = b
    with the smallest sigma in {0, sigma_0 4^j} for which A + sigma M_f is positive definite,
    the inertia read from a symmetric-mode LU with diagonal pivots (Sylvester's law: for
    A = L D L^T the signs of the pivots are the signs of the eigenvalues; SuperLU's
    SymmetricMode with diag_pivot_thresh = 0 keeps perm_r = perm_c, U = D L^T), sigma_0 = 1e-3 x
    the median of diag A / diag M_f, M_f the ``shift_metric`` (e.g. M*) with the constrained
    rows/columns removed (identity if None).  Without it, a Psi-tc iteration with the direct
    solver could converge to a saddle: once the shift is below |lambda_min|, the Newton step
    along a negative-curvature direction points to the stationary point (the flat state past
    the onset is one).
    """

    name = "direct"
    rtol = None  # exact solves: no Krylov tolerance

    def __init__(self, symmetric: bool = True, modified_newton: bool = False):
        super().__init__(modified_newton)
        self.symmetric = bool(symmetric)
        self._lu = None
        self._A = None

    def setup(self, A: sp.spmatrix) -> None:
        self._A = sp.csc_matrix(A)
        self._lu = None  # factorised on the first solve (solve_descent factorises its own)
        self.info = {"iterations": 0, "negative_curvature": False, "sigma": 0.0, "setups": 0}

    def _factor(self) -> None:
        try:
            self._lu = symmetric_lu(self._A) if self.symmetric else spla.splu(self._A)
        except RuntimeError as exc:  # "Factor is exactly singular"
            raise SolverError(f"direct solver: LU factorisation failed ({exc})") from exc
        self.info["nnz_LU"] = int(self._lu.L.nnz + self._lu.U.nnz)

    def solve(self, b: np.ndarray) -> np.ndarray:
        if self._lu is None:
            self._factor()
        x = self._lu.solve(np.asarray(b, dtype=np.float64))
        if not np.all(np.isfinite(x)):
            raise SolverError("direct solver: non-finite solution")
        self.info["iterations"] = 1
        return x

    def solve_descent(self, b: np.ndarray, max_attempts: int = 12) -> np.ndarray:
        A = self._A
        free = ~dirichlet_mask(BSROperator(sp.bsr_matrix(A, blocksize=(3, 3))))
        D = sp.diags(free.astype(np.float64))
        M = self.shift_metric
        M = sp.identity(A.shape[0], format="csc") if M is None else sp.csc_matrix(M.tobsr() if isinstance(M, ScalarBSR) else M)
        Mf = (D @ M @ D).tocsc()
        dA, dM = A.diagonal(), Mf.diagonal()
        ok = free & (dM > 0)
        sigma0 = 1e-3 * float(np.median(np.abs(dA[ok]) / dM[ok])) if ok.any() else 1e-3
        sigma, neg_seen, inertia_known = 0.0, False, True
        for attempt in range(max_attempts):
            B = A + sigma * Mf if sigma > 0 else A
            try:
                lu = symmetric_lu(B, diag_pivot_thresh=0.0)
            except RuntimeError:  # singular: shift
                neg_seen = True
                sigma = sigma0 if sigma == 0 else 4.0 * sigma
                continue
            if not np.array_equal(lu.perm_r, lu.perm_c):  # off-diagonal pivots: inertia unknown
                inertia_known = False
                break
            if np.count_nonzero(lu.U.diagonal() < 0.0) == 0:
                break
            neg_seen = True
            sigma = sigma0 if sigma == 0 else 4.0 * sigma
        else:
            raise SolverError(f"direct solver: no positive definite shift A + sigma M up to sigma = {sigma:.3g}")
        x = lu.solve(np.asarray(b, dtype=np.float64))
        if not np.all(np.isfinite(x)):
            raise SolverError("direct solver: non-finite solution")
        self.info.update(iterations=1, sigma=sigma, negative_curvature=neg_seen, inertia_known=inertia_known,
                         method="ldl-shifted" if sigma > 0 else "ldl")
        return x


class _IterativeSolver(SolverBase):
    """Shared Krylov driver: subclasses define ``_build()`` (hierarchy from ``self.P_op``) and
    ``_refresh()`` (cheap per-matrix update) and set ``self.prec``.

    Indefinite matrices (``krylov = "auto"``; past a bifurcation the stabilised tangent
    A = K + (c/dt) M* has eigenvalues below zero).  A multigrid cycle built from an
    indefinite A is not SPD and neither CG nor GMRES converge with it.  Instead the preconditioner is
    built from the shifted operator

        B_sigma = A + sigma M_f,  sigma > -lambda_min(A, M_f)  =>  B_sigma SPD,

    (M_f: ``shift_metric``, the consistent mass M* with the constrained rows/columns
    removed, or the identity on the free DOFs when none is given) and the system A x = b
    itself is solved by preconditioned MINRES (:func:`.krylov.pminres`), which needs a
    symmetric A and an SPD preconditioner only.  With Q ~ B_sigma^-1 the preconditioned
    spectrum is mu = lambda / (lambda + sigma), lambda the eigenvalues of the pencil
    (A, M_f): the bulk (lambda >> sigma) clusters at 1 and the few negative lambda map to
    [lambda_min / (lambda_min + sigma), 0), i.e. to [-1, 0) for sigma = 2 |lambda_min| --
    a handful of outliers that cost MINRES a few iterations each.

    sigma: on the first CG direction p with p^T A p <= 0 (proof of indefiniteness),
    sigma_0 = 2 max(-q, sigma_floor), q = p^T A p / p^T M_f p >= lambda_min (Rayleigh
    quotient), sigma_floor = ``shift_floor`` x the mean diagonal ratio of A to M_f (so that a
    barely negative q still gives a useful shift); the hierarchy is built from B_sigma and
    MINRES started from the CG iterate.  If MINRES meets r^T Q r < 0 (Q not SPD: sigma too
    small) or does not converge, sigma is multiplied by ``shift_growth`` and the hierarchy
    rebuilt (at most ``shift_attempts`` times).  sigma is kept for the next matrices (Newton
    iterations, increments: the spectrum moves slowly) and set to 0 at the next hierarchy
    rebuild (back to CG with the hierarchy of A) when the last MINRES showed no negative
    Ritz value.  The smallest Ritz value mu_min gives ``lambda_min_estimate`` = sigma mu_min /
    (1 - mu_min), only indicative: Ritz values lie inside the spectrum and the multigrid
    cycle is not exactly B_sigma^-1 on the smooth wrinkling modes (it underestimates
    |lambda_min|), so it is not used to lower sigma.
    Negative curvature is reported either way: a CG direction with p^T A p <= 0 or a
    negative Ritz value of MINRES (both prove A indefinite).

    Budget: the shifted MINRES of one solve gets at most ``shift_maxiter`` iterations (all
    sigma attempts together).  Past the onset it either converges in a few hundred iterations
    or stalls on the cluster of nearly singular
    wrinkling modes around zero; a failed solve then fails the Newton increment quickly and
    the load stepping cuts it, which doubles the viscous shift c/dt (ABAQUS: more damping
    where the structure is unstable) until K + (c/dt) M* is definite again.

    Attainable accuracy: near a bifurcation A is nearly singular and the MINRES residual
    stagnates at ~ eps ||A|| ||x|| / ||b|| (restarts no longer halve it).  A stagnated solve
    with a relative residual <= ``stagnation_rtol`` is accepted (``info["stagnated"]``): for
    Newton it is an inexact step with forcing term eta = that residual < 1, which keeps the
    local convergence (Dembo, Eisenstat & Steihaug, SIAM J. Numer. Anal. 19 (1982) 400);
    Newton's own test on the nonlinear residual decides convergence.

    Storage: B_sigma is not a second matrix.  M_f has scalar blocks (M* = m_ab I3,
    :class:`.bsr.ScalarBSR`: 8 bytes a block) and B_sigma is the view A x + sigma M_f x
    (:class:`.bsr.ShiftedView`); the smoothers and the coarse Galerkin operator are built from
    the parts (A, sigma, M_f) (:func:`.bsr.shift_parts`).
    """

    name = "iterative"

    def __init__(self, rtol: float = 1e-8, maxiter: int = 2000, rebuild_iterations: int = 200,
                 reuse: bool = True, krylov: str = "auto", shift_floor: float = 1e-4, shift_growth: float = 4.0,
                 shift_attempts: int = 6, stagnation_rtol: float = 1e-6, shift_maxiter: int = 500,
                 descent_rtol: float = 1e-6, modified_newton: bool = False):
        super().__init__(modified_newton)
        if krylov not in KRYLOV:
            raise InputError(f"krylov = {krylov!r}: must be one of {', '.join(KRYLOV)}")
        self.rtol, self.maxiter, self.rebuild_iterations, self.reuse = rtol, maxiter, rebuild_iterations, reuse
        self.krylov = krylov
        self.shift_floor, self.shift_growth, self.shift_attempts = shift_floor, shift_growth, int(shift_attempts)
        self.stagnation_rtol = float(stagnation_rtol)
        self.shift_maxiter = int(shift_maxiter)
        self.descent_rtol = float(descent_rtol)
        self._fresh_rate = None  # CG iterations per decade of residual with the hierarchy of its own matrix
        self._excess = 0.0  # extra iterations of the reused hierarchy since its build
        self._rebuild_next = False
        self.built = False
        self.A = None
        self.P_op = None
        self.sigma = 0.0  # shift of the operator the preconditioner is built from (0: A itself)
        self._built_sigma = None
        self._next_sigma = None
        self._metric_free = None  # (id of shift_metric, M_f as a ScalarBSR)
        self.direction = None
        self.info.update(solves=0, krylov_iterations=0)

    # ------------------------------------------------------------ shifted operator
    def _metric(self) -> ScalarBSR:
        """M_f on the pattern of A: the scalar blocks of ``shift_metric`` (M = m_ab I3, e.g. M*; None:
        the identity) restricted to the free DOFs (M_f = D_f M D_f, applied as f * (M (f * x)))."""
        key = id(self.shift_metric)
        if self._metric_free is not None and self._metric_free[0] == key:
            return self._metric_free[1]
        op = self.A
        free = ~dirichlet_mask(op)
        M = self.shift_metric
        if M is None:
            Ms = ScalarBSR.identity(op.indptr, op.indices, op.shape)
        elif isinstance(M, ScalarBSR):
            if not (np.array_equal(M.indptr, op.indptr) and np.array_equal(M.indices, op.indices)):
                raise ValueError("shift_metric: its block pattern differs from that of the matrix")
            Ms = M
        else:
            Ms = ScalarBSR(op.indptr, op.indices, _scalar_blocks_on(M, op, free), op.shape)
        Mf = Ms.masked(free)
        self._metric_free = (key, Mf)
        return Mf

    def _metric_apply(self, x: np.ndarray) -> np.ndarray:
        return self._metric() @ x

    def _shift_scale(self) -> float:
        """Mean over the free DOFs of diag(A) / diag(M_f): the scale of the pencil's spectrum."""
        dM = self._metric().diagonal()
        dA = self.A.A.diagonal()
        ok = self._metric().f.astype(bool) & (dM > 0)
        return float(np.mean(dA[ok] / dM[ok])) if ok.any() else 1.0

    def _set_operator(self) -> None:
        """P_op = A + sigma M_f (a :class:`.bsr.ShiftedView` of A: no second copy of the blocks)."""
        self.P_op = ShiftedView(self.A, self.sigma, self._metric()) if self.sigma > 0.0 else self.A

    # ------------------------------------------------------------ interface
    def setup(self, A: sp.spmatrix) -> None:
        t0 = time.perf_counter()
        self.A = BSROperator(A)
        self._set_operator()
        self._refresh()
        self._fresh = False
        self._reset_solve_info()
        if not self.built or not self.reuse or self._rebuild_next:
            self._rebuild()
        self.info["setup_time"] = time.perf_counter() - t0

    #: the price of a rebuild in CG iterations (:meth:`_track_rate`): the measured ratio of a
    #: rebuild's time to an iteration's, for an SA hierarchy 4.5-7.6 (validation/report/fe/fe_at_scale.md,
    #: section 13); a subclass whose rebuild differs gives its own (:meth:`rebuild_price`)
    REBUILD_PRICE = 6.0

    def rebuild_price(self) -> float:
        """The cost of a rebuild in CG iterations of the current hierarchy (a model, not a clock:
        the same scene gives the same solver path on every machine and after a resume)."""
        return self.REBUILD_PRICE

    def _track_rate(self, fresh: bool, its: int, residual: float) -> None:
        """Reuse rule (rent or buy): a converged CG solve of ``its`` iterations to the relative
        ``residual``.  A fresh hierarchy's solve sets the reference rate r_0 (iterations per
        decade of residual reduction); each solve with the reused (stale) hierarchy adds its
        extra iterations, max(0, its - r_0 d) (d its decades), to an account, and once the
        account exceeds :meth:`rebuild_price` the next ``setup`` rebuilds.  Paying for a rebuild
        only after its price has been spent on slow solves costs at most twice the best choice
        made in hindsight (the ski-rental argument: Karlin, Manasse, Rudolph & Sleator,
        Algorithmica 3 (1988) 79); a cheap SA hierarchy is rebuilt sooner than a large coarse LU."""
        decades = max(-np.log10(min(max(residual, 1e-16), 0.5)), 0.3)
        if fresh:
            self._fresh_rate, self._excess = its / decades, 0.0
        elif self._fresh_rate is not None:
            self._excess += max(0.0, its - self._fresh_rate * decades)
            if self._excess > self.rebuild_price():
                self._rebuild_next = True

    def _rebuild(self, sigma: float | None = None) -> None:
        """New hierarchy from A + sigma M_f (sigma None: the pending re-estimate, else unchanged)."""
        ts = time.perf_counter()
        if sigma is None:
            sigma = self._next_sigma if self._next_sigma is not None else self.sigma
        self._next_sigma = None
        if sigma != self.sigma or self.P_op is None:
            self.sigma = float(sigma)
            self._set_operator()
            self._refresh()
        self._build()
        self._rebuild_next = False
        self.built = self._fresh = True
        self._built_sigma = self.sigma
        self.info["setups"] += 1
        self.info["setup_time"] = self.info.get("setup_time", 0.0) + time.perf_counter() - ts

    def _variable_prec(self) -> bool:
        """Whether ``prec`` varies between applications (then CG runs in its flexible form)."""
        return False

    def _fixed_prec(self):
        """Context in which ``prec`` is a fixed linear operator (for MINRES, GMRES)."""
        return nullcontext()

    def _run(self, b, x0=None, method=None, maxiter=None):
        method = method or ("minres-shifted" if self.sigma > 0.0 else self.krylov)
        maxiter = self.maxiter if maxiter is None else maxiter
        if method == "minres-shifted":
            with self._fixed_prec():
                x, ki = pminres(self.A, b, self.prec, x0=x0, rtol=self.rtol, maxiter=maxiter)
            ki.update(method="minres-shifted", min_curvature=np.nan, direction=None)
            return x, ki
        if method in ("auto", "cg"):  # auto: CG stopped at negative curvature (the shifted path in solve())
            x, ci = pcg(self.A, b, self.prec, x0=x0, rtol=self.rtol, maxiter=maxiter,
                        stop_on_negative=method == "auto", flexible=self._variable_prec())
            return x, {"method": "cg", "iterations": ci["iterations"], "residual": ci["residual"],
                       "converged": ci["converged"], "min_curvature": ci["min_curvature"],
                       "negative_curvature": ci["negative_curvature"], "direction": ci["direction"]}
        with self._fixed_prec():
            return krylov_solve(self.A, b, self.prec, method=method, rtol=self.rtol, maxiter=maxiter, x0=x0)

    def _initial_shift(self, direction) -> float:
        """2 max(-q, floor): q the Rayleigh quotient p^T A p / p^T M_f p of the CG direction."""
        floor = self.shift_floor * self._shift_scale()
        q = 0.0
        if direction is not None:
            pm = float(direction @ self._metric_apply(direction))
            if pm > 0:
                q = float(direction @ (self.A @ direction)) / pm
        return 2.0 * max(-q, floor)

    def _shifted_solve(self, b, x0, direction, used):
        """MINRES with the hierarchy of A + sigma M_f; sigma raised until it converges."""
        if self.sigma == 0.0:
            self._rebuild(self._initial_shift(direction))
        elif self._built_sigma != self.sigma or not self._fresh:
            self._rebuild(self.sigma)
        ki = None
        limit = min(self.maxiter, used + self.shift_maxiter)
        for attempt in range(self.shift_attempts + 1):
            x, ki = self._run(b, x0=x0, method="minres-shifted", maxiter=max(1, limit - used))
            used += ki["iterations"]
            if (ki["converged"] or ki.get("stagnated")) and np.all(np.isfinite(x)):
                break  # stagnation: a larger shift does not raise the attainable accuracy
            if attempt == self.shift_attempts or used >= limit:
                break
            if np.all(np.isfinite(x)):
                x0 = x
            self._rebuild(self.sigma * self.shift_growth)  # Q not SPD or too slow: larger shift
        ki["iterations"] = used
        return x, ki

    def solve(self, b: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        b = np.asarray(b, dtype=np.float64)
        fresh = self._fresh
        stale = self.reuse and not self._fresh
        # a reused hierarchy gets rebuild_iterations; then a new one continues from the iterate
        x, ki = self._run(b, maxiter=min(self.maxiter, self.rebuild_iterations) if stale else None)
        its = ki["iterations"]
        rebuilt = False
        neg = bool(ki["negative_curvature"])
        cg_negative = self.krylov == "auto" and self.sigma == 0.0 and neg
        if stale and not ki["converged"] and not cg_negative:
            self._rebuild()
            rebuilt = True
            x2, ki2 = self._run(b, x0=x if np.all(np.isfinite(x)) else None, maxiter=max(1, self.maxiter - its))
            neg = neg or bool(ki2["negative_curvature"])
            ki2["min_curvature"] = min(ki["min_curvature"], ki2["min_curvature"]) \
                if np.isfinite(ki2["min_curvature"]) else ki["min_curvature"]
            ki2["direction"] = ki2["direction"] if ki2["direction"] is not None else ki["direction"]
            ki2["iterations"] += its
            x, ki = x2, ki2
        if self.krylov == "auto" and self.sigma == 0.0 and ki["negative_curvature"] and not ki["converged"]:
            # indefinite: MINRES with the hierarchy of the shifted (SPD) operator, from the CG iterate
            d, mc = ki["direction"], ki["min_curvature"]
            x, ki = self._shifted_solve(b, x, d, ki["iterations"])
            ki.update(method="cg+minres-shifted", direction=d, min_curvature=mc)
            rebuilt = True
        elif self.sigma > 0.0 and not ki["converged"]:
            x, ki = self._shifted_solve(b, x if np.all(np.isfinite(x)) else None, None, ki["iterations"])
            rebuilt = True
        ki["negative_curvature"] = bool(ki["negative_curvature"] or neg)
        if self.sigma > 0.0 and ki.get("method", "").endswith("minres-shifted"):
            # next hierarchy: sigma = 2 |lambda_min| from the smallest Ritz value, or back to 0
            mu = ki.get("min_ritz", np.nan)
            lam = self.sigma * mu / (1.0 - mu) if np.isfinite(mu) else np.nan
            if np.isfinite(mu) and mu >= 0.0:
                self._next_sigma = 0.0
            ki["lambda_min_estimate"] = lam
        if ki.get("method") == "cg" and not rebuilt and ki["converged"]:
            self._track_rate(fresh, ki["iterations"], ki["residual"])
        self.direction = ki.pop("direction", None)
        self.info.update(ki, rebuilt=rebuilt, solve_time=time.perf_counter() - t0, sigma=self.sigma)
        self.info["solves"] += 1
        self.info["krylov_iterations"] += ki["iterations"]
        if not ki["converged"] and ki.get("stagnated") and ki["residual"] <= self.stagnation_rtol:
            ki["converged"] = True  # inexact Newton step (see the class docstring)
            self.info["converged"] = True
        if not ki["converged"] or not np.all(np.isfinite(x)):
            raise SolverError(f"{self.name}-{ki['method']}: no convergence to rtol {self.rtol:g} in "
                              f"{self.maxiter} iterations (relative residual {ki['residual']:.2e})")
        return x

    # ------------------------------------------------------------ modified Newton
    def solve_descent(self, b: np.ndarray) -> np.ndarray:
        """A Newton direction for the minimisation of an energy with Hessian A: x = A^-1 b if A is
        SPD, else the modified-Newton direction x = (A + sigma M_f)^-1 b with A + sigma M_f SPD.

        Modified Newton with a Hessian shift (Nocedal & Wright, *Numerical Optimization*, 2nd
        ed., Sec. 3.4, Alg. 3.3 with the multiple of M_f instead of the identity): for b = -R the
        direction satisfies R.x = -b^T B^-1 b < 0 (descent), so the Armijo line search of
        :func:`.newton.newton` applies and Newton moves to a minimum of the (stabilised) energy,
        never to a saddle.  (Solving the indefinite A x = b exactly, :meth:`solve`, gives the
        step to the nearest stationary point: past the wrinkling onset, with A nearly singular
        along the wrinkle mode, that step is huge and the next tangent far more indefinite.)

        Path: CG on A with the current hierarchy (stopped at the first direction p with
        p^T A p <= 0; the stale-hierarchy rule of :meth:`solve`).  Converged without negative
        curvature: the exact Newton step (with a hierarchy built from a shifted operator the
        next rebuild returns to sigma = 0).  Negative curvature: sigma_p = 2 max(-q, floor)
        from the Rayleigh quotient q = p^T A p / p^T M_f p (:meth:`_initial_shift`; q >=
        lambda_min, so sigma_p can be too small); the hierarchy is rebuilt at sigma_p unless
        the current sigma lies in [sigma_p / 2, 4 sigma_p] (a larger shift shortens the steps
        along the wrinkle mode; a smaller one is caught by the CG test below; the interval keeps
        a hierarchy whose sigma differs from sigma_p by round-off); then CG on B = A + sigma M_f with that hierarchy.  CG meeting
        p^T B p <= 0 proves sigma too small: sigma = 2 (sigma - p^T B p / p^T M_f p)
        (> 2 |lambda_min| along p), rebuild, repeat (at most ``shift_attempts`` times).  Any CG
        iterate x_k of an SPD B from 0 satisfies b^T x_k = x_k^T B x_k > 0, so the shifted solve
        only needs ``descent_rtol`` (a direction, not the Newton step).  ``info``: method "cg"
        or "cg+cg-shifted", sigma (0: exact Newton step), negative_curvature (A proven
        indefinite).
        """
        t0 = time.perf_counter()
        b = np.asarray(b, dtype=np.float64)
        fresh = self._fresh
        stale = self.reuse and not self._fresh
        x, ki = self._run(b, method="auto", maxiter=min(self.maxiter, self.rebuild_iterations) if stale else None)
        its, rebuilt = ki["iterations"], False
        if stale and not ki["converged"] and not ki["negative_curvature"]:
            self._rebuild()
            rebuilt = True
            x, ki2 = self._run(b, x0=x if np.all(np.isfinite(x)) else None, method="auto",
                               maxiter=max(1, self.maxiter - its))
            its += ki2["iterations"]
            ki2["min_curvature"] = min(ki["min_curvature"], ki2["min_curvature"])
            ki = ki2
        neg = bool(ki["negative_curvature"])
        mc = ki["min_curvature"]
        shift_used = 0.0
        if not neg:
            if self.sigma > 0.0 and ki["converged"]:
                self._next_sigma = 0.0  # A is (numerically) definite again: next hierarchy from A
            method = "cg"
        else:
            method = "cg+cg-shifted"
            x, ki, its, rebuilt_b = self._descent_shifted(b, ki["direction"], its)
            rebuilt = rebuilt or rebuilt_b
            shift_used = self.sigma
        if method == "cg" and not rebuilt and ki["converged"]:
            self._track_rate(fresh, its, ki["residual"])
        self.direction = None
        self.info.update(method=method, iterations=its, residual=ki["residual"], converged=ki["converged"],
                         negative_curvature=neg, min_curvature=mc, rebuilt=rebuilt, sigma=shift_used,
                         lambda_min_estimate=np.nan, solve_time=time.perf_counter() - t0)
        self.info["solves"] += 1
        self.info["krylov_iterations"] += its
        if not ki["converged"] or not np.all(np.isfinite(x)):
            raise SolverError(f"{self.name}-{method}: no convergence (relative residual {ki['residual']:.2e}, "
                              f"sigma {self.sigma:.3g}) in {self.maxiter} iterations")
        return x

    def _descent_shifted(self, b, direction, its):
        """CG on B = A + sigma M_f from 0, sigma from the CG direction ``direction`` of A and raised
        while CG meets p^T B p <= 0 (:meth:`solve_descent`); returns (x, ki, its, rebuilt)."""
        rebuilt = False
        sigma_p = self._initial_shift(direction)
        if self.sigma == 0.0 or not (0.5 * sigma_p <= self.sigma <= 4.0 * sigma_p):
            self._rebuild(sigma_p)
            rebuilt = True
        elif self._built_sigma != self.sigma:
            self._rebuild(self.sigma)
            rebuilt = True
        rtol = max(self.rtol, self.descent_rtol)
        for attempt in range(self.shift_attempts + 1):
            x, ci = pcg(self.P_op, b, self.prec, rtol=rtol, maxiter=max(1, self.maxiter - its),
                        stop_on_negative=True, flexible=self._variable_prec())
            its += ci["iterations"]
            if not ci["negative_curvature"]:
                ki = {"converged": ci["converged"], "residual": ci["residual"]}
                if ci["converged"] or self._fresh or its >= self.maxiter:
                    break
                self._rebuild(self.sigma)  # a stale hierarchy too slow for B: rebuild, solve again
                rebuilt = True
                continue
            p = ci["direction"]
            pm = float(p @ self._metric_apply(p))
            qB = float(p @ (self.P_op @ p)) / pm if pm > 0 else 0.0
            ki = {"converged": False, "residual": ci["residual"]}
            if attempt == self.shift_attempts or its >= self.maxiter:
                break
            self._rebuild(max(2.0 * (self.sigma - qB), self.shift_growth * self.sigma))
            rebuilt = True
        return x, ki, its, rebuilt



def _scalar_blocks_on(M, op: BSROperator, free: np.ndarray) -> np.ndarray:
    """The scalars m of a sparse metric M whose 3x3 blocks are m I3 (on the free DOFs), gathered on
    the block pattern of ``op`` (M's free-free pattern must be contained in it)."""
    Mb = M if (sp.issparse(M) and M.format == "bsr" and M.blocksize == (3, 3)) else sp.bsr_matrix(M, blocksize=(3, 3))
    Mb.sort_indices()
    if np.array_equal(Mb.indptr, op.indptr) and np.array_equal(Mb.indices, op.indices):
        data = np.array(Mb.data, dtype=np.float64)
    else:
        rows = np.repeat(np.arange(op.shape[0] // 3), np.diff(op.indptr))
        Mc = sp.csr_matrix(Mb)
        cols = op.indices.astype(np.int64)
        data = np.zeros((len(cols), 3, 3))
        for a in range(3):
            for c in range(3):
                data[:, a, c] = np.asarray(Mc[3 * rows + a, 3 * cols + c]).ravel()
        fr = free.astype(np.float64)
        Df = sp.diags(fr)
        fr3 = fr.reshape(-1, 3)
        if not np.isclose((data * fr3[rows][:, :, None] * fr3[cols][:, None, :]).sum(), (Df @ Mc @ Df).sum(),
                          rtol=1e-12, atol=1e-300):
            raise ValueError("shift_metric: its free-free pattern is not contained in that of the matrix")
    m = data[:, 0, 0].copy()
    if not np.allclose(data, m[:, None, None] * np.eye(3), rtol=1e-12, atol=1e-14 * max(np.abs(m).max(), 1e-300)):
        raise ValueError("shift_metric: its 3x3 blocks must be m I3 (a mass matrix of unit density, or the identity)")
    return m


@register_solver
class AMGSolver(_IterativeSolver):
    """Krylov + pyamg smoothed-aggregation AMG (BSR 3x3, rigid-body modes, symmetric strength theta).

    The hierarchy is built at the first ``setup`` and then reused as preconditioner for new
    matrices (Newton iterations) until a solve needs more than ``rebuild_iterations``
    iterations or fails; then it is rebuilt from the current matrix and the solve repeated.
    """

    name = "amg"

    def __init__(self, X: np.ndarray, rtol: float = 1e-8, maxiter: int = 2000, theta: float = 0.05,
                 max_coarse: int = 500, rebuild_iterations: int = 200, reuse: bool = True, krylov: str = "auto",
                 **shift_options):
        super().__init__(rtol, maxiter, rebuild_iterations, reuse, krylov, **shift_options)
        self.B = rigid_body_modes(np.asarray(X, dtype=np.float64))
        self.theta, self.max_coarse = theta, max_coarse
        self.ml = None

    @classmethod
    def for_mesh(cls, mesh, node_map, X_unknown, **options):
        """The rigid-body modes of the unknown nodes; the Newton tolerance's Krylov rtol 1e-10."""
        return cls(X=X_unknown, **({"rtol": 1e-10} | options))

    def _refresh(self) -> None:
        pass

    def _build(self) -> None:
        import pyamg

        self.ml = self.prec = None  # the old hierarchy is not kept alive during the rebuild
        A = self.P_op.assembled() if isinstance(self.P_op, ShiftedView) else self.P_op.A  # pyamg needs B's values
        self.ml = pyamg.smoothed_aggregation_solver(
            A, B=self.B, strength=("symmetric", {"theta": self.theta}), max_coarse=self.max_coarse)
        self.prec = self.ml.aspreconditioner(cycle="V")
        self.info["levels"] = len(self.ml.levels)
        self.info["operator_complexity"] = float(self.ml.operator_complexity())


@register_solver
class PMGSolver(_IterativeSolver):
    """Krylov + p-multigrid Hex20 -> Hex8 (Galerkin) + SA-AMG on the Hex8 level (:class:`.multigrid.PMultigrid`).

    Per ``setup`` (every Newton iteration) the Chebyshev smoother is refreshed for the new
    matrix (its relaxation: line-block Cholesky factors or nodal block inverses, and the Lanczos
    lambda_max: ~12 products); the coarse Galerkin operator and its SA hierarchy (or LU) are
    rebuilt only when the reuse rule asks for it.  ``smoother``: a name of
    :data:`.smoothers.RELAXATIONS` ("line": vertical node lines, needs the box lattice; "node").
    ``coarse_krylov`` / ``coarse_rtol``: the Hex8 level above ``coarse_direct_below`` DOF solved by
    CG with the SA cycle to that tolerance (CG outside then runs flexible; MINRES and GMRES get the
    fixed SA cycle), see :class:`.multigrid.PMultigrid`.
    """

    name = "pmg"

    def __init__(self, mesh, node_map=None, rtol: float = 1e-8, maxiter: int = 2000, degree: int | None = None,
                 theta: float = 0.05, max_coarse: int = 500, rebuild_iterations: int = 200, reuse: bool = True,
                 krylov: str = "auto", coarse_direct_below: int = 0, smoother: str = "line",
                 coarse_krylov: bool = True, coarse_rtol: float = 0.1, **shift_options):
        super().__init__(rtol, maxiter, rebuild_iterations, reuse, krylov, **shift_options)
        self.pmg = PMultigrid(mesh, node_map, degree=degree, theta=theta, max_coarse=max_coarse,
                              coarse_direct_below=coarse_direct_below, smoother=smoother,
                              coarse_krylov=coarse_krylov, coarse_rtol=coarse_rtol)
        self.prec = self.pmg

    @classmethod
    def for_mesh(cls, mesh, node_map, X_unknown, **options):
        """The Hex20 mesh and node map; the coarse Hex8 level factorised below
        :func:`.memory.coarse_lu_threshold` coarse DOF (periodic or rollers); Krylov rtol 1e-10."""
        defaults = {"rtol": 1e-10, "coarse_direct_below": coarse_lu_threshold(node_map is not None)}
        return cls(mesh=mesh, node_map=node_map, **(defaults | options))

    @classmethod
    def scene_options(cls, fe) -> dict:
        """``fe.modified_newton`` and the fine-level smoother ``fe.smoother``."""
        return super().scene_options(fe) | {"smoother": fe.smoother}

    #: rebuild price with an exact coarse LU (a rebuild refactorises): measured 34-75 iterations
    #: from 8k to 49k coarse DOF (fe_at_scale.md, section 13)
    REBUILD_PRICE_LU = 50.0

    def rebuild_price(self) -> float:
        return self.REBUILD_PRICE_LU if self.pmg.coarse_nnz_lu else self.REBUILD_PRICE

    def _refresh(self) -> None:
        self.pmg.update(self.P_op)

    def _build(self) -> None:
        self.pmg.build_coarse()
        self.info.update(self.pmg.info)

    def _variable_prec(self) -> bool:
        return self.pmg.variable

    def _fixed_prec(self):
        return self.pmg.fixed()


def _available_class(kind: str) -> type:
    cls = solver_class(kind)
    ok, why = cls.available()
    if not ok:
        raise InputError(f"linear solver = {kind!r}: {why}")
    return cls


def make_solver(kind: str = "direct", **options) -> LinearSolver:
    """The backend registered as ``kind`` (:data:`.solver_protocol.SOLVERS`: "direct", "amg",
    "pmg", "petsc") built with the keyword ``options`` of its constructor; InputError for an
    unknown kind or a backend whose dependencies are missing (:meth:`LinearSolver.available`)."""
    return _available_class(kind)(**options)


def solver_for_mesh(kind: str, mesh, node_map, X_unknown, fe=None, **options) -> LinearSolver:
    """The backend ``kind`` for an FE model's mesh, built by its
    :meth:`~.solver_protocol.SolverBase.for_mesh` (each backend takes what it needs: the mesh,
    the periodic ``node_map`` or None, the unknown nodes' coordinates ``X_unknown``); ``fe``: a
    scene's [fe] section, of which the backend reads its
    :meth:`~.solver_protocol.SolverBase.scene_options`; ``options``: constructor options on top."""
    cls = _available_class(kind)
    return cls.for_mesh(mesh, node_map, X_unknown, **((cls.scene_options(fe) if fe is not None else {}) | options))
