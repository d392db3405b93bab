"""Parallel Numba assembly of energy, residual and tangent into a fixed BSR(3) pattern.

Global problem (total Lagrangian, nodal displacements u (nnode, 3)):

    E(u) = sum_e E_e(u_e),   R = dE/du = sum_e R_e,   K = dR/du = sum_e K_e

with the element terms of :mod:`wrinkletk.fe.elements.kernels` and per-element moduli
(mu_e, K_e, g_e) from :func:`wrinkletk.material.layer_constants` (film: expansion
g = (1 + eps_p)^3; substrate: g = 1).

Data structures, built once per mesh (:class:`Assembler`):

- the node graph as a block-CSR pattern (``indptr``, ``indices``, int32, sorted rows):
  block (A, B) exists iff nodes A and B share an element; the tangent values live in
  ``data`` (nnzb, 3, 3), so ``scipy.sparse.bsr_matrix((data, indices, indptr))`` shares them;
- the scatter map ``scat[e, a, b]`` (int32) = position in ``data`` of the block of the
  element's local nodes (a, b);
- optionally a node map (mesh node -> unknown node), so that nodes can share their
  unknowns (periodic images, :func:`wrinkletk.fe.bcs.periodic_node_map`): elements gather
  coordinates through ``conn`` and displacements/scatter through ``dconn = node_map[conn]``;
- an element colouring (greedy, in element order; 8 colours on a structured hex mesh):
  elements of one colour share no node, so the ``prange`` loop over one colour writes
  to disjoint rows of R and disjoint blocks of ``data`` (no races, no atomics).
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.sparse as sp
from numba import njit, prange

from .. import material
from .bsr import ScalarBSR
from .elements import ElementRule
from .elements.kernels import _gradients, element_energy, element_kernel
from .mesh import FILM, Mesh


@njit(cache=True)
def _node_elements(conn, nnode):
    """Node -> element incidence as CSR (ptr (nnode+1), elems), int32."""
    nel, npe = conn.shape
    cnt = np.zeros(nnode + 1, np.int32)
    for e in range(nel):
        for a in range(npe):
            cnt[conn[e, a] + 1] += 1
    for n in range(nnode):
        cnt[n + 1] += cnt[n]
    pos = cnt[:-1].copy()
    out = np.empty(nel * npe, np.int32)
    for e in range(nel):
        for a in range(npe):
            n = conn[e, a]
            out[pos[n]] = e
            pos[n] += 1
    return cnt, out


@njit(cache=True, parallel=True)
def _row_neighbours(conn, nptr, nelems, nnode, fill, indptr, indices):
    """Pass 1 (fill=False): row lengths into indptr[1:]; pass 2: sorted column indices."""
    npe = conn.shape[1]
    for n in prange(nnode):
        k = nptr[n + 1] - nptr[n]
        buf = np.empty(k * npe, np.int32)
        m = 0
        for p in range(nptr[n], nptr[n + 1]):
            e = nelems[p]
            for a in range(npe):
                buf[m] = conn[e, a]
                m += 1
        buf = np.sort(buf[:m])
        cnt = 0
        last = -1
        for t in range(m):
            if buf[t] != last:
                if fill:
                    indices[indptr[n] + cnt] = buf[t]
                cnt += 1
                last = buf[t]
        if not fill:
            indptr[n + 1] = cnt


@njit(cache=True, parallel=True)
def _scatter_map(conn, indptr, indices, scat):
    nel, npe = conn.shape
    for e in prange(nel):
        for a in range(npe):
            r = conn[e, a]
            lo0 = indptr[r]
            hi0 = indptr[r + 1]
            for b in range(npe):
                c = conn[e, b]
                lo, hi = lo0, hi0
                while lo < hi:  # binary search in the sorted row
                    mid = (lo + hi) // 2
                    if indices[mid] < c:
                        lo = mid + 1
                    else:
                        hi = mid
                scat[e, a, b] = lo


@njit(cache=True)
def _greedy_colours(conn, nptr, nelems):
    """Smallest colour not used by an already coloured element sharing a node (element order)."""
    nel, npe = conn.shape
    colour = -np.ones(nel, np.int32)
    used = np.full(64, -1, np.int64)  # used[c] == e: colour c taken by a neighbour of e
    for e in range(nel):
        for a in range(npe):
            n = conn[e, a]
            for p in range(nptr[n], nptr[n + 1]):
                f = nelems[p]
                if colour[f] >= 0:
                    used[colour[f]] = e
        c = 0
        while used[c] == e:
            c += 1
        colour[e] = c
    return colour


def build_pattern(conn: np.ndarray, nnode: int):
    """Block-CSR node graph (indptr, indices int32, sorted), scatter map (nel, npe, npe) int32, colours."""
    conn = np.ascontiguousarray(conn, dtype=np.int32)
    nptr, nelems = _node_elements(conn, nnode)
    indptr = np.zeros(nnode + 1, np.int32)
    dummy = np.empty(0, np.int32)
    _row_neighbours(conn, nptr, nelems, nnode, False, indptr, dummy)
    indptr[1:] = np.cumsum(indptr[1:], dtype=np.int64).astype(np.int32)
    indices = np.empty(indptr[-1], np.int32)
    _row_neighbours(conn, nptr, nelems, nnode, True, indptr, indices)
    scat = np.empty(conn.shape + (conn.shape[1],), np.int32)
    _scatter_map(conn, indptr, indices, scat)
    colour = _greedy_colours(conn, nptr, nelems)
    order = np.argsort(colour, kind="stable").astype(np.int32)
    cptr = np.zeros(colour.max() + 2, np.int32)
    cptr[1:] = np.cumsum(np.bincount(colour))
    return indptr, indices, scat, cptr, order


@njit(cache=True, inline="always")
def _gather(X, u, conn, dconn, e):
    """Reference coordinates and displacements of element e's nodes."""
    npe = conn.shape[1]
    Xe = np.empty((npe, 3))
    ue = np.empty((npe, 3))
    for a in range(npe):
        n = conn[e, a]
        d = dconn[e, a]
        for i in range(3):
            Xe[a, i] = X[n, i]
            ue[a, i] = u[d, i]
    return Xe, ue


@njit(cache=True, parallel=True)
def _assemble(X, u, conn, dconn, mu, K, g, dN, w, mean_dil, want_K, cptr, corder, scat, data, R):
    """Energy; R (nnode, 3) and (if want_K) data (nnzb, 3, 3) overwritten by the sums over elements.

    ``conn`` indexes the geometry X, ``dconn`` the unknowns u, R (the same array unless
    nodes are identified, e.g. periodic images: see :class:`Assembler`)."""
    nel, npe = conn.shape
    if want_K:
        for p in prange(data.shape[0]):
            for i in range(3):
                for k in range(3):
                    data[p, i, k] = 0.0
    for n in prange(R.shape[0]):
        R[n, 0] = 0.0
        R[n, 1] = 0.0
        R[n, 2] = 0.0
    E = 0.0
    for c in range(cptr.shape[0] - 1):
        for t in prange(cptr[c], cptr[c + 1]):
            e = corder[t]
            Xe, ue = _gather(X, u, conn, dconn, e)
            Re = np.empty((npe, 3))
            Ke = np.empty((npe, npe, 3, 3) if want_K else (1, 1, 3, 3))
            E += element_kernel(Xe, ue, dN, w, mu[e], K[e], g[e], mean_dil, want_K, Re, Ke)
            for a in range(npe):
                n = dconn[e, a]
                for i in range(3):
                    R[n, i] += Re[a, i]
            if want_K:
                for a in range(npe):
                    for b in range(npe):
                        p = scat[e, a, b]
                        for i in range(3):
                            for k in range(3):
                                data[p, i, k] += Ke[a, b, i, k]
    return E


@njit(cache=True, parallel=True)
def _energy(X, u, conn, dconn, mu, K, g, dN, w, mean_dil):
    nel, npe = conn.shape
    E = 0.0
    for e in prange(nel):
        Xe, ue = _gather(X, u, conn, dconn, e)
        E += element_energy(Xe, ue, dN, w, mu[e], K[e], g[e], mean_dil)
    return E


@njit(cache=True, parallel=True)
def _volumes(X, conn, dN, w):
    nel, npe = conn.shape
    V = np.empty(nel)
    for e in prange(nel):
        Xe = np.empty((npe, 3))
        for a in range(npe):
            for i in range(3):
                Xe[a, i] = X[conn[e, a], i]
        dNdX = np.empty((npe, 3))
        v = 0.0
        for q in range(dN.shape[0]):
            v += w[q] * _gradients(Xe, dN[q], dNdX)
        V[e] = v
    return V


@njit(cache=True, parallel=True)
def _mass(X, conn, N, dN, w, cptr, corder, scat, data):
    """Consistent unit-density mass M_ab = sum_q w_q det(dX/dxi) N_a N_b into data[p] = M_ab (the
    scalar of the block M_ab I_3)."""
    npe = conn.shape[1]
    for p in prange(data.shape[0]):
        data[p] = 0.0
    for c in range(cptr.shape[0] - 1):
        for t in prange(cptr[c], cptr[c + 1]):
            e = corder[t]
            Xe = np.empty((npe, 3))
            for a in range(npe):
                for i in range(3):
                    Xe[a, i] = X[conn[e, a], i]
            dNdX = np.empty((npe, 3))
            Me = np.zeros((npe, npe))
            for q in range(dN.shape[0]):
                wq = w[q] * _gradients(Xe, dN[q], dNdX)
                for a in range(npe):
                    for b in range(npe):
                        Me[a, b] += wq * N[q, a] * N[q, b]
            for a in range(npe):
                for b in range(npe):
                    data[scat[e, a, b]] += Me[a, b]


class _threads:
    """Run the parallel kernels on ``n`` Numba threads (1 for small meshes: on a loaded machine
    each of the ~10 parallel regions of one assembly otherwise waits for a descheduled thread)."""

    def __init__(self, n: int):
        self.n = n

    def __enter__(self):
        self.old = numba.get_num_threads()
        numba.set_num_threads(min(self.n, self.old))

    def __exit__(self, *exc):
        numba.set_num_threads(self.old)


class Assembler:
    """Energy, residual and tangent of a mesh for one element rule, pattern built once.

    >>> asm = Assembler(mesh, element_rule("hex20"))
    >>> asm.set_layers(mu_f=10.0, K_over_mu=20.0, eps_p=0.05)
    >>> E = asm.assemble(u)          # fills asm.R (nnode, 3) and asm.data (BSR values)
    >>> A = asm.matrix()             # scipy BSR sharing asm.data
    """

    serial_below = 4000  # meshes with fewer elements are assembled on one thread

    def __init__(self, mesh: Mesh, rule: ElementRule, node_map: np.ndarray | None = None):
        """``node_map`` (nnode,) int: mesh node -> unknown node (e.g. periodic images share one,
        :func:`wrinkletk.fe.bcs.periodic_node_map`); default: one unknown node per mesh node.
        Then u, R are (n_unknown_nodes, 3) and the tangent is over the unknown nodes, while
        each element still uses the coordinates of its own mesh nodes."""
        if rule.mesh_element != mesh.element:
            raise ValueError(f"rule {rule.name} needs a {rule.mesh_element} mesh, got {mesh.element}")
        self.mesh = mesh
        self.rule = rule
        self.X = np.ascontiguousarray(mesh.X, dtype=np.float64)
        self.conn = np.ascontiguousarray(mesh.conn, dtype=np.int32)
        if node_map is None:
            self.node_map = None
            self.dconn = self.conn
            self.n_nodes = mesh.n_nodes
        else:
            self.node_map = np.ascontiguousarray(node_map, dtype=np.int32)
            self.dconn = np.ascontiguousarray(self.node_map[self.conn], dtype=np.int32)
            self.n_nodes = int(self.node_map.max()) + 1
        self.indptr, self.indices, self.scat, self.cptr, self.corder = build_pattern(self.dconn, self.n_nodes)
        self.data = np.zeros((self.indices.size, 3, 3))
        self.R = np.zeros((self.n_nodes, 3))
        nel = mesh.n_elements
        self.mu = np.ones(nel)
        self.K = np.full(nel, 20.0)
        self.g = np.ones(nel)
        self.volumes = _volumes(self.X, self.conn, rule.dN, rule.w)

    @property
    def energy_scale(self) -> float:
        """sum_e (mu_e + K_e) V_e: the size of the terms summed in E, so that
        ~ 1e-16 x energy_scale is the round-off floor of an energy evaluation."""
        return float(np.sum((self.mu + self.K) * self.volumes))

    @property
    def n_dof(self) -> int:
        return 3 * self.n_nodes

    @property
    def n_colours(self) -> int:
        return self.cptr.size - 1

    def set_layers(self, mu_f: float, K_over_mu: float = 20.0, eps_p: float = 0.0,
                   energy_per: str = "reference", mu_s: float = 1.0) -> None:
        """Film elements: layer_constants(mu_f, K_over_mu mu_f, eps_p, energy_per); substrate: (mu_s, K_over_mu mu_s, 1)."""
        film = self.mesh.layer == FILM
        mf, Kf, gf = material.layer_constants(mu_f, K_over_mu * mu_f, eps_p, energy_per)
        self.mu[:] = np.where(film, mf, mu_s)
        self.K[:] = np.where(film, Kf, K_over_mu * mu_s)
        self.g[:] = np.where(film, gf, 1.0)

    def assemble(self, u: np.ndarray, tangent: bool = True) -> float:
        """Energy E(u); fills self.R = dE/du and (tangent=True) self.data = d2E/du2."""
        u = np.ascontiguousarray(u, dtype=np.float64).reshape(-1, 3)
        r = self.rule
        with _threads(1 if self.mesh.n_elements < self.serial_below else numba.config.NUMBA_NUM_THREADS):
            return _assemble(self.X, u, self.conn, self.dconn, self.mu, self.K, self.g, r.dN, r.w, r.mean_dilatation,
                             tangent, self.cptr, self.corder, self.scat, self.data, self.R)

    def energy(self, u: np.ndarray) -> float:
        """E(u) only (no colouring needed, cheaper than :meth:`assemble`)."""
        u = np.ascontiguousarray(u, dtype=np.float64).reshape(-1, 3)
        r = self.rule
        with _threads(1 if self.mesh.n_elements < self.serial_below else numba.config.NUMBA_NUM_THREADS):
            return _energy(self.X, u, self.conn, self.dconn, self.mu, self.K, self.g, r.dN, r.w, r.mean_dilatation)

    def mass_data(self) -> np.ndarray:
        """Scalar block values m (nnzb,) of the consistent unit-density mass matrix M* (same pattern
        as the tangent, blocks m_ab I3): M*_aibk = delta_ik m_ab, m_ab = int N_a N_b dV over the
        reference volume (ABAQUS's artificial mass for viscous stabilisation); 8 bytes a block, 1/9
        of the full blocks.  Consistent, not lumped: the row-sum lumped Hex20 mass has negative corner
        entries (Zienkiewicz, Taylor & Zhu, Vol. 1, Sec. 16.2.4)."""
        r = self.rule
        out = np.empty(self.data.shape[0])
        _mass(self.X, self.conn, r.N, r.dN, r.w, self.cptr, self.corder, self.scat, out)
        return out

    def bsr(self, data: np.ndarray):
        """The matrix on this pattern with the given values (no copy): (nnzb, 3, 3) blocks as scipy
        BSR; (nnzb,) scalar blocks (``mass_data``) as a :class:`.bsr.ScalarBSR`."""
        n = self.n_dof
        if data.ndim == 1:
            return ScalarBSR(self.indptr, self.indices, data, (n, n))
        return sp.bsr_matrix((data, self.indices, self.indptr), shape=(n, n), copy=False)

    def matrix(self) -> sp.bsr_matrix:
        """The tangent as scipy BSR (3x3 blocks) sharing self.data (no copy)."""
        n = self.n_dof
        return sp.bsr_matrix((self.data, self.indices, self.indptr), shape=(n, n), copy=False)
