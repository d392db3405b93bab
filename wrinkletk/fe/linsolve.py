"""Linear solvers behind one small interface, so that another backend (PETSc) can be added.

A solver has ``setup(A)`` (A: scipy sparse, usually the BSR(3) tangent with the Dirichlet
rows/columns already set to the identity) and ``solve(b) -> x``; ``info`` holds the last
solve's diagnostics (iterations, residual, and for the iterative solvers
``negative_curvature`` / ``min_curvature``: a CG search direction with p^T A p <= 0 proves
the matrix indefinite, :func:`.krylov.pcg`).  Implemented:

- :class:`DirectSolver` (SuperLU through scipy, for small problems and tests);
- :class:`AMGSolver`: Krylov + pyamg smoothed aggregation with the six rigid-body modes
  as near-nullspace, BSR 3x3 blocks (Vanek, Mandel & Brezina, Computing 56 (1996) 179);
  good for Hex8, poor for Hex20 (notes: 359 vs 170 iterations at mu_ratio 100);
- :class:`PMGSolver`: Krylov + two-level p-multigrid Hex20 -> Hex8 (Galerkin coarse
  operator) with SA-AMG below and Chebyshev / block-Jacobi smoothing on the Hex20 level
  (:class:`.krylov.PMultigrid`).

Krylov method (``krylov``): "cg", "minres", "gmres" or "auto" (CG, switching to GMRES from
the CG iterate when a direction of non-positive curvature shows the matrix indefinite;
:func:`.krylov.krylov_solve`).  Hierarchy reuse across Newton iterations: the (expensive)
AMG hierarchy is kept while solves need at most ``rebuild_iterations`` iterations and
converge; otherwise it is rebuilt from the current matrix and the solve repeated.
"""

from __future__ import annotations

import time
from typing import Protocol

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import InputError, SolverError


class LinearSolver(Protocol):
    info: dict

    def setup(self, A: sp.spmatrix) -> None: ...

    def solve(self, b: np.ndarray) -> np.ndarray: ...


class DirectSolver:
    """Sparse LU (scipy.sparse.linalg.splu, COLAMD ordering); exact up to round-off."""

    name = "direct"

    def __init__(self):
        self._lu = None
        self.info: dict = {}

    def setup(self, A: sp.spmatrix) -> None:
        try:
            self._lu = spla.splu(sp.csc_matrix(A))
        except RuntimeError as exc:  # "Factor is exactly singular"
            raise SolverError(f"direct solver: LU factorisation failed ({exc})") from exc
        self.info = {"nnz_LU": int(self._lu.L.nnz + self._lu.U.nnz)}

    def solve(self, b: np.ndarray) -> np.ndarray:
        x = self._lu.solve(np.asarray(b, dtype=np.float64))
        if not np.all(np.isfinite(x)):
            raise SolverError("direct solver: non-finite solution")
        self.info["iterations"] = 1
        return x


def rigid_body_modes(X: np.ndarray) -> np.ndarray:
    """(3 nnode, 6) near-nullspace of 3D elasticity at nodes X: 3 translations and the
    3 infinitesimal rotations w x (X - Xc) about the centroid (centred for conditioning)."""
    Xc = X - X.mean(axis=0)
    n = X.shape[0]
    B = np.zeros((3 * n, 6))
    B[0::3, 0] = B[1::3, 1] = B[2::3, 2] = 1.0
    x, y, z = Xc[:, 0], Xc[:, 1], Xc[:, 2]
    B[0::3, 3], B[1::3, 3] = -y, x  # about z
    B[0::3, 4], B[2::3, 4] = -z, x  # about y
    B[1::3, 5], B[2::3, 5] = -z, y  # about x
    return B


class _IterativeSolver:
    """Shared Krylov driver: subclasses define ``_build()`` (hierarchy from self.A) and
    ``_refresh()`` (cheap per-matrix update) and set ``self.prec``."""

    name = "iterative"

    def __init__(self, rtol: float = 1e-8, maxiter: int = 2000, rebuild_iterations: int = 200,
                 reuse: bool = True, krylov: str = "auto"):
        if krylov not in KRYLOV:
            raise InputError(f"krylov = {krylov!r}: must be one of {', '.join(KRYLOV)}")
        self.rtol, self.maxiter, self.rebuild_iterations, self.reuse = rtol, maxiter, rebuild_iterations, reuse
        self.krylov = krylov
        self.built = False
        self.A = None
        self.info: dict = {"setups": 0, "solves": 0, "krylov_iterations": 0}

    def setup(self, A: sp.spmatrix) -> None:
        from .krylov import BSROperator

        t0 = time.perf_counter()
        self.A = BSROperator(A)
        self._refresh()
        self._fresh = False
        if not self.built or not self.reuse:
            self._build()
            self.built = True
            self._fresh = True
            self.info["setups"] += 1
        self.info["setup_time"] = time.perf_counter() - t0

    def _run(self, b):
        from .krylov import krylov_solve

        return krylov_solve(self.A, b, self.prec, method=self.krylov, rtol=self.rtol, maxiter=self.maxiter)

    def solve(self, b: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        b = np.asarray(b, dtype=np.float64)
        x, ki = self._run(b)
        its = ki["iterations"]
        rebuilt = False
        if self.reuse and not self._fresh and (not ki["converged"] or its > self.rebuild_iterations):
            ts = time.perf_counter()
            self._build()
            self.info["setups"] += 1
            self.info["setup_time"] = self.info.get("setup_time", 0.0) + time.perf_counter() - ts
            rebuilt = self._fresh = True
            x, ki2 = self._run(b)
            ki2["negative_curvature"] = ki["negative_curvature"] or ki2["negative_curvature"]
            ki2["min_curvature"] = min(ki["min_curvature"], ki2["min_curvature"])
            ki2["direction"] = ki2["direction"] if ki2["direction"] is not None else ki["direction"]
            ki2["iterations"] += its
            ki = ki2
        self.direction = ki.pop("direction")
        self.info.update(ki, rebuilt=rebuilt, solve_time=time.perf_counter() - t0)
        self.info["solves"] += 1
        self.info["krylov_iterations"] += ki["iterations"]
        if not ki["converged"] or not np.all(np.isfinite(x)):
            raise SolverError(f"{self.name}-{ki['method']}: no convergence to rtol {self.rtol:g} in "
                              f"{self.maxiter} iterations (relative residual {ki['residual']:.2e})")
        return x


class AMGSolver(_IterativeSolver):
    """Krylov + pyamg smoothed-aggregation AMG (BSR 3x3, rigid-body modes, symmetric strength theta).

    The hierarchy is built at the first ``setup`` and then reused as preconditioner for new
    matrices (Newton iterations) until a solve needs more than ``rebuild_iterations``
    iterations or fails; then it is rebuilt from the current matrix and the solve repeated.
    """

    name = "amg"

    def __init__(self, X: np.ndarray, rtol: float = 1e-8, maxiter: int = 2000, theta: float = 0.05,
                 max_coarse: int = 500, rebuild_iterations: int = 200, reuse: bool = True, krylov: str = "auto"):
        super().__init__(rtol, maxiter, rebuild_iterations, reuse, krylov)
        self.B = rigid_body_modes(np.asarray(X, dtype=np.float64))
        self.theta, self.max_coarse = theta, max_coarse
        self.ml = None

    def _refresh(self) -> None:
        pass

    def _build(self) -> None:
        import pyamg

        self.ml = pyamg.smoothed_aggregation_solver(
            self.A.A, B=self.B, strength=("symmetric", {"theta": self.theta}), max_coarse=self.max_coarse)
        self.prec = self.ml.aspreconditioner(cycle="V")
        self.info["levels"] = len(self.ml.levels)
        self.info["operator_complexity"] = float(self.ml.operator_complexity())


class PMGSolver(_IterativeSolver):
    """Krylov + p-multigrid Hex20 -> Hex8 (Galerkin) + SA-AMG on the Hex8 level (:class:`.krylov.PMultigrid`).

    Per ``setup`` (every Newton iteration) the Chebyshev smoother is refreshed for the new
    matrix (diagonal blocks, Lanczos lambda_max: ~12 products); the coarse Galerkin operator
    and its SA hierarchy are rebuilt only when the reuse rule asks for it.
    """

    name = "pmg"

    def __init__(self, mesh, node_map=None, rtol: float = 1e-8, maxiter: int = 2000, degree: int = 3,
                 theta: float = 0.05, max_coarse: int = 500, rebuild_iterations: int = 200, reuse: bool = True,
                 krylov: str = "auto", coarse_direct_below: int = 0):
        from .krylov import PMultigrid

        super().__init__(rtol, maxiter, rebuild_iterations, reuse, krylov)
        self.pmg = PMultigrid(mesh, node_map, degree=degree, theta=theta, max_coarse=max_coarse,
                              coarse_direct_below=coarse_direct_below)
        self.prec = self.pmg

    def _refresh(self) -> None:
        self.pmg.update(self.A)

    def _build(self) -> None:
        self.pmg.build_coarse()
        self.info.update(self.pmg.info)


KRYLOV = ("auto", "cg", "minres", "gmres")


SOLVERS = {"direct": DirectSolver, "amg": AMGSolver, "pmg": PMGSolver}


def make_solver(kind: str = "direct", **options) -> LinearSolver:
    if kind not in SOLVERS:
        raise InputError(f"linear solver = {kind!r}: must be one of {', '.join(SOLVERS)}")
    return SOLVERS[kind](**options)
