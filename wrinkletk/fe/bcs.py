"""Dirichlet boundary conditions on the assembled system (paper Sec. 2: rollers on sides and bottom).

Rollers: zero normal displacement on the side walls (u_x = 0 on X = 0, Lx; u_y = 0 on
Y = 0, Ly) and on the bottom (u_z = 0 on Z = -H); the top is traction free.

Constraints are imposed by symmetric elimination inside the fixed BSR pattern: for a
Newton correction du with du_c = d_c on the constrained DOFs c (d = 0 once u satisfies
the constraints), K du = -R becomes

    K_ff du_f = -R_f - K_fc d_c,   du_c = d_c,

stored as the full-size matrix with the constrained rows and columns replaced by the
identity, so that the pattern, the scatter map and an AMG hierarchy stay valid.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .mesh import Mesh


def roller_dofs(mesh: Mesh) -> np.ndarray:
    """Sorted int32 DOF indices (3 node + component) fixed by rollers on the sides and bottom."""
    s = mesh.sets
    dofs = np.concatenate((3 * s["xmin"], 3 * s["xmax"], 3 * s["ymin"] + 1, 3 * s["ymax"] + 1,
                           3 * s["bottom"] + 2))
    return np.unique(dofs).astype(np.int32)


def fixed_mask(n_dof: int, dofs: np.ndarray) -> np.ndarray:
    mask = np.zeros(n_dof, dtype=np.bool_)
    mask[dofs] = True
    return mask


@njit(cache=True, parallel=True)
def apply_dirichlet(indptr, indices, data, fixed):
    """Constrained rows and columns of the BSR values replaced by those of the identity (in place)."""
    nrow = indptr.shape[0] - 1
    for r in prange(nrow):
        for p in range(indptr[r], indptr[r + 1]):
            c = indices[p]
            for i in range(3):
                fi = fixed[3 * r + i]
                for k in range(3):
                    if fi or fixed[3 * c + k]:
                        data[p, i, k] = 1.0 if (r == c and i == k) else 0.0


# --- periodic in-plane boundary conditions ---------------------------------------------
#
# Periodic in x (and/or y): u(Lx, Y, Z) = u(0, Y, Z) (no imposed mean in-plane strain: the
# confined box keeps its size, as with rollers).  Implemented by identification, not by
# constraint equations: every node on a max face is mapped to its image on the min face
# (:func:`periodic_node_map`) and the assembler works on the unknown (master) nodes, so
# the tangent stays a symmetric positive (semi)definite BSR matrix of the reduced problem
# (K_red = P^T K P with P the 0/1 node map) without Lagrange multipliers.
# Bottom on rollers (u_z = 0).  The in-plane rigid translations are then free (zero
# energy); they are removed by fixing u_x, u_y of one bottom node (node of lattice
# index (0, 0, 0)).  Because E is invariant under these translations, the pin changes no
# equilibrium and no sign of the tangent's spectrum (the constrained quadratic form is
# the form on the quotient by the translations).


def periodic_node_map(mesh: Mesh, axes: tuple[int, ...] = (0, 1)) -> np.ndarray:
    """(nnode,) int32 map mesh node -> unknown node, identifying x = Lx with x = 0 (axis 0)
    and y = Ly with y = 0 (axis 1) via the node lattice; unknowns numbered by first mesh node."""
    lat = mesh.lattice.astype(np.int64).copy()
    top = lat.max(axis=0)
    for a in axes:
        lat[lat[:, a] == top[a], a] = 0
    key = (lat[:, 2] * (top[1] + 1) + lat[:, 1]) * (top[0] + 1) + lat[:, 0]
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    # renumber so that unknown ids increase with the first mesh node (keeps the ordering local)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return rank[inverse].astype(np.int32)


def periodic_dofs(mesh: Mesh, node_map: np.ndarray, plane_strain: bool = False) -> np.ndarray:
    """Fixed DOFs (unknown numbering) for periodic sides: u_z = 0 on the bottom, u_x = u_y = 0
    at the bottom node of lattice index (0, 0, 0) (translations); ``plane_strain``: also
    u_y = 0 everywhere (a strip in the (x, z) plane, as in the plane-strain onset theory)."""
    bottom = np.unique(node_map[mesh.sets["bottom"]])
    lat = mesh.lattice
    origin = np.flatnonzero((lat[:, 0] == 0) & (lat[:, 1] == 0) & (lat[:, 2] == 0))
    pin = node_map[origin[0]]
    dofs = [3 * bottom + 2, np.array([3 * pin, 3 * pin + 1])]
    if plane_strain:
        dofs.append(3 * np.arange(int(node_map.max()) + 1) + 1)
    return np.unique(np.concatenate(dofs)).astype(np.int32)


def reduce_field(node_map: np.ndarray | None, u_full: np.ndarray) -> np.ndarray:
    """A mesh-node field (nnode, 3) as an unknown-node field (first image of each unknown)."""
    if node_map is None:
        return np.asarray(u_full, dtype=np.float64).reshape(-1, 3).copy()
    u_full = np.asarray(u_full, dtype=np.float64).reshape(-1, 3)
    _, first = np.unique(node_map, return_index=True)
    return u_full[first].copy()


def expand_field(node_map: np.ndarray | None, u: np.ndarray) -> np.ndarray:
    """An unknown-node field as a mesh-node field (nnode, 3)."""
    u = np.asarray(u, dtype=np.float64).reshape(-1, 3)
    return u.copy() if node_map is None else u[node_map]
