"""Block-sparse (BSR, 3x3 nodal blocks) operators and helpers shared by the linear solvers.

Everything here works on the assembler's BSR(3) pattern (``indptr``, ``indices``, ``data``
(nnzb, 3, 3)) with the Dirichlet rows/columns set to the identity (:mod:`.bcs`), so the operator
maps the free subspace to itself and is the identity on the constraints.

- :class:`BSROperator`: y = A x, a Numba kernel over block rows (``prange`` for large matrices;
  scipy's BSR product is single-threaded), and the 3x3 block diagonal.
- :func:`add_scaled`: data += a other in place (the shift K + s M* on the shared pattern).
- :func:`dirichlet_mask`: the constrained DOFs, read from the identity rows of the blocks.
- :func:`free_metric_blocks`: the metric M_f of the shifted operators A + sigma M_f
  (docs/architecture.md, 'Extension points': linear solvers).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numba import njit, prange

PARALLEL_MATVEC_DOF = 2_000_000  # threads pay off only on large matrices (and hurt on an oversubscribed machine)


def _bsr_matvec_kernel(indptr, indices, data, x, y):
    """y = A x on BSR(3) arrays, one block row per (p)range iteration."""
    nb = indptr.shape[0] - 1
    for i in prange(nb):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            j = 3 * indices[p]
            x0, x1, x2 = x[j], x[j + 1], x[j + 2]
            b = data[p]
            s0 += b[0, 0] * x0 + b[0, 1] * x1 + b[0, 2] * x2
            s1 += b[1, 0] * x0 + b[1, 1] * x1 + b[1, 2] * x2
            s2 += b[2, 0] * x0 + b[2, 1] * x1 + b[2, 2] * x2
        y[3 * i] = s0
        y[3 * i + 1] = s1
        y[3 * i + 2] = s2


_bsr_matvec = njit(cache=True)(_bsr_matvec_kernel)  # prange = range without parallel=True
_bsr_matvec_par = njit(parallel=True)(_bsr_matvec_kernel)


@njit(cache=True)
def _add_scaled_kernel(y, a, x):
    for i in range(y.shape[0]):
        y[i] += a * x[i]


def add_scaled(data: np.ndarray, a: float, other: np.ndarray) -> None:
    """data += a * other in place, without the temporary ``a * other`` (the BSR values of the
    tangent and of M*: ~80 MB each on a 56k-DOF box, whose temporary costs a page fault per page at
    every Newton iteration).  Both arrays C-contiguous float64 of the same shape."""
    if data.shape != other.shape or not (data.flags.c_contiguous and other.flags.c_contiguous):
        raise ValueError("add_scaled: two C-contiguous arrays of the same shape")
    _add_scaled_kernel(data.reshape(-1), float(a), other.reshape(-1))


class BSROperator:
    """y = A x for a BSR(3) matrix (shares the arrays); counts the products in ``n_matvec``."""

    def __init__(self, A: sp.spmatrix):
        if not (sp.issparse(A) and A.format == "bsr" and A.blocksize == (3, 3)):
            A = sp.bsr_matrix(A, blocksize=(3, 3))
        A.sort_indices()
        self.A = A
        self.indptr = A.indptr.astype(np.int64) if A.indptr.dtype != np.int32 else A.indptr
        self.indices = A.indices
        self.data = np.ascontiguousarray(A.data)
        self.shape = A.shape
        self.n_matvec = 0
        self.parallel = self.shape[0] >= PARALLEL_MATVEC_DOF

    def matvec(self, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        y = np.empty(self.shape[0]) if out is None else out
        kern = _bsr_matvec_par if self.parallel else _bsr_matvec
        kern(self.indptr, self.indices, self.data, np.ascontiguousarray(x, dtype=np.float64), y)
        self.n_matvec += 1
        return y

    __matmul__ = matvec

    def block_diagonal(self) -> np.ndarray:
        """(nb, 3, 3) diagonal blocks."""
        nb = self.shape[0] // 3
        rows = np.repeat(np.arange(nb), np.diff(self.indptr))
        pos = np.flatnonzero(self.indices == rows)
        D = np.zeros((nb, 3, 3))
        D[rows[pos]] = self.data[pos]
        return D


@njit(cache=True)
def _bsr_diag_and_abs_row_sums(indptr, indices, data):
    """Per scalar row of a BSR(3) matrix: the diagonal entry and the sum of |a_ij| (no copy of A)."""
    nb = indptr.shape[0] - 1
    diag = np.zeros(3 * nb)
    absrow = np.zeros(3 * nb)
    for i in range(nb):
        for p in range(indptr[i], indptr[i + 1]):
            b = data[p]
            for r in range(3):
                absrow[3 * i + r] += abs(b[r, 0]) + abs(b[r, 1]) + abs(b[r, 2])
            if indices[p] == i:
                for r in range(3):
                    diag[3 * i + r] += b[r, r]
    return diag, absrow


def dirichlet_mask(A: BSROperator, tol: float = 0.0) -> np.ndarray:
    """DOFs whose row is the identity row (diag 1, no off-diagonal entry): the constraints.

    Read from the BSR blocks directly (no CSR copy of A and of its absolute values)."""
    diag, absrow = _bsr_diag_and_abs_row_sums(A.indptr, A.indices, A.data)
    return (diag == 1.0) & (np.abs(absrow - 1.0) <= tol)


def free_metric_blocks(indptr, indices, data, free: np.ndarray) -> np.ndarray:
    """Block values of M_f, the metric M with the rows and columns of the constrained DOFs zeroed
    (``free``: mask of the DOFs), on the block pattern (indptr, indices): ``data`` (nnzb, 3, 3) is
    multiplied in place and returned; ``data`` None: M = the identity (on the block diagonal).  The
    metric of the shifted operators A + sigma M_f (:mod:`.linsolve`, :mod:`.petsc_solver`)."""
    nb = len(indptr) - 1
    rows = np.repeat(np.arange(nb), np.diff(indptr))
    if data is None:
        data = np.zeros((len(indices), 3, 3))
        data[np.flatnonzero(indices == rows)] = np.eye(3)
    fr = np.asarray(free).reshape(-1, 3).astype(np.float64)
    data *= fr[rows][:, :, None]  # in place: no (nnzb, 3, 3) temporaries
    del rows
    data *= fr[indices][:, None, :]
    return data
