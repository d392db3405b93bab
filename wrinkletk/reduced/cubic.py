"""The cubic (symmetry-breaking) coefficient C3 of the reduced energy.

E_3 = (2/3) C3 mu_s / k_c < (Lambda w)^3 >  (see :mod:`.energy`); on the critical circle a resonant
triad w = sum_j a_j cos(k_j.x) gets E_3 = C3 mu_s k_c^2 a1 a2 a3 per unit area.  C3 > 0 favours
hexagonal dents.

``auto_C3`` (the default, ``reduced.cubic = "auto"``) is the EXACT weakly nonlinear triad
coefficient of the compressible neo-Hookean bilayer at onset,
``wrinkletk.theory_cubic.cubic_coefficient`` (third variation of the total strain energy along the
critical triad, exact in k_c h, any ratio, depth and energy convention; docs/physics.md, "Weakly
nonlinear (cubic) theory").  Values
(K/mu = 20, half-space, expanded): 0.295 (r = 5), 0.264 (10), 0.205 (100), 0.189 (1000); 0.2501 for
an incompressible pair at r = 1e5 (thin-film limit 1/4).  Using it as the coefficient of the
Lambda^3 form makes the reduced model's cubic energy of a critical triad exact; off the critical
circle the Lambda^3 form is a model (translation invariant, right k -> 0 behaviour).

Independent check (derived here, :func:`thin_film_C3`): the thin-film (k_c h -> 0) value of the
substrate alone -- the cubic part of the substrate's strain energy for the linear half-space field
under a prescribed normal surface triad with zero tangential surface displacement, by quadrature of
W(I + s H) over the triad cell and depth, odd part in s by Richardson extrapolation.  It gives
0.24998 for an incompressible substrate (theory_cubic: 0.2501 at r = 1e5) but 0.1736 at K/mu = 20,
where theory_cubic tends to about 0.182 (r = 1e4: 0.1836, 1e5: 0.1819): a 5 % gap that does not
close as r grows, so the compressible bilayer keeps an O(1) contribution that the substrate-only
estimate misses (the film's or the interface's; not resolved yet).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ..theory_cubic import cubic_coefficient


@lru_cache(maxsize=32)
def thin_film_C3(K_over_mu: float, nz: int = 48, ncell: int = 24) -> float:
    """Thin-film C3 of the compressible neo-Hookean substrate (derivation in the module docstring)."""
    from ..substrate import lame_ratio

    lam = lame_ratio(K_over_mu)
    kap = (lam + 3.0) / (lam + 1.0)
    # linear half-space field for u_z(top) = cos(k.x), u_t(top) = 0, k = 1 (z < 0):
    # combination of m1 (U = e^z, W = -e^z) and m2 (U = z e^z, W = (kap - z) e^z):
    # U(0) = c1 = 0, W(0) = c2 kap = 1  ->  U = z e^z / kap, W = (kap - z) e^z / kap
    # 3D: u_a = U(z) k_a/k sin(k.x) ... for a sum of cosines w = sum cos(k_j.x):
    #   u_a = sum_j U(z) khat_ja sin(k_j.x),  u_z = sum_j W(z) cos(k_j.x)
    ks = np.array([[1.0, 0.0], [-0.5, math.sqrt(3) / 2], [-0.5, -math.sqrt(3) / 2]])
    # periodic cell of the triad: x in [0, 4 pi/sqrt3), y in [0, 4 pi) ... use lattice vectors
    a1 = np.array([2 * math.pi, 2 * math.pi / math.sqrt(3)])
    a2 = np.array([0.0, 4 * math.pi / math.sqrt(3)])
    s_ = (np.arange(ncell) + 0.5) / ncell
    S1, S2 = np.meshgrid(s_, s_, indexing="ij")
    X = S1 * a1[0] + S2 * a2[0]
    Y = S1 * a1[1] + S2 * a2[1]
    # Gauss-Laguerre in depth: int_{-inf}^0 f(z) dz = int_0^inf f(-t) dt, weight e^{-t}
    t, wt = np.polynomial.laguerre.laggauss(nz)
    W3 = 0.0
    from .. import material

    def energy_density(H, s):
        F = np.eye(3) + s * H
        J = np.linalg.det(F)
        I1 = np.einsum("...ij,...ij->...", F, F)
        return 0.5 * (J ** (-2 / 3) * I1 - 3) + 0.5 * K_over_mu * (J - 1) ** 2

    _ = material  # same energy as material.energy (paper Eq. 1) with mu = 1, g = 1
    tot = {}
    for s in (0.02, 0.01, 0.005):
        acc = 0.0
        for ti, wi in zip(t, wt):
            z = -ti
            U, dU = z * math.exp(z) / kap, (1 + z) * math.exp(z) / kap
            Wz, dW = (kap - z) * math.exp(z) / kap, (kap - z - 1) * math.exp(z) / kap
            H = np.zeros(X.shape + (3, 3))
            for k in ks:
                ph = k[0] * X + k[1] * Y
                sn, cs = np.sin(ph), np.cos(ph)
                for a in range(2):
                    H[..., a, 0] += U * k[a] * k[0] * cs
                    H[..., a, 1] += U * k[a] * k[1] * cs
                    H[..., a, 2] += dU * k[a] * sn
                H[..., 2, 0] += -Wz * k[0] * sn
                H[..., 2, 1] += -Wz * k[1] * sn
                H[..., 2, 2] += dW * cs
            odd = 0.5 * (energy_density(H, s) - energy_density(H, -s))
            acc += wi * math.exp(ti) * float(odd.mean())
        tot[s] = acc / s ** 3
    # Richardson: odd part = s^3 W3 + s^5 W5 + ...
    r1 = (4 * tot[0.01] - tot[0.02]) / 3
    r2 = (4 * tot[0.005] - tot[0.01]) / 3
    W3 = (16 * r2 - r1) / 15
    # triad with a_j = 1: E3 = C3 k^2 a1 a2 a3 (k = 1)
    W3_total = W3
    return float(W3_total)


@lru_cache(maxsize=64)
def _exact_C3(mu_ratio: float, K_over_mu: float, depth: float, energy_per: str) -> float:
    return float(cubic_coefficient(mu_ratio, K_over_mu, depth, energy_per=energy_per))


def auto_C3(mat) -> float:
    """C3 for a material (see module docstring): the exact coefficient of theory_cubic."""
    return _exact_C3(float(mat.mu_ratio), float(mat.K_over_mu), float(mat.depth), mat.energy_per)
