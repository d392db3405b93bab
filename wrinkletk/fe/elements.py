"""Hexahedral elements: shape functions, Gauss rules and the element kernel (total Lagrangian).

Shape functions on the reference cube [-1, 1]^3 (node order of :mod:`wrinkletk.fe.mesh`,
VTK = ABAQUS), e.g. Zienkiewicz, Taylor & Zhu, *The Finite Element Method*, Vol. 1, Sec. 6.5:

- hex8 (trilinear):  N_a = 1/8 (1 + xi xi_a)(1 + eta eta_a)(1 + zeta zeta_a)
- hex20 (serendipity):
    corners:          N_a = 1/8 (1 + xi xi_a)(1 + eta eta_a)(1 + zeta zeta_a)(xi xi_a + eta eta_a + zeta zeta_a - 2)
    mid-edge xi_a=0:  N_a = 1/4 (1 - xi^2)(1 + eta eta_a)(1 + zeta zeta_a)   (and cyclically)

Rules: "hex20" = 3x3x3 Gauss (ABAQUS C3D20, the paper's element), "hex20r" = 2x2x2
(C3D20R), "hex8" = 2x2x2 full integration, "hex8fbar" = 2x2x2 with the volume-averaged
F-bar / mean-dilatation treatment of the volumetric energy (below).

Element energy, residual and tangent (total Lagrangian; u nodal displacements,
F = I + sum_a u_a (x) dN_a/dX, w_q the Gauss weights times det dX/dxi):

    E   = sum_q w_q W(F_q)
    R_ai = dE/du_ai = sum_q w_q P_iJ dN_a/dX_J
    K_aibk = sum_q w_q A_iJkL dN_a/dX_J dN_b/dX_L

with P, A = dP/dF from :func:`wrinkletk.material.stress_tangent` (paper Eq. 1-2).

Mean dilatation (Simo, Taylor & Pister, CMAME 51 (1985) 177; de Souza Neto et al.,
IJSS 33 (1996) 3277, F-bar with F_bar = (Jbar/J)^(1/3) F and Jbar = v/V the element
volume ratio).  Because the isochoric part of W is invariant under F -> alpha F,
W(F_bar) = W_iso(F) + U(Jbar) with U(J) = K/2 (J/g - 1)^2, so the element energy is

    E = sum_q w_q W_iso(F_q) + V U(Jbar),   V = sum_q w_q,   v = sum_q w_q J_q,  Jbar = v / V,
    R_ai  = sum_q w_q P^iso_iJ dN_aJ + U'(Jbar) dv_ai,        dv_ai = sum_q w_q J G_iJ dN_aJ
    K_aibk = sum_q w_q A^iso_iJkL dN_aJ dN_bL + U''(Jbar)/V dv_ai dv_bk
             + U'(Jbar) sum_q w_q J (G_iJ G_kL - G_iL G_kJ) dN_aJ dN_bL

(G = F^-T, U' = K/g (Jbar/g - 1), U'' = K/g^2).  It is variationally consistent: K is
symmetric and the exact second derivative of E.  It removes volumetric locking, not the
shear locking of hex8 in bending (PHYSICS.md Sec. 7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .. import material
from ..errors import InputError
from .mesh import HEX8_OFFSETS, HEX20_OFFSETS

HEX8_REF = (2 * HEX8_OFFSETS - 1).astype(np.float64)
HEX20_REF = (HEX20_OFFSETS - 1).astype(np.float64)


def gauss_legendre_3d(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Tensor-product Gauss-Legendre rule with n points per direction: (points (n^3, 3), weights)."""
    x, w = np.polynomial.legendre.leggauss(n)
    Z, Y, X = np.meshgrid(x, x, x, indexing="ij")
    WZ, WY, WX = np.meshgrid(w, w, w, indexing="ij")
    pts = np.stack((X.ravel(), Y.ravel(), Z.ravel()), axis=1)
    return pts, (WX * WY * WZ).ravel()


def shape_hex8(xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """N (npts, 8) and dN/dxi (npts, 8, 3) of the trilinear hexahedron at points xi (npts, 3)."""
    xi = np.atleast_2d(xi)
    r = HEX8_REF
    f = 1.0 + xi[:, None, :] * r[None, :, :]  # (npts, 8, 3)
    N = 0.125 * f[..., 0] * f[..., 1] * f[..., 2]
    dN = np.empty(f.shape)
    dN[..., 0] = 0.125 * r[None, :, 0] * f[..., 1] * f[..., 2]
    dN[..., 1] = 0.125 * r[None, :, 1] * f[..., 0] * f[..., 2]
    dN[..., 2] = 0.125 * r[None, :, 2] * f[..., 0] * f[..., 1]
    return N, dN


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


@dataclass(frozen=True)
class ElementRule:
    """An element formulation: shape-function values/derivatives at its Gauss points.

    N (nq, npe), dN (nq, npe, 3) derivatives w.r.t. the reference coordinates,
    w (nq,) Gauss weights, mean_dilatation (hex8fbar), mesh_element ("hex8"/"hex20").
    """

    name: str
    mesh_element: str
    N: np.ndarray
    dN: np.ndarray
    w: np.ndarray
    points: np.ndarray
    mean_dilatation: bool

    @property
    def npe(self) -> int:
        return self.N.shape[1]

    @property
    def nq(self) -> int:
        return self.N.shape[0]


RULES = ("hex20", "hex20r", "hex8", "hex8fbar")


def element_rule(name: str) -> ElementRule:
    """The rule for "hex20" (27 points, = C3D20), "hex20r" (8), "hex8" (8) or "hex8fbar" (8, mean dilatation)."""
    if name not in RULES:
        raise InputError(f"element = {name!r}: must be one of {', '.join(RULES)}")
    quad = name.startswith("hex20")
    n = 3 if name == "hex20" else 2
    pts, w = gauss_legendre_3d(n)
    N, dN = (shape_hex20 if quad else shape_hex8)(pts)
    return ElementRule(name=name, mesh_element="hex20" if quad else "hex8", N=np.ascontiguousarray(N),
                       dN=np.ascontiguousarray(dN), w=np.ascontiguousarray(w), points=pts,
                       mean_dilatation=(name == "hex8fbar"))


def scene_rule(fe_element: str) -> ElementRule:
    """Rule for the scene key ``fe.element``: 'hex20' -> C3D20 (27 points), 'hex8' -> F-bar hex8."""
    return element_rule({"hex20": "hex20", "hex8": "hex8fbar"}.get(fe_element, fe_element))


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
def element_kernel(Xe, ue, dN, w, mu, K, g, mean_dil, want_K, Re, Ke):
    """Residual Re (npe, 3) and, if want_K, tangent Ke (npe, npe, 3, 3) [a, b, i, k]; returns the energy.

    Equations in the module docstring.  Ke is symmetric: Ke[a, b, i, k] = Ke[b, a, k, i].
    Without want_K, Ke is not touched (only the stress is evaluated).
    """
    npe = Xe.shape[0]
    nq = dN.shape[0]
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
    for q in range(nq):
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
            # dv_ai = sum_q w_q J G_iJ dN_aJ (d v / d u_ai)
            for a in range(npe):
                for i in range(3):
                    s = 0.0
                    for Jj in range(3):
                        s += G[i, Jj] * dNdX[a, Jj]
                    dv[a, i] += wd * J * s
        for a in range(npe):
            for i in range(3):
                s = 0.0
                for Jj in range(3):
                    s += P[i, Jj] * dNdX[a, Jj]
                Re[a, i] += wd * s
        if not want_K:
            continue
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
    if mean_dil:
        Jb = v / V
        Up = K / g * (Jb / g - 1.0)
        Upp = K / (g * g)
        E += V * 0.5 * K * (Jb / g - 1.0) ** 2
        for a in range(npe):
            for i in range(3):
                Re[a, i] += Up * dv[a, i]
        if not want_K:
            return E
        # geometric volume term U' sum_q w J (G_iJ G_kL - G_iL G_kJ) dN_aJ dN_bL
        #   = U' sum_q w J (gd_ai gd_bk - gd_bi gd_ak),  gd_ai = G_iJ dN_aJ  (second pass)
        gd = np.empty((npe, 3))
        for q in range(nq):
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
        for a in range(npe):
            for b in range(a, npe):
                for i in range(3):
                    for k in range(3):
                        Ke[a, b, i, k] += Upp / V * dv[a, i] * dv[b, k]
    if not want_K:
        return E
    # mirror the upper block triangle
    for a in range(npe):
        for b in range(a + 1, npe):
            for i in range(3):
                for k in range(3):
                    Ke[b, a, k, i] = Ke[a, b, i, k]
    return E
