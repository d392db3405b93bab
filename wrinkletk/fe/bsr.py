"""Block-sparse (BSR, 3x3 nodal blocks) operators and helpers shared by the linear solvers.

Everything here works on the assembler's BSR(3) pattern (``indptr``, ``indices``, ``data``
(nnzb, 3, 3)) with the Dirichlet rows/columns set to the identity (:mod:`.bcs`), so the operator
maps the free subspace to itself and is the identity on the constraints.

- :class:`BSROperator`: y = A x, a Numba kernel over block rows (``prange`` for large matrices;
  scipy's BSR product is single-threaded), and the 3x3 block diagonal.
- :class:`ScalarBSR`: a matrix whose 3x3 blocks are m_p I3 (the unit-density mass M*, and the
  metric M_f of the shifted operators): 8 bytes a block instead of 72; y = M x by a Numba kernel,
  optionally restricted to the free DOFs (M_f = D_f M D_f, D_f the 0/1 diagonal of the free DOFs).
- :func:`add_scaled`: data += a other in place (the shift K + s M* on the shared pattern; ``other``
  full blocks or the scalar blocks of a :class:`ScalarBSR`).
- :func:`dirichlet_mask`: the constrained DOFs, read from the identity rows of the blocks.
- :func:`free_metric_blocks`: the metric M_f of the shifted operators A + sigma M_f
  (docs/architecture.md, 'Extension points': linear solvers).
"""

from __future__ import annotations

import types

import numba
import numpy as np
import scipy.sparse as sp
from numba import njit, prange

PARALLEL_MATVEC_DOF = 10_000  # the measured crossover (validation/report/fe/fe_parallel_kernels_small.md)


def threaded(n_dof: int) -> bool:
    """Whether the kernels of an operator with ``n_dof`` unknowns run on Numba's threads: from
    ``PARALLEL_MATVEC_DOF`` up (on an idle 2-core machine 2 threads are 1.6-2.3x faster from
    7k to 459k unknowns; on an oversubscribed one 0.84-1.1x) and when more than one thread is
    allowed (``NUMBA_NUM_THREADS`` / ``numba.set_num_threads``; 1 gives the serial kernels).
    Serial and threaded kernels give the same bits: every output row is summed by one thread."""
    return n_dof >= PARALLEL_MATVEC_DOF and numba.get_num_threads() > 1


def serial_and_threaded(kernel):
    """(serial, threaded) compiled versions of one ``prange`` kernel, both cached on disk.  The
    threaded one compiles a copy of the function under the name ``<name>_par``: Numba's cache key
    (signature, machine, bytecode) does not hold the ``parallel`` flag, so two versions of one
    function would share, and overwrite, one cache entry."""
    twin = types.FunctionType(kernel.__code__, kernel.__globals__, kernel.__name__ + "_par",
                              kernel.__defaults__, kernel.__closure__)
    twin.__qualname__ = kernel.__qualname__ + "_par"
    return njit(cache=True)(kernel), njit(cache=True, parallel=True)(twin)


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


_bsr_matvec, _bsr_matvec_par = serial_and_threaded(_bsr_matvec_kernel)  # prange = range when serial


@njit(cache=True)
def _add_scaled_kernel(y, a, x):
    for i in range(y.shape[0]):
        y[i] += a * x[i]


@njit(cache=True)
def _add_identity_kernel(data, a, m):
    for p in range(data.shape[0]):
        for c in range(3):
            data[p, c, c] += a * m[p]


@njit(cache=True)
def _add_masked_identity_kernel(data, a, indptr, indices, m, f):
    for i in range(indptr.shape[0] - 1):
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            for c in range(3):
                data[p, c, c] += a * m[p] * f[3 * i + c] * f[3 * j + c]


def add_scaled(data: np.ndarray, a: float, other: np.ndarray) -> None:
    """data += a * other in place, without the temporary ``a * other`` (the BSR values of the
    tangent and of M*: ~80 MB each on a 56k-DOF box, whose temporary costs a page fault per page at
    every Newton iteration).  ``other``: blocks of the shape of ``data``, or (nnzb,) scalar blocks
    (``other[p] I3``, :class:`ScalarBSR`); C-contiguous float64."""
    if not (data.flags.c_contiguous and other.flags.c_contiguous):
        raise ValueError("add_scaled: C-contiguous arrays")
    if other.ndim == 1 and data.ndim == 3 and other.shape[0] == data.shape[0]:
        _add_identity_kernel(data, float(a), other)
    elif data.shape == other.shape:
        _add_scaled_kernel(data.reshape(-1), float(a), other.reshape(-1))
    else:
        raise ValueError(f"add_scaled: shapes {data.shape} and {other.shape}: must be the same shape, or (nnzb, 3, 3) and (nnzb,)")


def _scalar_matvec_kernel(indptr, indices, m, x, y):
    """y = M x for the blocks m_p I3 of a BSR(3) pattern."""
    nb = indptr.shape[0] - 1
    for i in prange(nb):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            j = 3 * indices[p]
            mp = m[p]
            s0 += mp * x[j]
            s1 += mp * x[j + 1]
            s2 += mp * x[j + 2]
        y[3 * i] = s0
        y[3 * i + 1] = s1
        y[3 * i + 2] = s2


_scalar_matvec, _scalar_matvec_par = serial_and_threaded(_scalar_matvec_kernel)


class ScalarBSR:
    """M with the 3x3 blocks m_p I3 on a BSR(3) pattern (``indptr``, ``indices``), e.g. the
    unit-density mass M*_aibk = delta_ik m_ab; ``free`` (mask of the DOFs, or None): the metric
    M_f = D_f M D_f of the shifted operators (rows and columns of the constrained DOFs zeroed,
    applied as f * (M (f * x)): still diagonal blocks, m_p diag(f_i f_j)).  Shares ``m``."""

    def __init__(self, indptr, indices, m: np.ndarray, shape: tuple, free: np.ndarray | None = None):
        self.indptr = np.asarray(indptr)
        self.indices = np.asarray(indices)
        self.m = np.ascontiguousarray(m, dtype=np.float64)
        if self.m.shape != (self.indices.shape[0],):
            raise ValueError(f"ScalarBSR: {self.m.shape} values for {self.indices.shape[0]} blocks")
        self.shape = tuple(shape)
        self.f = None if free is None else np.asarray(free, dtype=np.float64)
        self.parallel = threaded(self.shape[0])

    @classmethod
    def identity(cls, indptr, indices, shape) -> "ScalarBSR":
        """The identity on a BSR(3) pattern (m = 1 on the diagonal blocks)."""
        rows = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))
        return cls(indptr, indices, (np.asarray(indices) == rows).astype(np.float64), shape)

    def masked(self, free: np.ndarray) -> "ScalarBSR":
        """M_f = D_f M D_f (the same values m, no copy)."""
        return ScalarBSR(self.indptr, self.indices, self.m, self.shape, free)

    def matvec(self, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        x = np.ascontiguousarray(x, dtype=np.float64)
        if self.f is not None:
            x = x * self.f
        y = np.empty(self.shape[0]) if out is None else out
        (_scalar_matvec_par if self.parallel else _scalar_matvec)(self.indptr, self.indices, self.m, x, y)
        if self.f is not None:
            y *= self.f
        return y

    __matmul__ = matvec

    def add_to(self, data: np.ndarray, a: float) -> None:
        """data += a M (or a M_f) in place, ``data`` the (nnzb, 3, 3) blocks of the same pattern."""
        if data.shape != (self.m.shape[0], 3, 3) or not data.flags.c_contiguous:
            raise ValueError(f"ScalarBSR.add_to: C-contiguous ({self.m.shape[0]}, 3, 3) blocks, got {data.shape}")
        if self.f is None:
            _add_identity_kernel(data, float(a), self.m)
        else:
            _add_masked_identity_kernel(data, float(a), self.indptr, self.indices, self.m, self.f)

    def diagonal(self) -> np.ndarray:
        rows = np.repeat(np.arange(self.shape[0] // 3), np.diff(self.indptr))
        d = np.zeros(self.shape[0])
        pos = np.flatnonzero(self.indices == rows)
        d.reshape(-1, 3)[rows[pos]] = self.m[pos, None]
        return d if self.f is None else d * self.f * self.f

    def blocks(self) -> np.ndarray:
        """The (nnzb, 3, 3) block values (a new array, 9x the memory of ``m``)."""
        data = np.zeros((self.m.shape[0], 3, 3))
        self.add_to(data, 1.0)
        return data

    def tobsr(self) -> sp.bsr_matrix:
        return sp.bsr_matrix((self.blocks(), self.indices, self.indptr), shape=self.shape)

    def toarray(self) -> np.ndarray:
        return self.tobsr().toarray()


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
        self.parallel = threaded(self.shape[0])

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

    Read from the BSR blocks directly (no CSR copy of A and of its absolute values); of a
    :class:`ShiftedView`, those of its base (M_f vanishes on the constrained rows and columns)."""
    A = shift_parts(A)[0]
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



class ShiftedView:
    """B = A + sigma M_f without a second copy of A's blocks: ``base`` the BSROperator of A,
    ``metric`` M_f a :class:`ScalarBSR`; y = A x + sigma M_f x, the block diagonal and
    :meth:`assembled` (a new BSR, for consumers that need B's values, e.g. pyamg).  Builders that
    read a matrix's values (line blocks, Galerkin products) take the parts from :func:`shift_parts`
    (docs/architecture.md, 'Extension points': linear solvers)."""

    def __init__(self, base: BSROperator, sigma: float, metric: ScalarBSR):
        self.base, self.sigma, self.metric = base, float(sigma), metric
        self.shape, self.indptr, self.indices, self.parallel = base.shape, base.indptr, base.indices, base.parallel

    def matvec(self, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        y = self.base.matvec(x, out)
        y += self.sigma * (self.metric @ x)
        return y

    __matmul__ = matvec

    def diagonal(self) -> np.ndarray:
        return self.base.A.diagonal() + self.sigma * self.metric.diagonal()

    def block_diagonal(self) -> np.ndarray:
        D = self.base.block_diagonal()
        D += self.sigma * self.metric.diagonal().reshape(-1, 3)[:, :, None] * np.eye(3)
        return D

    def assembled(self) -> sp.bsr_matrix:
        """B as a new scipy BSR (72 bytes a block more)."""
        data = np.array(self.base.data, dtype=np.float64)
        self.metric.add_to(data, self.sigma)
        return sp.bsr_matrix((data, self.indices, self.indptr), shape=self.shape)


def shift_parts(A) -> tuple:
    """(BSROperator of A, sigma, M_f) of a :class:`ShiftedView`; (A, 0.0, None) of a plain operator."""
    if isinstance(A, ShiftedView):
        return A.base, A.sigma, A.metric
    return A, 0.0, None
