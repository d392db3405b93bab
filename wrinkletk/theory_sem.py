"""Independent check of the exact onset: spectral elements in Z (docs/physics.md, "Exact onset theory").

Second method for :mod:`wrinkletk.theory`.  Instead of transfer matrices it
discretises the second variation of the total energy about the homogeneous
confined state.  For u_x = a(Z) sin(kX), u_z = b(Z) cos(kX) the X-average of
(1/2) A_iJkL u_i,J u_k,L is (orthotropic base state, 1 = x, 3 = z)::

    q = 1/4 [ A1111 k^2 a^2 + 2 A1133 k a b' + A3333 b'^2
            + A1313 a'^2 - 2 A1331 k a' b + A3131 k^2 b^2 ]

Integrated over the film (0 < Z < 1) and the substrate (-H < Z < 0) with
Gauss-Lobatto-Legendre spectral elements of order p, this gives a symmetric
stiffness K(eps_p, k); the top is traction free (natural), the bottom a roller
(b = 0).  A half-space is truncated at k H = ``k_depth`` (default 30: its effect is
~exp(-60)).  The flat state loses stability where the smallest eigenvalue of K
crosses zero; the minimum over k of that eps_p is the onset.  Only the incremental
moduli A (from :mod:`wrinkletk.material`, checked there against finite
differences) and the homogeneous state are shared with :mod:`wrinkletk.theory`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.polynomial import legendre
from scipy.linalg import eig_banded
from scipy.optimize import brentq, minimize_scalar

from . import material
from .theory import classical_onset, homogeneous_state


def _gll(p: int) -> np.ndarray:
    """Gauss-Lobatto-Legendre nodes on [-1, 1] (p + 1 of them)."""
    interior = legendre.Legendre.basis(p).deriv().roots()
    return np.concatenate([[-1.0], np.sort(interior.real), [1.0]])


def _basis(p: int, nq: int):
    """Nodal Lagrange basis on GLL nodes: values and derivatives at nq Gauss points."""
    xi = _gll(p)
    xq, wq = legendre.leggauss(nq)
    V = legendre.legvander(xi, p)  # V[i, m] = P_m(xi_i)
    C = np.linalg.inv(V)  # l_j(x) = sum_m C[m, j] P_m(x)
    N = legendre.legvander(xq, p) @ C
    dV = np.stack([legendre.Legendre.basis(m).deriv()(xq) for m in range(p + 1)], axis=1)
    dN = dV @ C
    return xq, wq, N, dN


def _mesh(depth: float, k: float, k_depth: float, n_film: int, n_sub: int, ratio: float):
    """Element end points: uniform in the film, geometric in the substrate (fine at the interface)."""
    H = depth if math.isfinite(depth) else k_depth / k
    film = np.linspace(0.0, 1.0, n_film + 1)
    w = ratio ** np.arange(n_sub)
    sizes = H * w / w.sum()
    sub = -np.concatenate([[0.0], np.cumsum(sizes)])[::-1]
    sub[0] = -H
    return np.concatenate([sub[:-1], film])  # increasing, interface at index n_sub


def stiffness(eps_p: float, k: float, mu_ratio: float, K_over_mu: float = 20.0, depth: float = math.inf,
              energy_per: str = "expanded", p: int = 10, n_film: int = 2, n_sub: int = 10,
              ratio: float = 1.6, k_depth: float = 30.0) -> np.ndarray:
    """Symmetric stiffness of the incremental plane-strain problem (roller DOF removed)."""
    st = homogeneous_state(eps_p, mu_ratio, K_over_mu, energy_per)
    _, Af = material.tangent(np.diag([1.0, 1.0, st.l]), st.mu_f, st.K_f, st.g)
    _, As = material.tangent(np.eye(3), 1.0, K_over_mu, 1.0)
    ends = _mesh(depth, k, k_depth, n_film, n_sub, ratio)
    ne = len(ends) - 1
    xq, wq, N, dN = _basis(p, p + 2)
    ndof_nodes = ne * p + 1
    Kg = np.zeros((2 * ndof_nodes, 2 * ndof_nodes))
    for e in range(ne):
        A = Af if e >= n_sub else As
        a1111, a1133, a3333 = A[0, 0, 0, 0], A[0, 0, 2, 2], A[2, 2, 2, 2]
        a1313, a1331, a3131 = A[0, 2, 0, 2], A[0, 2, 2, 0], A[2, 0, 2, 0]
        jac = 0.5 * (ends[e + 1] - ends[e])
        w = wq * jac
        Nd = dN / jac
        NN = (N * w[:, None]).T @ N
        DD = (Nd * w[:, None]).T @ Nd
        ND = (N * w[:, None]).T @ Nd  # int N_i N_j'
        Kaa = a1111 * k * k * NN + a1313 * DD
        Kbb = a3333 * DD + a3131 * k * k * NN
        Kab = a1133 * k * ND - a1331 * k * ND.T
        idx = np.arange(e * p, e * p + p + 1)
        ia, ib = 2 * idx, 2 * idx + 1
        Kg[np.ix_(ia, ia)] += Kaa
        Kg[np.ix_(ib, ib)] += Kbb
        Kg[np.ix_(ia, ib)] += Kab
        Kg[np.ix_(ib, ia)] += Kab.T
    keep = np.ones(2 * ndof_nodes, bool)
    keep[1] = False  # roller bottom: b = 0 at the first node
    return Kg[np.ix_(keep, keep)]


def smallest_eigenvalue(eps_p, k, mu_ratio, K_over_mu=20.0, depth=math.inf, energy_per="expanded", **mesh) -> float:
    """Smallest eigenvalue of the stiffness with unit diagonal scaling (sign = stability)."""
    K = stiffness(eps_p, k, mu_ratio, K_over_mu, depth, energy_per, **mesh)
    d = 1.0 / np.sqrt(np.diag(K))
    Ks = d[:, None] * K * d[None, :]
    # K is banded (nodes of one element couple): store its upper band for LAPACK
    rows, cols = np.nonzero(Ks)
    bw = int(np.max(cols - rows))
    n = Ks.shape[0]
    band = np.zeros((bw + 1, n))
    for off in range(bw + 1):
        band[bw - off, off:] = np.diagonal(Ks, off)
    return float(eig_banded(band, eigvals_only=True, select="i", select_range=(0, 0))[0])


def neutral_curve(k, mu_ratio, K_over_mu=20.0, depth=math.inf, energy_per="expanded", **mesh) -> float:
    """Smallest eps_p at which the stiffness of wave number k becomes singular."""
    def f(e):
        return smallest_eigenvalue(e, k, mu_ratio, K_over_mu, depth, energy_per, **mesh)

    e = 1e-6
    if not f(e) > 0:
        raise RuntimeError("flat state unstable at eps_p = 1e-6")
    guess = 0.5 * classical_onset(mu_ratio, K_over_mu, energy_per)[0]
    if f(guess) > 0:
        e = guess
    while e < 2.0:
        e2 = e * 1.12
        if f(e2) <= 0:
            return brentq(f, e, e2, xtol=1e-15, rtol=1e-13)
        e = e2
    return math.inf


def onset(mu_ratio, K_over_mu=20.0, depth=math.inf, energy_per="expanded", **mesh) -> tuple[float, float]:
    """(eps_c, k_c) by minimising the spectral-element neutral curve over k."""
    _, lam = classical_onset(mu_ratio, K_over_mu, energy_per)
    k0 = 2.0 * math.pi / lam
    grid = np.log(k0) + np.linspace(math.log(0.3), math.log(3.0), 9)
    vals = [neutral_curve(math.exp(x), mu_ratio, K_over_mu, depth, energy_per, **mesh) for x in grid]
    i = int(np.argmin(vals))
    res = minimize_scalar(lambda x: neutral_curve(math.exp(x), mu_ratio, K_over_mu, depth, energy_per, **mesh),
                          bounds=(grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]), method="bounded",
                          options={"xatol": 1e-8})
    return float(res.fun), math.exp(res.x)
