"""Linear solvers behind one small interface, so that another backend (PETSc) can be added.

A solver has ``setup(A)`` (A: scipy sparse, usually the BSR(3) tangent with the Dirichlet
rows/columns already set to the identity) and ``solve(b) -> x``; ``info`` holds the last
solve's diagnostics (iterations, residual).  Implemented: :class:`DirectSolver`
(SuperLU through scipy, for small problems and tests).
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


SOLVERS = {"direct": DirectSolver}


def make_solver(kind: str = "direct", **options) -> LinearSolver:
    if kind not in SOLVERS:
        raise InputError(f"linear solver = {kind!r}: must be one of {', '.join(SOLVERS)}")
    return SOLVERS[kind](**options)
