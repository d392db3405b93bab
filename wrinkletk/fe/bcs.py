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


# --- periodic box with an imposed mean y-strain (sequential loading) ----------------------
#
# The y-stretch s of the sequential protocol on a periodic box is applied through the
# periodic jump, not through walls:
#
#     u(X, Ly, Z) = u(X, 0, Z) + s Ly e_y,    u(Lx, Y, Z) = u(0, Y, Z),
#
# i.e. u = v + s Y e_y with v periodic: the mean strain <du_y/dY> = s is imposed and the
# box stays periodic (a uniform state u_y = s Y is reproduced exactly).  The unknowns are
# the displacements of the master (first-image) nodes as in :func:`periodic_node_map`; every
# element gathers the displacement of its own mesh nodes, u_mesh = u[node_map] + s Ly e_y
# on the y = Ly images, and the residual and tangent are folded back onto the masters,
# R_red = P^T R, K_red = P^T K P (P the 0/1 node map; the jump is a constant, so it does
# not enter P).  Energies are those of the jumped field.  The pattern and numbering of the
# reduced system are those of the plain periodic assembler (so pmg/amg/direct solvers and
# the constrained DOFs of :func:`periodic_dofs` are unchanged); the mesh-level tangent is
# an extra copy (memory: one more tangent).


def y_image_nodes(mesh: Mesh) -> np.ndarray:
    """Mesh nodes on the y = Ly face (lattice index at its maximum)."""
    lat = mesh.lattice
    return np.flatnonzero(lat[:, 1] == lat[:, 1].max()).astype(np.int32)


def _fold_matrices(node_map, n_red, mesh_indptr, mesh_indices, red_indptr, red_indices):
    """Sparse 0/1 folds: nodes (n_red x n_mesh) and BSR blocks (nnzb_red x nnzb_mesh)."""
    import scipy.sparse as sp

    n_mesh = node_map.size
    Fn = sp.csr_matrix((np.ones(n_mesh), (node_map.astype(np.int64), np.arange(n_mesh))), shape=(n_red, n_mesh))
    rows_m = np.repeat(np.arange(n_mesh, dtype=np.int64), np.diff(mesh_indptr))
    ra = node_map[rows_m].astype(np.int64)
    cb = node_map[mesh_indices].astype(np.int64)
    rows_r = np.repeat(np.arange(n_red, dtype=np.int64), np.diff(red_indptr))
    key_r = rows_r * n_red + red_indices.astype(np.int64)  # ascending (CSR, sorted rows)
    pos = np.searchsorted(key_r, ra * n_red + cb)
    if np.any(key_r[np.minimum(pos, key_r.size - 1)] != ra * n_red + cb):
        raise AssertionError("periodic fold: a block of the mesh pattern is missing in the reduced pattern")
    Fb = sp.csr_matrix((np.ones(pos.size), (pos, np.arange(pos.size))), shape=(key_r.size, pos.size))
    return Fn, Fb


def make_jump_assembler(mesh: Mesh, rule, node_map: np.ndarray):
    """An :class:`~wrinkletk.fe.assembly.Assembler` on the periodic unknowns whose y images carry
    the jump s Ly e_y (``set_layers(..., stretch_y=s)``); see the section comment above."""
    from .assembly import Assembler

    class PeriodicJumpAssembler(Assembler):
        def __init__(self):
            super().__init__(mesh, rule, node_map=node_map)
            self.inner = Assembler(mesh, rule)
            self.images = y_image_nodes(mesh)
            self.stretch_y = 0.0
            self.Fn, self.Fb = _fold_matrices(self.node_map, self.n_nodes, self.inner.indptr, self.inner.indices,
                                              self.indptr, self.indices)

        def set_layers(self, mu_f, K_over_mu=20.0, eps_p=0.0, energy_per="reference", mu_s=1.0, stretch_y=0.0):
            super().set_layers(mu_f, K_over_mu, eps_p, energy_per, mu_s)
            self.inner.set_layers(mu_f, K_over_mu, eps_p, energy_per, mu_s)
            self.stretch_y = float(stretch_y)

        def mesh_field(self, u: np.ndarray) -> np.ndarray:
            """(nnode, 3) displacement of every mesh node: u[node_map] + s Ly e_y on the y images."""
            uf = np.asarray(u, dtype=np.float64).reshape(-1, 3)[self.node_map]
            uf[self.images, 1] += self.stretch_y * mesh.Ly
            return uf

        def assemble(self, u, tangent=True):
            E = self.inner.assemble(self.mesh_field(u), tangent)
            self.R[:] = self.Fn @ self.inner.R
            if tangent:
                self.data[:] = (self.Fb @ self.inner.data.reshape(-1, 9)).reshape(-1, 3, 3)
            return E

        def energy(self, u):
            return self.inner.energy(self.mesh_field(u))

    return PeriodicJumpAssembler()
