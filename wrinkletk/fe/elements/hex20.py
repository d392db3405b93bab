"""Serendipity hexahedron (20 nodes) and its rules "hex20" (C3D20) and "hex20r" (C3D20R).

Node order VTK_QUADRATIC_HEXAHEDRON = ABAQUS C3D20: corners 0-7, bottom-face edges 8-11,
top-face edges 12-15, vertical edges 16-19.  Shape functions on [-1, 1]^3 (Zienkiewicz,
Taylor & Zhu, *The Finite Element Method*, Vol. 1, Sec. 6.5):

    corners:          N_a = 1/8 (1 + xi xi_a)(1 + eta eta_a)(1 + zeta zeta_a)(xi xi_a + eta eta_a + zeta zeta_a - 2)
    mid-edge xi_a=0:  N_a = 1/4 (1 - xi^2)(1 + eta eta_a)(1 + zeta zeta_a)   (and cyclically)

Rules: "hex20" = 3x3x3 Gauss (ABAQUS C3D20, the paper's element and the rule of the scene key
``fe.element = "hex20"``), "hex20r" = 2x2x2 (C3D20R).

Layout: nodes live on the doubled (2nx+1, 2ny+1, 2nz+1) lattice, the points with at most one
odd index (corners: none odd, mid-edge nodes: one odd; face and cell centres are not nodes); a
mid-edge node sits at the midpoint of its edge (also after the corners are perturbed), so the
edges stay straight and the quadratic geometry carries no spurious curvature.

p-multigrid: the coarse level is the Hex8 mesh of the corner nodes; a mid-edge node takes
1/2 of each end corner of its edge (:func:`corner_prolongation`).
"""

from __future__ import annotations

import numpy as np

from .base import Element, register

HEX20_OFFSETS = np.array(
    [(0, 0, 0), (2, 0, 0), (2, 2, 0), (0, 2, 0), (0, 0, 2), (2, 0, 2), (2, 2, 2), (0, 2, 2),
     (1, 0, 0), (2, 1, 0), (1, 2, 0), (0, 1, 0),
     (1, 0, 2), (2, 1, 2), (1, 2, 2), (0, 1, 2),
     (0, 0, 1), (2, 0, 1), (2, 2, 1), (0, 2, 1)], dtype=np.int64
)
HEX20_REF = (HEX20_OFFSETS - 1).astype(np.float64)


def shape_hex20(xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """N (npts, 20) and dN/dxi (npts, 20, 3) of the 20-node serendipity hexahedron."""
    xi = np.atleast_2d(xi)
    npts = xi.shape[0]
    N = np.empty((npts, 20))
    dN = np.empty((npts, 20, 3))
    r = HEX20_REF
    for a in range(20):
        ra = r[a]
        f = 1.0 + xi * ra  # (npts, 3)
        if np.all(ra != 0):  # corner
            s = xi @ ra - 2.0
            prod = f[:, 0] * f[:, 1] * f[:, 2]
            N[:, a] = 0.125 * prod * s
            for d in range(3):
                others = np.prod(np.delete(f, d, axis=1), axis=1)
                dN[:, a, d] = 0.125 * (ra[d] * others * s + prod * ra[d])
        else:  # mid-edge, ra[m] == 0
            m = int(np.flatnonzero(ra == 0)[0])
            q = 1.0 - xi[:, m] ** 2
            o = [d for d in range(3) if d != m]
            N[:, a] = 0.25 * q * f[:, o[0]] * f[:, o[1]]
            dN[:, a, m] = 0.25 * (-2.0 * xi[:, m]) * f[:, o[0]] * f[:, o[1]]
            dN[:, a, o[0]] = 0.25 * q * ra[o[0]] * f[:, o[1]]
            dN[:, a, o[1]] = 0.25 * q * f[:, o[0]] * ra[o[1]]
    return N, dN


def _lattice_lookup(lat: np.ndarray) -> np.ndarray:
    """lookup[k, j, i] = node id of lattice point (i, j, k), -1 where there is no node."""
    shape = lat.max(axis=0) + 1
    lookup = -np.ones(tuple(shape[::-1]), dtype=np.int64)
    lookup[lat[:, 2], lat[:, 1], lat[:, 0]] = np.arange(lat.shape[0])
    return lookup


def recentre_midside(mesh) -> None:
    """Put every mid-edge node at the midpoint of its two edge end nodes (in place)."""
    lat = mesh.lattice.astype(np.int64)
    lookup = _lattice_lookup(lat)
    odd = lat % 2
    for axis in range(3):
        mid = np.flatnonzero(odd[:, axis] == 1)
        lo = lat[mid].copy()
        hi = lat[mid].copy()
        lo[:, axis] -= 1
        hi[:, axis] += 1
        a = lookup[lo[:, 2], lo[:, 1], lo[:, 0]]
        b = lookup[hi[:, 2], hi[:, 1], hi[:, 0]]
        mesh.X[mid] = 0.5 * (mesh.X[a] + mesh.X[b])


def corner_prolongation(mesh, node_map=None):
    """Scalar Hex20 -> Hex8 prolongation on the unknown nodes.

    Returns (P (n_fine, n_coarse) CSR, corner unknown-node ids per coarse node (n_coarse,),
    coarse node coordinates (n_coarse, 3)).  Fine unknown nodes: ``node_map`` values (or the
    mesh nodes); corner = all lattice indices even (on the doubled Hex20 lattice); a
    mid-edge node (one odd index) takes 1/2 of each end corner of its edge.
    """
    import scipy.sparse as sp

    lat = mesh.lattice.astype(np.int64)
    nnode = lat.shape[0]
    nmap = np.arange(nnode) if node_map is None else np.asarray(node_map, dtype=np.int64)
    n_fine = int(nmap.max()) + 1
    rep = np.full(n_fine, -1, np.int64)
    rep[nmap[::-1]] = np.arange(nnode)[::-1]  # first mesh node of every unknown node
    lookup = _lattice_lookup(lat)
    odd = lat % 2
    is_corner_node = odd.sum(axis=1) == 0
    corner_unknowns = np.unique(nmap[is_corner_node])
    coarse_of = -np.ones(n_fine, np.int64)
    coarse_of[corner_unknowns] = np.arange(corner_unknowns.size)
    rl = lat[rep]
    rodd = odd[rep]
    rows, cols, vals = [], [], []
    c = rodd.sum(axis=1) == 0
    f_c = np.flatnonzero(c)
    rows.append(f_c); cols.append(coarse_of[f_c]); vals.append(np.ones(f_c.size))
    for ax in range(3):
        f = np.flatnonzero((rodd[:, ax] == 1) & (rodd.sum(axis=1) == 1))
        for sgn in (-1, 1):
            l2 = rl[f].copy()
            l2[:, ax] += sgn
            ends = nmap[lookup[l2[:, 2], l2[:, 1], l2[:, 0]]]
            rows.append(f); cols.append(coarse_of[ends]); vals.append(np.full(f.size, 0.5))
    rows, cols, vals = map(np.concatenate, (rows, cols, vals))
    if (cols < 0).any():
        raise ValueError("p-multigrid: an edge end is not a corner node")
    P = sp.csr_matrix((vals, (rows, cols)), shape=(n_fine, corner_unknowns.size))
    P.sum_duplicates()  # periodic images can put both ends of an edge on one unknown
    Xc = mesh.X[rep[corner_unknowns]]
    return P, corner_unknowns, Xc


@register
class Hex20(Element):
    """The serendipity hexahedron on the doubled lattice (module docstring)."""

    name = "hex20"
    npe = 20
    lattice_step = 2
    offsets = HEX20_OFFSETS
    vtk_cell = "hexahedron20"
    rules = {"hex20": (3, False), "hex20r": (2, False)}
    scene_rule = "hex20"
    iterative_solver = "pmg"
    supports_pmg = True
    blocks_per_node = 51
    bench_elements = 5000

    def shape(self, xi):
        return shape_hex20(xi)

    def is_node(self, I, J, K):
        return (I % 2 + J % 2 + K % 2) <= 1

    def lattice_levels(self, levels):
        zl = np.empty(2 * len(levels) - 1)
        zl[0::2] = levels
        zl[1::2] = 0.5 * (levels[:-1] + levels[1:])
        return zl

    def node_count(self, nx, ny, nz, periodic=False):
        px, py = (nx, ny) if periodic else (nx + 1, ny + 1)  # node columns along x and y
        return px * py * (nz + 1) + nx * py * (nz + 1) + px * ny * (nz + 1) + px * py * nz  # corners + mid-edges

    def block_count(self, nx, ny, nz, periodic=False):
        """Exact: two nodes couple when they share an element, which factorises over the axes.  Along an
        axis of n elements the node coordinates are the ends (even, e) and midpoints (odd, o) of the
        elements; ordered pairs in a common element: ee = 3n + 1 (periodic 3n), oo = n, eo = oe = 2n.
        The nodes are corners (e, e, e) and mid-edge nodes with one odd coordinate, so

            blocks = E_x E_y E_z + sum_i (2 X_i + O_i) prod_{j != i} E_j + 2 sum_{i<j} X_i X_j E_k

        (E = ee, O = oo, X = eo; 58.5 blocks per node in the interior).  Checked against the
        assembled pattern (tests/test_fe_memory.py) and the 68,763,456 blocks of the 149 x 149 x 13
        box (fe_at_scale.md, section 15)."""
        E = [3 * nx + (0 if periodic else 1), 3 * ny + (0 if periodic else 1), 3 * nz + 1]
        O = [nx, ny, nz]
        X = [2 * nx, 2 * ny, 2 * nz]
        total = E[0] * E[1] * E[2]
        for i in range(3):
            j, k = [a for a in range(3) if a != i]
            total += (2 * X[i] + O[i]) * E[j] * E[k] + 2 * X[j] * X[k] * E[i]
        return int(total)

    def straighten_edges(self, mesh):
        recentre_midside(mesh)

    def coarse_node_count(self, nx, ny, nz, periodic=False):
        return (nx if periodic else nx + 1) * (ny if periodic else ny + 1) * (nz + 1)

    def coarse_prolongation(self, mesh, node_map=None):
        return corner_prolongation(mesh, node_map)
