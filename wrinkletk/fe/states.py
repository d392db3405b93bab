"""Known displacement fields on a mesh: the homogeneous confined state (PHYSICS.md Sec. 3).

Film F = diag(1, 1, l), substrate F = I, interface at Z = 0:
u = (0, 0, (l - 1) Z) for Z > 0 and u = 0 below.  It is the exact discrete solution on an
unperturbed mesh and the natural Newton predictor: the tangent at u = 0 with an expanded
film is indefinite (the unrelaxed film is under hydrostatic compression K (1/g - 1)), at
the homogeneous state it is positive definite below the onset of wrinkling.
"""

from __future__ import annotations

import numpy as np

from .mesh import Mesh


def homogeneous_displacement(mesh: Mesh, l: float) -> np.ndarray:
    """(nnode, 3) displacement of the homogeneous confined state with film stretch ``l``."""
    u = np.zeros((mesh.n_nodes, 3))
    Z = mesh.X[:, 2]
    u[:, 2] = np.where(Z > 0.0, (l - 1.0) * Z, 0.0)
    return u
