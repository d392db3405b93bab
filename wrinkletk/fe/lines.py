"""Vertical node lines of a structured box mesh and the banded Cholesky factors of their blocks.

A thin stiff film on a soft substrate couples the error of an iterative solve strongly through
the thickness (the film's bending stiffness, flat elements with aspect ratios up to
``fe.max_aspect``); node-point smoothers cannot remove such anisotropic error, whereas solving
all unknowns of one vertical node line together can (line relaxation for anisotropic
problems: Trottenberg, Oosterlee & Schueller, *Multigrid*, 2001, Sec. 5.1; Brandt 1977).

- :func:`vertical_lines`: the lines of unknown nodes from the mesh lattice, grouped by length:
  all nodes with one in-plane lattice position (I, J), ordered bottom -> top.  For Hex20 the
  corner lines hold the corners and vertical mid-edge nodes (2 nz + 1 nodes), the lines at an
  odd in-plane index the horizontal mid-edge nodes (nz + 1).  With a periodic ``node_map`` an
  image column and its master column are one line of unknowns (the identification is in-plane).
- :class:`LineBlocks`: the block diagonal L of A over the lines (every line block is banded:
  nodes couple only inside an element, bandwidth 3 (max position gap) + 2 DOF), Cholesky-factored
  in band storage by a Numba kernel (factor A_l = C_l C_l^T once per matrix), and
  ``solve(r) = L^-1 r`` by one forward and one backward band substitution per line.

docs/physics.md, 'FE model' (the linear solvers); the measurements behind the choice:
validation/report/fe/fe_line_smoother.md.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .bsr import serial_and_threaded, shift_parts, threaded


def vertical_lines(lattice: np.ndarray, node_map: np.ndarray | None = None) -> list[np.ndarray]:
    """Unknown-node ids of the vertical lines, one (n_lines, n_nodes) array per line length.

    ``lattice`` (nnode, 3) integer lattice indices of the mesh nodes; ``node_map`` (nnode,) mesh
    node -> unknown node (None: the identity).  Lines are ordered bottom -> top; a column whose
    unknowns are already in a line (a periodic image) is dropped."""
    lat = np.asarray(lattice, dtype=np.int64)
    key = lat[:, 1] * (lat[:, 0].max() + 1) + lat[:, 0]
    order = np.lexsort((lat[:, 2], key))
    k_sorted = key[order]
    starts = np.flatnonzero(np.r_[True, k_sorted[1:] != k_sorted[:-1]])
    lengths = np.diff(np.r_[starts, order.size])
    groups = []
    for m in np.unique(lengths)[::-1]:
        nodes = order[starts[lengths == m][:, None] + np.arange(m)[None, :]]
        if node_map is not None:
            nodes = np.asarray(node_map)[nodes]
            _, first = np.unique(nodes[:, 0], return_index=True)
            nodes = nodes[np.sort(first)]
        groups.append(np.ascontiguousarray(nodes, dtype=np.int64))
    return groups


@njit(cache=True)
def _line_bandwidth(indptr, indices, line_of, pos_of):
    """Largest |position difference| of two nodes of one line coupled by a block of A."""
    gap = 0
    for i in range(indptr.shape[0] - 1):
        li = line_of[i]
        if li < 0:
            continue
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            if line_of[j] == li:
                gap = max(gap, abs(pos_of[i] - pos_of[j]))
    return gap


@njit(cache=True)
def _gather_bands(indptr, indices, data, line_of, pos_of, Ab, sigma, m, f):
    """Lower band of every line block: Ab[l, k, d] = A_l[k, k - d] (Ab zeroed on entry), plus
    sigma M_f's when sigma != 0 (M_f the blocks m_p diag(f_i f_j), :class:`.bsr.ScalarBSR`)."""
    w = Ab.shape[2]
    for i in range(indptr.shape[0] - 1):
        li = line_of[i]
        if li < 0:
            continue
        pi = pos_of[i]
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            if line_of[j] != li or pos_of[j] > pi:
                continue
            pj = pos_of[j]
            for a in range(3):
                k = 3 * pi + a
                for c in range(3):
                    col = 3 * pj + c
                    if col <= k and k - col < w:
                        Ab[li, k, k - col] = data[p, a, c]
                        if sigma != 0.0 and c == a:
                            Ab[li, k, k - col] += sigma * m[p] * f[3 * i + a] * f[3 * j + a]


def _band_cholesky_kernel(Ab, bad):
    """In place C C^T of every line block in lower band storage.  A non-positive pivot (the block
    not SPD) is replaced by its absolute value plus a tiny number and counted in ``bad[l]``."""
    nl, n, w = Ab.shape
    bw = w - 1
    for l in prange(nl):
        L = Ab[l]
        for j in range(n):
            s = L[j, 0]
            for k in range(max(0, j - bw), j):
                s -= L[j, j - k] * L[j, j - k]
            if s <= 0.0:
                bad[l] += 1
                s = abs(s) + 1e-300
            d = np.sqrt(s)
            L[j, 0] = d
            for i in range(j + 1, min(n, j + bw + 1)):
                t = L[i, i - j]
                for k in range(max(0, i - bw), j):
                    t -= L[i, i - k] * L[j, j - k]
                L[i, i - j] = t / d


@njit(cache=True)
def band_solve(L, v):
    """v <- (C C^T)^-1 v in place, C one line's Cholesky factor in lower band storage (L[i, d] = C[i, i - d]):
    forward and backward band substitution."""
    n, w = L.shape
    bw = w - 1
    for i in range(n):
        s = v[i]
        for k in range(max(0, i - bw), i):
            s -= L[i, i - k] * v[k]
        v[i] = s / L[i, 0]
    for i in range(n - 1, -1, -1):
        s = v[i]
        for k in range(i + 1, min(n, i + bw + 1)):
            s -= L[k, k - i] * v[k]
        v[i] = s / L[i, 0]


def _line_solve_kernel(Lb, dofs, r, y):
    """y[dofs_l] = (C_l C_l^T)^-1 r[dofs_l] for every line l (:func:`band_solve`)."""
    nl, n = dofs.shape
    for l in prange(nl):
        v = np.empty(n)
        for k in range(n):
            v[k] = r[dofs[l, k]]
        band_solve(Lb[l], v)
        for k in range(n):
            y[dofs[l, k]] = v[k]


_band_cholesky, _band_cholesky_par = serial_and_threaded(_band_cholesky_kernel)
_line_solve, _line_solve_par = serial_and_threaded(_line_solve_kernel)


class LineStructure:
    """What the line blocks of one mesh need, computed once: for every group of lines of one
    length the node ids, the DOF ids (n_lines, 3 m), the line and position of every unknown node,
    and the half bandwidth (found from the first matrix's pattern)."""

    def __init__(self, lattice: np.ndarray, node_map: np.ndarray | None = None):
        self.groups = []
        n_node = int(np.max(node_map)) + 1 if node_map is not None else lattice.shape[0]
        for nodes in vertical_lines(lattice, node_map):
            nl, m = nodes.shape
            line_of = -np.ones(n_node, np.int64)
            pos_of = np.zeros(n_node, np.int64)
            line_of[nodes.ravel()] = np.repeat(np.arange(nl), m)
            pos_of[nodes.ravel()] = np.tile(np.arange(m), nl)
            dofs = np.ascontiguousarray((3 * nodes[:, :, None] + np.arange(3)).reshape(nl, 3 * m))
            self.groups.append({"line_of": line_of, "pos_of": pos_of, "dofs": dofs, "width": None})
        self.n_node = n_node

    def covers(self, n_dof: int) -> bool:
        """Whether the lines partition the unknowns of an n_dof matrix."""
        return 3 * self.n_node == n_dof and sum(g["dofs"].size for g in self.groups) == n_dof


class LineBlocks:
    """L^-1 for the block diagonal L of A over the vertical lines (:class:`LineStructure`).

    ``bad``: number of non-positive Cholesky pivots (0 for an SPD A, whose principal blocks are
    SPD); ``nbytes``: memory of the factors and index arrays.
    """

    def __init__(self, A, structure: LineStructure):
        """``A``: a BSROperator, or a :class:`.bsr.ShiftedView` A + sigma M_f (its line blocks are
        those of A plus sigma those of M_f)."""
        if not structure.covers(A.shape[0]):
            raise ValueError(f"line structure of {3 * structure.n_node} DOF does not match a matrix of {A.shape[0]}")
        parallel = threaded(A.shape[0])
        self._solve = _line_solve_par if parallel else _line_solve
        chol = _band_cholesky_par if parallel else _band_cholesky
        self.factors = []
        self.bad = 0
        base, sigma, Mf = shift_parts(A)
        m, f = np.zeros(0), np.zeros(0)  # unread when sigma = 0
        if sigma != 0.0:
            m, f = Mf.m, (Mf.f if Mf.f is not None else np.ones(A.shape[0]))
        for g in structure.groups:
            if g["width"] is None:
                g["width"] = 3 * int(_line_bandwidth(A.indptr, A.indices, g["line_of"], g["pos_of"])) + 3
            nl, n = g["dofs"].shape
            Ab = np.zeros((nl, n, g["width"]))
            _gather_bands(base.indptr, base.indices, base.data, g["line_of"], g["pos_of"], Ab, sigma, m, f)
            bad = np.zeros(nl, np.int64)
            chol(Ab, bad)
            self.bad += int(bad.sum())
            self.factors.append((Ab, g["dofs"]))
        self.nbytes = int(sum(Ab.nbytes + d.nbytes for Ab, d in self.factors))

    def solve(self, r: np.ndarray) -> np.ndarray:
        y = np.empty_like(r)
        r = np.ascontiguousarray(r, dtype=np.float64)
        for Ab, dofs in self.factors:
            self._solve(Ab, dofs, r, y)
        return y
