"""Linear solvers behind one small interface, so that another backend (PETSc) can be added.

A solver has ``setup(A)`` (A: scipy sparse, usually the BSR(3) tangent with the Dirichlet
rows/columns already set to the identity) and ``solve(b) -> x``; ``info`` holds the last
solve's diagnostics (iterations, residual).  Implemented: :class:`DirectSolver`
(SuperLU through scipy, for small problems and tests) and :class:`AMGSolver` (CG
preconditioned by pyamg smoothed aggregation with the six rigid-body modes as
near-nullspace, BSR 3x3 blocks; Vanek, Mandel & Brezina, Computing 56 (1996) 179).
"""

from __future__ import annotations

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


class AMGSolver:
    """CG + pyamg smoothed-aggregation AMG (BSR 3x3, rigid-body modes, symmetric strength theta).

    The hierarchy is built at the first ``setup`` and then reused as preconditioner for new
    matrices (Newton iterations) until a solve needs more than ``rebuild_iterations``
    iterations or fails; then it is rebuilt from the current matrix and the solve repeated.
    """

    name = "amg"

    def __init__(self, X: np.ndarray, rtol: float = 1e-8, maxiter: int = 2000, theta: float = 0.05,
                 max_coarse: int = 500, rebuild_iterations: int = 200, reuse: bool = True):
        self.B = rigid_body_modes(np.asarray(X, dtype=np.float64))
        self.rtol, self.maxiter, self.theta = rtol, maxiter, theta
        self.max_coarse, self.rebuild_iterations, self.reuse = max_coarse, rebuild_iterations, reuse
        self.ml = None
        self.A = None
        self.info: dict = {"setups": 0}

    def _build(self) -> None:
        import pyamg

        self.ml = pyamg.smoothed_aggregation_solver(
            self.A, B=self.B, strength=("symmetric", {"theta": self.theta}), max_coarse=self.max_coarse)
        self.info["setups"] += 1
        self.info["levels"] = len(self.ml.levels)
        self.info["operator_complexity"] = float(self.ml.operator_complexity())

    def setup(self, A: sp.spmatrix) -> None:
        self.A = A.tobsr(blocksize=(3, 3)) if not (sp.issparse(A) and A.format == "bsr"
                                                   and A.blocksize == (3, 3)) else A
        if self.ml is None or not self.reuse:
            self._build()

    def _cg(self, b):
        import pyamg.krylov

        res: list = []
        x, flag = pyamg.krylov.cg(self.A, b, M=self.ml.aspreconditioner(cycle="V"), tol=self.rtol,
                                  maxiter=self.maxiter, residuals=res)
        return x, flag, res

    def solve(self, b: np.ndarray) -> np.ndarray:
        b = np.asarray(b, dtype=np.float64)
        x, flag, res = self._cg(b)
        its = len(res) - 1
        if flag != 0 or its > self.rebuild_iterations:
            self._build()
            x, flag, res = self._cg(b)
            its = len(res) - 1
        self.info.update(iterations=its, residual=float(res[-1] / res[0]) if res and res[0] else 0.0)
        if flag != 0 or not np.all(np.isfinite(x)):
            raise SolverError(f"AMG-CG: no convergence to rtol {self.rtol:g} in {self.maxiter} iterations "
                              f"(relative residual {self.info['residual']:.2e})")
        return x


SOLVERS = {"direct": DirectSolver, "amg": AMGSolver}


def make_solver(kind: str = "direct", **options) -> LinearSolver:
    if kind not in SOLVERS:
        raise InputError(f"linear solver = {kind!r}: must be one of {', '.join(SOLVERS)}")
    return SOLVERS[kind](**options)
