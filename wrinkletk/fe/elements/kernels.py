"""Numba element kernels (total Lagrangian): energy, residual and tangent at the Gauss points.

Generic over the element: every kernel takes the shape-function derivatives dN (nq, npe, 3)
and the weights w (nq,) of an :class:`~wrinkletk.fe.elements.ElementRule`, so a new element
brings tables, not kernels.  Arrays only (no Python objects), ``cache=True``.

Element energy, residual and tangent (u nodal displacements, F = I + sum_a u_a (x) dN_a/dX,
w_q the Gauss weights times det dX/dxi):

    E   = sum_q w_q W(F_q)
    R_ai = dE/du_ai = sum_q w_q P_iJ dN_a/dX_J
    K_aibk = sum_q w_q A_iJkL dN_a/dX_J dN_b/dX_L

with P, A = dP/dF from :func:`wrinkletk.material.stress_tangent` (paper Eq. 1-2).

Mean dilatation (``mean_dil``; Simo, Taylor & Pister, CMAME 51 (1985) 177; de Souza Neto et
al., IJSS 33 (1996) 3277, F-bar with F_bar = (Jbar/J)^(1/3) F and Jbar = v/V the element
volume ratio).  Because the isochoric part of W is invariant under F -> alpha F,
W(F_bar) = W_iso(F) + U(Jbar) with U(J) = K/2 (J/g - 1)^2, so the element energy is

    E = sum_q w_q W_iso(F_q) + V U(Jbar),   V = sum_q w_q,   v = sum_q w_q J_q,  Jbar = v / V,
    R_ai  = sum_q w_q P^iso_iJ dN_aJ + U'(Jbar) dv_ai,        dv_ai = sum_q w_q J G_iJ dN_aJ
    K_aibk = sum_q w_q A^iso_iJkL dN_aJ dN_bL + U''(Jbar)/V dv_ai dv_bk
             + U'(Jbar) sum_q w_q J (G_iJ G_kL - G_iL G_kJ) dN_aJ dN_bL

(G = F^-T, U' = K/g (Jbar/g - 1), U'' = K/g^2).  It is variationally consistent: K is
symmetric and the exact second derivative of E.  It removes volumetric locking, not the
shear locking of hex8 in bending (docs/physics.md, "FE model").
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ... import material


@njit(cache=True)
def _gradients(Xe, dNq, dNdX):
    """dN/dX (npe, 3) at one point from reference derivatives dNq (npe, 3); returns det dX/dxi."""
    npe = Xe.shape[0]
    Jm = np.zeros((3, 3))
    for a in range(npe):
        for i in range(3):
            for j in range(3):
                Jm[i, j] += Xe[a, i] * dNq[a, j]
    c00 = Jm[1, 1] * Jm[2, 2] - Jm[1, 2] * Jm[2, 1]
    c01 = Jm[1, 2] * Jm[2, 0] - Jm[1, 0] * Jm[2, 2]
    c02 = Jm[1, 0] * Jm[2, 1] - Jm[1, 1] * Jm[2, 0]
    det = Jm[0, 0] * c00 + Jm[0, 1] * c01 + Jm[0, 2] * c02
    inv = np.empty((3, 3))  # inv[j, J] = d xi_j / d X_J
    inv[0, 0] = c00 / det
    inv[1, 0] = c01 / det
    inv[2, 0] = c02 / det
    inv[0, 1] = (Jm[0, 2] * Jm[2, 1] - Jm[0, 1] * Jm[2, 2]) / det
    inv[1, 1] = (Jm[0, 0] * Jm[2, 2] - Jm[0, 2] * Jm[2, 0]) / det
    inv[2, 1] = (Jm[0, 1] * Jm[2, 0] - Jm[0, 0] * Jm[2, 1]) / det
    inv[0, 2] = (Jm[0, 1] * Jm[1, 2] - Jm[0, 2] * Jm[1, 1]) / det
    inv[1, 2] = (Jm[0, 2] * Jm[1, 0] - Jm[0, 0] * Jm[1, 2]) / det
    inv[2, 2] = (Jm[0, 0] * Jm[1, 1] - Jm[0, 1] * Jm[1, 0]) / det
    for a in range(npe):
        for J in range(3):
            dNdX[a, J] = dNq[a, 0] * inv[0, J] + dNq[a, 1] * inv[1, J] + dNq[a, 2] * inv[2, J]
    return det


@njit(cache=True)
def _deformation_gradient(ue, dNdX, F):
    for i in range(3):
        for J in range(3):
            F[i, J] = 1.0 if i == J else 0.0
    for a in range(ue.shape[0]):
        for i in range(3):
            for J in range(3):
                F[i, J] += ue[a, i] * dNdX[a, J]


@njit(cache=True)
def gradients(Xe, dN, F_out, ue, dNdX_out, wdet_out, w):
    """Per Gauss point: dN/dX (nq, npe, 3), w_q det(dX/dxi) (nq,), and F (nq, 3, 3) for ue.

    A test/diagnostic helper (the assembly kernels do the same inline).
    """
    for q in range(dN.shape[0]):
        wdet_out[q] = w[q] * _gradients(Xe, dN[q], dNdX_out[q])
        _deformation_gradient(ue, dNdX_out[q], F_out[q])


@njit(cache=True)
def element_energy(Xe, ue, dN, w, mu, K, g, mean_dil):
    """Element strain energy E (see module docstring); nan if some J <= 0."""
    npe = Xe.shape[0]
    dNdX = np.empty((npe, 3))
    F = np.empty((3, 3))
    E = 0.0
    V = 0.0
    v = 0.0
    for q in range(dN.shape[0]):
        wd = w[q] * _gradients(Xe, dN[q], dNdX)
        _deformation_gradient(ue, dNdX, F)
        if mean_dil:
            J = (F[0, 0] * (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1])
                 - F[0, 1] * (F[1, 0] * F[2, 2] - F[1, 2] * F[2, 0])
                 + F[0, 2] * (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]))
            E += wd * material.energy(F, mu, 0.0, g)
            V += wd
            v += wd * J
        else:
            E += wd * material.energy(F, mu, K, g)
    if mean_dil:
        Jb = v / V
        E += V * 0.5 * K * (Jb / g - 1.0) ** 2
    return E


@njit(cache=True)
def _add_gradient_term(S, dNdX, c, out):
    """out[a, i] += c sum_J S_iJ dN_aJ: the residual (S = P, c = w_q) or dv (S = G, c = w_q J)."""
    for a in range(dNdX.shape[0]):
        for i in range(3):
            s = 0.0
            for Jj in range(3):
                s += S[i, Jj] * dNdX[a, Jj]
            out[a, i] += c * s


@njit(cache=True)
def _add_material_tangent(A, dNdX, wd, T, Ke):
    """Upper block triangle (b >= a) of Ke += wd A_iJkL dN_aJ dN_bL; T (npe, 3, 3, 3) is scratch."""
    npe = dNdX.shape[0]
    # T[a, i, k, L] = sum_J dN_aJ A_iJkL
    for a in range(npe):
        d0 = dNdX[a, 0]
        d1 = dNdX[a, 1]
        d2 = dNdX[a, 2]
        for i in range(3):
            for k in range(3):
                for L in range(3):
                    T[a, i, k, L] = d0 * A[i, 0, k, L] + d1 * A[i, 1, k, L] + d2 * A[i, 2, k, L]
    for a in range(npe):
        for b in range(a, npe):
            e0 = wd * dNdX[b, 0]
            e1 = wd * dNdX[b, 1]
            e2 = wd * dNdX[b, 2]
            for i in range(3):
                for k in range(3):
                    Ke[a, b, i, k] += T[a, i, k, 0] * e0 + T[a, i, k, 1] * e1 + T[a, i, k, 2] * e2


@njit(cache=True)
def _add_geometric_volume_tangent(Xe, ue, dN, w, Up, dNdX, F, G, Ke):
    """Upper block triangle of the geometric volume term U' sum_q w J (G_iJ G_kL - G_iL G_kJ) dN_aJ dN_bL
    = U' sum_q w J (gd_ai gd_bk - gd_bi gd_ak), gd_ai = G_iJ dN_aJ (a second pass over the points)."""
    npe = Xe.shape[0]
    gd = np.empty((npe, 3))
    for q in range(dN.shape[0]):
        wd = w[q] * _gradients(Xe, dN[q], dNdX)
        _deformation_gradient(ue, dNdX, F)
        J = material._det_inv_t(F, G)
        c = Up * wd * J
        for a in range(npe):
            for i in range(3):
                gd[a, i] = G[i, 0] * dNdX[a, 0] + G[i, 1] * dNdX[a, 1] + G[i, 2] * dNdX[a, 2]
        for a in range(npe):
            for b in range(a, npe):
                for i in range(3):
                    for k in range(3):
                        Ke[a, b, i, k] += c * (gd[a, i] * gd[b, k] - gd[b, i] * gd[a, k])


@njit(cache=True)
def _add_rank_one(c, dv, Ke):
    """Upper block triangle of Ke += c dv_ai dv_bk (c = U''(Jbar) / V)."""
    npe = dv.shape[0]
    for a in range(npe):
        for b in range(a, npe):
            for i in range(3):
                for k in range(3):
                    Ke[a, b, i, k] += c * dv[a, i] * dv[b, k]


@njit(cache=True)
def _mirror_upper(Ke):
    """Ke[b, a, k, i] = Ke[a, b, i, k] for b > a (the tangent is symmetric)."""
    npe = Ke.shape[0]
    for a in range(npe):
        for b in range(a + 1, npe):
            for i in range(3):
                for k in range(3):
                    Ke[b, a, k, i] = Ke[a, b, i, k]


@njit(cache=True)
def _mean_dilatation_terms(Xe, ue, dN, w, K, g, V, v, dv, want_K, Re, Ke, dNdX, F, G):
    """The volumetric part V U(Jbar) of the mean-dilatation element: adds U' dv to Re and (want_K)
    its tangent to the upper block triangle of Ke; returns V U(Jbar) (module docstring)."""
    Jb = v / V
    Up = K / g * (Jb / g - 1.0)
    Upp = K / (g * g)
    E = V * 0.5 * K * (Jb / g - 1.0) ** 2
    npe = Xe.shape[0]
    for a in range(npe):
        for i in range(3):
            Re[a, i] += Up * dv[a, i]
    if want_K:
        _add_geometric_volume_tangent(Xe, ue, dN, w, Up, dNdX, F, G, Ke)
        _add_rank_one(Upp / V, dv, Ke)
    return E


@njit(cache=True)
def element_kernel(Xe, ue, dN, w, mu, K, g, mean_dil, want_K, Re, Ke):
    """Residual Re (npe, 3) and, if want_K, tangent Ke (npe, npe, 3, 3) [a, b, i, k]; returns the energy.

    Equations in the module docstring.  Ke is symmetric: Ke[a, b, i, k] = Ke[b, a, k, i].
    Without want_K, Ke is not touched (only the stress is evaluated).
    """
    npe = Xe.shape[0]
    dNdX = np.empty((npe, 3))
    F = np.empty((3, 3))
    G = np.empty((3, 3))
    P = np.empty((3, 3))
    A = np.empty((3, 3, 3, 3))
    T = np.empty((npe, 3, 3, 3))
    dv = np.zeros((npe, 3))
    Re[:] = 0.0
    if want_K:
        Ke[:] = 0.0
    Kq = 0.0 if mean_dil else K
    E = 0.0
    V = 0.0
    v = 0.0
    for q in range(dN.shape[0]):
        wd = w[q] * _gradients(Xe, dN[q], dNdX)
        _deformation_gradient(ue, dNdX, F)
        if want_K:
            E += wd * material.stress_tangent(F, mu, Kq, g, P, A)
        else:
            E += wd * material.stress(F, mu, Kq, g, P)
        if mean_dil:
            J = material._det_inv_t(F, G)
            V += wd
            v += wd * J
            _add_gradient_term(G, dNdX, wd * J, dv)  # dv_ai = d v / d u_ai
        _add_gradient_term(P, dNdX, wd, Re)
        if want_K:
            _add_material_tangent(A, dNdX, wd, T, Ke)
    if mean_dil:
        E += _mean_dilatation_terms(Xe, ue, dN, w, K, g, V, v, dv, want_K, Re, Ke, dNdX, F, G)
    if want_K:
        _mirror_upper(Ke)
    return E
