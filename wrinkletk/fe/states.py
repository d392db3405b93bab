"""Known displacement fields on a mesh: the homogeneous confined state (docs/physics.md, 'Material and film constants').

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


def layer_thickness_stretch(mu: float, K: float, g: float, a: float = 1.0) -> float:
    """Stretch l of a layer with F = diag(1, a, l) and zero normal stress P_33
    (docs/physics.md, 'Material and film constants', for a = 1; here a = 1 + stretch_y for the
    sequential protocol).

    P_33(l) = mu J^(-2/3) (l - I1/(3 l)) + K (J_el - 1) J_el / l with J = a l, J_el = J/g
    (material.stress) increases monotonically in l; Brent's method on a bracket grown
    geometrically around 1/a.
    """
    from scipy.optimize import brentq

    from .. import material

    P = np.empty((3, 3))

    def p33(l):
        material.stress(np.diag([1.0, a, l]), mu, K, g, P)
        return P[2, 2]

    lo, hi = 0.5 / a, 2.0 / a
    while p33(lo) > 0:
        lo *= 0.5
    while p33(hi) < 0:
        hi *= 2.0
    return brentq(p33, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps)


def homogeneous_displacement_stretched(mesh: Mesh, l_film: float, l_sub: float, stretch_y: float) -> np.ndarray:
    """(nnode, 3) homogeneous state on rollers with the y walls displaced to Y' = (1 + s) Y:
    u_x = 0, u_y = s Y, u_z = (l_s - 1)(Z + H) in the substrate (u_z = 0 at the bottom) and
    (l_s - 1) H + (l_f - 1) Z in the film (continuous at Z = 0); exact on a flat mesh."""
    u = np.zeros((mesh.n_nodes, 3))
    Z = mesh.X[:, 2]
    H = mesh.depth
    u[:, 1] = stretch_y * mesh.X[:, 1]
    u[:, 2] = np.where(Z > 0.0, (l_sub - 1.0) * H + (l_film - 1.0) * Z, (l_sub - 1.0) * (Z + H))
    return u
