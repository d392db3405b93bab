"""The p-multigrid's Galerkin coarse operator in one fused pass over the fine tangent's blocks.

The coarse operator of :class:`.multigrid.PMultigrid` is

    A_c = P^T (A + sigma M_f) P,        P = kron(P_s, I3) without the (free fine, constrained coarse) entries,   (1)

P_s the node-level interpolation of the Hex20 nodes from the Hex8 corners (``Element.coarse_prolongation``),
M_f = D_f (M (x) I3) D_f the masked metric of a shifted operator (:class:`.bsr.ShiftedView`).  Every block
of P is diagonal, P_aI = diag(w_aI), w_aI[c] = P_s[a, I] if the fine DOF (a, c) is constrained or the coarse
DOF (I, c) is free, else 0 (:func:`.krylov.dof_prolongation`).  So, for the coarse block row I,

    (A_c)_IJ[c, d] = sum_{a in col I of P_s} sum_{b in row a of A} sum_{J in row b of P_s}
                     w_aI[c] (A_ab[c, d] + delta_cd sigma m_ab f_ac f_bc) w_bJ[d].                       (2)

:class:`GalerkinProduct` finds the block pattern of A_c once per mesh (a serial symbolic pass) and then
evaluates (2) row by row, one coarse block row per ``prange`` iteration (every output block is summed by
one thread: the serial and threaded kernels give the same bits).  No product A P or R (A P) is formed:
the general sparse product (scipy's ``bsr_matmat``) held ~60 B per fine block in temporaries and ran on
one thread.  The triple product's round-off asymmetry is removed in place, A_c <- (A_c + A_c^T) / 2.
The method is the "row-wise RAP" of AMG set-ups (e.g. hypre's BoomerAMGBuildCoarseOperator), written for
the diagonal blocks of P.  docs/physics.md, 'FE model' (the p-multigrid); measured in
validation/report/fe/fe_at_scale.md, section 16.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numba import njit, prange

from .bsr import serial_and_threaded, threaded


@njit(cache=True)
def _row_columns(i, mark, r_indptr, r_indices, a_indptr, a_indices, p_indptr, p_indices, out, q):
    """Write the distinct block columns of row i of R A P into out[q:] (order of discovery); their count.
    ``mark[j] == i`` marks a column seen in this row."""
    n = 0
    for t in range(r_indptr[i], r_indptr[i + 1]):
        a = r_indices[t]
        for k in range(a_indptr[a], a_indptr[a + 1]):
            b = a_indices[k]
            for s in range(p_indptr[b], p_indptr[b + 1]):
                j = p_indices[s]
                if mark[j] != i:
                    mark[j] = i
                    out[q + n] = j
                    n += 1
    return n


@njit(cache=True)
def _pattern(nc, r_indptr, r_indices, a_indptr, a_indices, p_indptr, p_indices):
    """Block pattern (indptr, sorted indices) of R A P from the patterns of R = P^T, A and P: one pass to
    count the columns of each row, one to write them."""
    mark = np.full(nc, -1, np.int64)
    scratch = np.empty(nc, np.int32)
    indptr = np.zeros(nc + 1, np.int64)
    for i in range(nc):
        indptr[i + 1] = indptr[i] + _row_columns(i, mark, r_indptr, r_indices, a_indptr, a_indices, p_indptr,
                                                 p_indices, scratch, 0)
    indices = np.empty(indptr[nc], np.int32)
    mark[:] = -1
    for i in range(nc):
        _row_columns(i, mark, r_indptr, r_indices, a_indptr, a_indices, p_indptr, p_indices, indices, indptr[i])
        indices[indptr[i]:indptr[i + 1]] = np.sort(indices[indptr[i]:indptr[i + 1]])
    return indptr, indices


@njit(cache=True, inline="always")
def _find(indices, lo, hi, j):
    """Position of j in the sorted indices[lo:hi] (binary search; j is there)."""
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if indices[mid] <= j:
            lo = mid
        else:
            hi = mid
    return lo


def _rap_kernel(c_indptr, c_indices, r_indptr, r_indices, r_w, a_indptr, a_indices, a_data, p_indptr, p_indices,
                p_w, sigma, m, f, out):
    """(2) into ``out`` (nnzb_c, 3, 3): one coarse block row per (p)range iteration; ``sigma`` 0 skips M_f."""
    nc = c_indptr.shape[0] - 1
    for i in prange(nc):
        lo, hi = c_indptr[i], c_indptr[i + 1]
        for q in range(lo, hi):
            for c in range(3):
                for d in range(3):
                    out[q, c, d] = 0.0
        blk = np.empty((3, 3))
        for t in range(r_indptr[i], r_indptr[i + 1]):
            a = r_indices[t]
            for k in range(a_indptr[a], a_indptr[a + 1]):
                b = a_indices[k]
                for c in range(3):
                    for d in range(3):
                        blk[c, d] = r_w[t, c] * a_data[k, c, d]
                if sigma != 0.0:
                    for c in range(3):
                        blk[c, c] += r_w[t, c] * sigma * m[k] * f[3 * a + c] * f[3 * b + c]
                for s in range(p_indptr[b], p_indptr[b + 1]):
                    q = _find(c_indices, lo, hi, p_indices[s])
                    for c in range(3):
                        for d in range(3):
                            out[q, c, d] += blk[c, d] * p_w[s, d]


def _symmetrize_kernel(indptr, indices, data):
    """data <- (A + A^T) / 2 in place on a structurally symmetric BSR(3) pattern: the pair (i, j), (j, i)
    with i < j is written by row i only."""
    nb = indptr.shape[0] - 1
    for i in prange(nb):
        for q in range(indptr[i], indptr[i + 1]):
            j = indices[q]
            if j < i:
                continue
            qt = _find(indices, indptr[j], indptr[j + 1], i)
            for c in range(3):
                for d in range(3):
                    if j == i and d <= c:
                        continue
                    v = 0.5 * (data[q, c, d] + data[qt, d, c])
                    data[q, c, d] = v
                    data[qt, d, c] = v


_rap, _rap_par = serial_and_threaded(_rap_kernel)
_symmetrize, _symmetrize_par = serial_and_threaded(_symmetrize_kernel)


class GalerkinProduct:
    """A_c = P^T (A + sigma M_f) P, (1)-(2), for one mesh, its constraints and the tangent's block pattern.

    ``P_s`` (fine nodes x coarse nodes, CSR) the node-level interpolation, ``fine_fixed`` the mask of the
    constrained fine DOFs, ``corner_nodes`` the fine node of each coarse node, ``indptr`` / ``indices`` the
    tangent's BSR(3) pattern (the pattern of A_c is found from them here, once).  :meth:`__call__` gives a
    scipy BSR(3) matrix with sorted indices and new values."""

    def __init__(self, P_s: sp.csr_matrix, fine_fixed: np.ndarray, corner_nodes: np.ndarray, indptr, indices):
        P_s = sp.csr_matrix(P_s)
        P_s.sort_indices()
        ff = np.asarray(fine_fixed, bool).reshape(-1, 3)
        cfix = ff[corner_nodes]  # a coarse DOF is constrained iff its corner's fine DOF is
        rows = np.repeat(np.arange(P_s.shape[0]), np.diff(P_s.indptr))
        # (nnz, 3): the weight of each component, 0 on the (free fine, constrained coarse) entries
        w = P_s.data[:, None] * (ff[rows] | ~cfix[P_s.indices]).astype(np.float64)
        self.p_indptr, self.p_indices, self.p_w = P_s.indptr.astype(np.int64), P_s.indices.astype(np.int64), w
        tagged = sp.csr_matrix((np.arange(P_s.nnz, dtype=np.float64) + 1.0, P_s.indices, P_s.indptr), shape=P_s.shape)
        R = tagged.T.tocsr()
        R.sort_indices()
        order = np.rint(R.data).astype(np.int64) - 1  # the entry of P_s behind each entry of R = P_s^T
        self.r_indptr, self.r_indices, self.r_w = R.indptr.astype(np.int64), R.indices.astype(np.int64), w[order]
        self.indptr, self.indices = np.asarray(indptr), np.asarray(indices)
        self.nc = P_s.shape[1]
        self.c_indptr, self.c_indices = _pattern(self.nc, self.r_indptr, self.r_indices, self.indptr, self.indices,
                                                 self.p_indptr, self.p_indices)
        self.parallel = threaded(3 * self.nc)

    @property
    def nnzb(self) -> int:
        """Blocks of A_c."""
        return int(self.c_indptr[-1])

    def __call__(self, data: np.ndarray, sigma: float = 0.0, metric=None) -> sp.bsr_matrix:
        """A_c from the tangent's blocks ``data`` (nnzb, 3, 3) and, if ``sigma`` != 0, the metric M_f
        (a :class:`.bsr.ScalarBSR` on the same pattern)."""
        sigma = float(sigma)
        if sigma != 0.0:
            if metric is None or metric.indices.shape != self.indices.shape or not (
                    metric.indices is self.indices or np.array_equal(metric.indices, self.indices)):
                raise ValueError("GalerkinProduct: the metric M_f must be on the tangent's block pattern")
            m = metric.m
            f = np.ones(3 * len(self.indptr) - 3) if metric.f is None else np.asarray(metric.f, np.float64)
        else:
            m, f = np.zeros(1), np.zeros(1)
        out = np.empty((self.nnzb, 3, 3))
        rap, sym = (_rap_par, _symmetrize_par) if self.parallel else (_rap, _symmetrize)
        rap(self.c_indptr, self.c_indices, self.r_indptr, self.r_indices, self.r_w, self.indptr, self.indices,
            np.ascontiguousarray(data), self.p_indptr, self.p_indices, self.p_w, sigma, m, f, out)
        sym(self.c_indptr, self.c_indices, out)
        n = 3 * self.nc
        # the pattern is copied (4 B a block): consumers may edit a matrix's index arrays in place
        return sp.bsr_matrix((out, self.c_indices.copy(), self.c_indptr.copy()), shape=(n, n), copy=False)
