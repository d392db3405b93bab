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
