"""Cubic (symmetry-breaking) energy coefficient C3 of the bilayer at onset, exact in k h.

At the onset (eps_c, k_c) of :func:`wrinkletk.theory.onset` every in-plane wave vector
of length k_c carries a critical mode.  For a resonant triad k_1 + k_2 + k_3 = 0 the
displacement u = sum_j A_j U_j(X, Z), with U_j the linear critical mode normalised to a
top-surface height cos(k_j . X), has the energy expansion (per unit area of the surface)::

    Pi = Pi_2 + Pi_3 + O(A^4),   Pi_2 = 0 at onset,
    Pi_3 = (1/6) <integral over Z of  D^3 W(F_0)[H, H, H]>_XY  =  C3 mu_s k_c^2 A_1 A_2 A_3,

with H = Grad u and F_0 the homogeneous confined state (film F_0 = diag(1, 1, l),
substrate I).  The second-order displacement does not enter Pi_3 because the first-order
field is a critical mode (delta Pi_2[u_1, .] = 0 for every variation), so Pi_3 is the
third variation of the total strain energy along the critical triad: this is the
standard weakly nonlinear (Landau) coefficient, here computed for the compressible
neo-Hookean bilayer of paper Eq. 1-2 at any modulus ratio, film thickness and energy
convention (cf. Cheewaruangroj & Biggins, Soft Matter 15 (2019) 3751, for the
incompressible bilayer; docs/physics.md, "Weakly nonlinear (cubic) theory", for values).

C3 > 0 lowers the energy of A < 0 triads: hexagonal dents (dimples) are favoured.

Method: the mode shapes a(Z), b(Z) (in-plane and normal amplitudes of the real mode
u = a sin(k.X) e_k + b cos(k.X) e_z) come from the transfer matrices of
:mod:`wrinkletk.theory` (substrate fields through its decaying Schur subspace, so that
deep fields do not pick up round-off from growing modes); D^3 W[H, H, H] is the
t-derivative of H : A(F_0 + t H) : H (4-point central difference of the closed-form
tangent of :mod:`wrinkletk.material`); the XY-average is a trapezoid rule on the
periodic rectangular triad cell (exact for these trigonometric polynomials), the
Z-integral Gauss-Legendre on graded panels (the half-space is cut at k Z = -20, where the
integrand is ~exp(-60)).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from scipy.linalg import schur

from . import material, theory


def _mode_profiles(o: theory.Onset, z: np.ndarray):
    """Critical mode state s = (a, b, t_x/k, t_z/k) and (a', b') at reference heights z."""
    mu_ratio, K_over_mu, depth, conv = o.mu_ratio, o.K_over_mu, o.depth, o.energy_per
    k = o.k_c
    st = theory.homogeneous_state(o.eps_c, mu_ratio, K_over_mu, conv)
    _, Af = material.tangent(np.diag([1.0, 1.0, st.l]), st.mu_f, st.K_f, st.g)
    _, As = material.tangent(np.eye(3), 1.0, K_over_mu, 1.0)
    Mf, Ms = theory.system_matrix(Af), theory.system_matrix(As)
    S = theory.substrate_stiffness(k, K_over_mu, depth)
    B = theory.bifurcation_matrix(o.eps_c, k, mu_ratio, K_over_mu, depth, conv, S)
    _, _, vt = np.linalg.svd(B)
    c = vt[-1]  # interface displacement (a, b) of the critical mode
    s0 = np.concatenate([c, S @ c])
    top = theory._propagator(Mf, k * 1.0, st.mu_f) @ s0
    s0, top = s0 / top[1], top / top[1]  # top-surface height b(h) = 1
    out = np.empty((len(z), 4))
    for i, zi in enumerate(z):
        if zi >= 0.0:
            out[i] = theory._propagator(Mf, k * zi, st.mu_f) @ s0
        elif math.isinf(depth) or k * depth >= theory._KH_HALF_SPACE:
            T, Z, sdim = schur(Ms, output="real", sort="rhp")
            y = np.linalg.solve(Z[0:2, :2], s0[0:2])
            out[i] = Z[:, :2] @ (theory.expm_small(T[:2, :2] * (k * zi)) @ y)
        else:
            P = theory._propagator(Ms, k * depth, 1.0)[:, [0, 3]]
            cb = np.linalg.solve(P[0:2], s0[0:2])
            out[i] = theory._propagator(Ms, k * (zi + depth), 1.0)[:, [0, 3]] @ cb
    d = np.empty((len(z), 2))
    for i, zi in enumerate(z):
        M = Mf if zi >= 0.0 else Ms
        d[i] = k * (M @ out[i])[0:2]  # d/dZ = k d/d(kZ)
    return out, d


@njit(cache=True, parallel=True)
def _third_variation(H, F0, mu, K, g, delta):
    """D^3 W(F0)[H_p, H_p, H_p] for each p, by a 4-point difference of H:A(F0 + tH):H."""
    n = H.shape[0]
    out = np.empty(n)
    for p in prange(n):
        P = np.empty((3, 3))
        A = np.empty((3, 3, 3, 3))
        F = np.empty((3, 3))
        acc = 0.0
        for step, wgt in ((2.0, -1.0), (1.0, 8.0), (-1.0, -8.0), (-2.0, 1.0)):
            for i in range(3):
                for j in range(3):
                    F[i, j] = F0[i, j] + step * delta * H[p, i, j]
            material.stress_tangent(F, mu, K, g, P, A)
            q = 0.0
            for i in range(3):
                for j in range(3):
                    for kk in range(3):
                        for L in range(3):
                            q += H[p, i, j] * A[i, j, kk, L] * H[p, kk, L]
            acc += wgt * q
        out[p] = acc / (12.0 * delta)
    return out


def _z_rule(k: float, depth: float, n: int = 16):
    """Gauss-Legendre nodes and weights: film [0, 1] and graded panels in the substrate."""
    xg, wg = np.polynomial.legendre.leggauss(n)
    H = min(depth, 20.0 / k)
    edges = -H * np.array([1.0, 0.6, 0.35, 0.2, 0.1, 0.05, 0.02, 0.0])
    panels = [(edges[i], edges[i + 1]) for i in range(len(edges) - 1)] + [(0.0, 0.5), (0.5, 1.0)]
    z, w = [], []
    for a, b in panels:
        z.append(0.5 * (b - a) * xg + 0.5 * (a + b))
        w.append(0.5 * (b - a) * wg)
    return np.concatenate(z), np.concatenate(w)


def cubic_coefficient(mu_ratio: float, K_over_mu: float = 20.0, depth: float = math.inf,
                      energy_per: str = "expanded", nxy: tuple[int, int] = (16, 8),
                      delta: float = 2e-3) -> float:
    """C3 of Pi_3 = C3 mu_s k_c^2 A1 A2 A3 (per unit area; A_j top-surface triad amplitudes)."""
    o = theory.onset(mu_ratio, K_over_mu, depth, energy_per)
    k = o.k_c
    z, wz = _z_rule(k, depth)
    s, d = _mode_profiles(o, z)
    a, b, da, db = s[:, 0], s[:, 1], d[:, 0], d[:, 1]
    # periodic rectangle of the triad k(1, 0), k(-1/2, +-sqrt3/2): 2 lambda x 2 lambda/sqrt3
    lam = 2.0 * math.pi / k
    nx, ny = nxy
    X, Y = np.meshgrid(np.arange(nx) * 2 * lam / nx, np.arange(ny) * 2 * lam / math.sqrt(3) / ny, indexing="ij")
    dirs = [(1.0, 0.0), (-0.5, math.sqrt(3) / 2), (-0.5, -math.sqrt(3) / 2)]
    npts = X.size
    ez = np.array([0.0, 0.0, 1.0])
    st = theory.homogeneous_state(o.eps_c, mu_ratio, K_over_mu, energy_per)
    total = 0.0
    for iz in range(len(z)):
        Hs = np.zeros((npts, 3, 3))
        for ex, ey in dirs:
            e = np.array([ex, ey, 0.0])
            phi = (k * (ex * X + ey * Y)).ravel()
            c, sn = np.cos(phi), np.sin(phi)
            Hs += (a[iz] * k * c)[:, None, None] * np.outer(e, e)
            Hs += (da[iz] * sn)[:, None, None] * np.outer(e, ez)
            Hs += (-b[iz] * k * sn)[:, None, None] * np.outer(ez, e)
            Hs += (db[iz] * c)[:, None, None] * np.outer(ez, ez)
        if z[iz] >= 0.0:
            F0, mu, K, g = np.diag([1.0, 1.0, st.l]), st.mu_f, st.K_f, st.g
        else:
            F0, mu, K, g = np.eye(3), 1.0, K_over_mu, 1.0
        d3 = _third_variation(Hs, F0, mu, K, g, delta)
        total += wz[iz] * d3.mean()
    return total / 6.0 / (k * k)
