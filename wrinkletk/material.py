"""Compressible neo-Hookean material with isotropic expansion (paper Eq. 1-2).

Strain energy per unit reference volume (Zhang 2021, Eq. 1-2; docs/physics.md,
"Material and film constants")::

    W(F) = c [ mu/2 (J^(-2/3) tr(F^T F) - 3) + K/2 (J_el - 1)^2 ],
    J = det F,   J_el = J / g,   g = (1 + eps_p)^3  (film),  g = 1 (substrate),

with c = 1 for ``energy_per = "reference"`` (the paper's equation as written) and
c = g for ``energy_per = "expanded"`` (energy per unit expanded volume, as ABAQUS's
"Expansion" and the growth literature use, F = F_e F_g).  Since c only scales the
moduli, every kernel takes effective moduli ``mu = c mu_0``, ``K = c K_0`` and the
volume factor ``g``; :func:`layer_constants` returns them.

First Piola-Kirchhoff stress and tangent (total Lagrangian), with F^-T = G::

    P = mu J^(-2/3) (F - I1/3 G) + K (J_el - 1) J_el G
    A_iJkL = dP_iJ / dF_kL
           = mu J^(-2/3) [ d_ik d_JL - 2/3 G_iJ F_kL - 2/3 F_iJ G_kL
                           + 2/9 I1 G_iJ G_kL + I1/3 G_iL G_kJ ]
             + K [ (2 J_el - 1) J_el G_iJ G_kL - (J_el - 1) J_el G_iL G_kJ ]

The kernels are Numba functions on small arrays, callable from element loops
(``nopython`` mode, ``cache=True``).  ``A`` is returned as a (3, 3, 3, 3) array
indexed ``A[i, J, k, L]``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .errors import InputError

ENERGY_CONVENTIONS = ("reference", "expanded")


def volume_factor(eps_p: float) -> float:
    """g = (1 + eps_p)^3, the free volume ratio of the expanded film (paper Eq. 2)."""
    return (1.0 + eps_p) ** 3


def layer_constants(mu: float, K: float, eps_p: float = 0.0, energy_per: str = "reference") -> tuple[float, float, float]:
    """Effective (mu, K, g) of a layer for the kernels of this module.

    ``eps_p`` is the isotropic expansion of the layer (0 for the substrate).
    ``energy_per="expanded"`` multiplies the moduli by g = (1 + eps_p)^3
    (docs/physics.md, "Material and film constants"); ``"reference"`` leaves them as given.
    """
    if energy_per not in ENERGY_CONVENTIONS:
        raise InputError(f"material.energy_per = {energy_per!r}: must be one of 'reference', 'expanded'")
    g = volume_factor(eps_p)
    c = g if energy_per == "expanded" else 1.0
    return c * mu, c * K, g


def poisson_ratio(K_over_mu: float) -> float:
    """Linearised Poisson ratio nu = (3K - 2mu) / (2(3K + mu)) (K/mu = 20 -> 58/122)."""
    k = K_over_mu
    return (3.0 * k - 2.0) / (2.0 * (3.0 * k + 1.0))


@njit(cache=True)
def _det_inv_t(F, G):
    """J = det F and G = F^-T (filled in place) by cofactors."""
    c00 = F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1]
    c01 = F[1, 2] * F[2, 0] - F[1, 0] * F[2, 2]
    c02 = F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]
    c10 = F[0, 2] * F[2, 1] - F[0, 1] * F[2, 2]
    c11 = F[0, 0] * F[2, 2] - F[0, 2] * F[2, 0]
    c12 = F[0, 1] * F[2, 0] - F[0, 0] * F[2, 1]
    c20 = F[0, 1] * F[1, 2] - F[0, 2] * F[1, 1]
    c21 = F[0, 2] * F[1, 0] - F[0, 0] * F[1, 2]
    c22 = F[0, 0] * F[1, 1] - F[0, 1] * F[1, 0]
    J = F[0, 0] * c00 + F[0, 1] * c01 + F[0, 2] * c02
    inv = 1.0 / J
    # cofactor matrix C_ij; F^-T = C / J
    G[0, 0] = c00 * inv
    G[0, 1] = c01 * inv
    G[0, 2] = c02 * inv
    G[1, 0] = c10 * inv
    G[1, 1] = c11 * inv
    G[1, 2] = c12 * inv
    G[2, 0] = c20 * inv
    G[2, 1] = c21 * inv
    G[2, 2] = c22 * inv
    return J


@njit(cache=True)
def _invariants(F, G):
    """(J, I1) of F, with G = F^-T filled in place."""
    J = _det_inv_t(F, G)
    I1 = 0.0
    for i in range(3):
        for j in range(3):
            I1 += F[i, j] * F[i, j]
    return J, I1


@njit(cache=True)
def energy(F, mu, K, g):
    """W(F) = mu/2 (J^(-2/3) I1 - 3) + K/2 (J/g - 1)^2 (paper Eq. 1-2); nan if J <= 0."""
    J = (F[0, 0] * (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1])
         - F[0, 1] * (F[1, 0] * F[2, 2] - F[1, 2] * F[2, 0])
         + F[0, 2] * (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]))
    if J <= 0.0:
        return np.nan
    I1 = 0.0
    for i in range(3):
        for j in range(3):
            I1 += F[i, j] * F[i, j]
    Je = J / g
    return 0.5 * mu * (J ** (-2.0 / 3.0) * I1 - 3.0) + 0.5 * K * (Je - 1.0) ** 2


@njit(cache=True)
def stress(F, mu, K, g, P):
    """First Piola stress P = dW/dF (filled in place); returns W."""
    G = np.empty((3, 3))
    J, I1 = _invariants(F, G)
    Jm23 = J ** (-2.0 / 3.0)
    Je = J / g
    cv = K * (Je - 1.0) * Je
    for i in range(3):
        for j in range(3):
            P[i, j] = mu * Jm23 * (F[i, j] - I1 / 3.0 * G[i, j]) + cv * G[i, j]
    return 0.5 * mu * (Jm23 * I1 - 3.0) + 0.5 * K * (Je - 1.0) ** 2


@njit(cache=True)
def stress_tangent(F, mu, K, g, P, A):
    """P = dW/dF and A = dP/dF (A[i, J, k, L], filled in place); returns W."""
    G = np.empty((3, 3))
    J, I1 = _invariants(F, G)
    Jm23 = J ** (-2.0 / 3.0)
    Je = J / g
    md = mu * Jm23
    cv = K * (Je - 1.0) * Je
    c1 = K * (2.0 * Je - 1.0) * Je
    for i in range(3):
        for j in range(3):
            P[i, j] = md * (F[i, j] - I1 / 3.0 * G[i, j]) + cv * G[i, j]
            for k in range(3):
                for L in range(3):
                    a = (md * (-2.0 / 3.0 * (G[i, j] * F[k, L] + F[i, j] * G[k, L])
                               + 2.0 / 9.0 * I1 * G[i, j] * G[k, L]
                               + I1 / 3.0 * G[i, L] * G[k, j])
                         + c1 * G[i, j] * G[k, L] - cv * G[i, L] * G[k, j])
                    if i == k and j == L:
                        a += md
                    A[i, j, k, L] = a
    return 0.5 * mu * (Jm23 * I1 - 3.0) + 0.5 * K * (Je - 1.0) ** 2


def tangent(F, mu: float, K: float, g: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Convenience wrapper: (P, A) for one deformation gradient (not for inner loops)."""
    F = np.ascontiguousarray(F, dtype=np.float64)
    P = np.empty((3, 3))
    A = np.empty((3, 3, 3, 3))
    stress_tangent(F, float(mu), float(K), float(g), P, A)
    return P, A
