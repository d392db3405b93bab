"""Cubic coefficient C3 at onset (weakly nonlinear triad energy), exact in k h."""

import math

import numpy as np
import pytest

from wrinkletk import material, theory, theory_cubic


@pytest.mark.parametrize("mu_ratio,expected", [(5.0, 0.346), (10.0, 0.316), (100.0, 0.265), (1000.0, 0.253)])
def test_incompressible_limit_matches_independent_exact_values(mu_ratio, expected):
    """K/mu -> inf reproduces the exact incompressible bilayer values (pressure formulation,
    shared/notes/reduced_model.md Sec. 4.2, 'C3, top-surface a', quoted to 3 decimals)."""
    c3 = theory_cubic.cubic_coefficient(mu_ratio, K_over_mu=1e4, energy_per="expanded")
    assert c3 == pytest.approx(expected, abs=0.0015)


def test_thin_film_limit_incompressible_is_one_quarter():
    c3 = theory_cubic.cubic_coefficient(1e5, K_over_mu=1e4, energy_per="expanded")
    assert c3 == pytest.approx(0.25, abs=1e-3)


def test_compressible_values_positive_and_growing_as_ratio_falls():
    """K/mu = 20: dents favoured (C3 > 0) at every ratio, more strongly at small ratios."""
    vals = [theory_cubic.cubic_coefficient(r) for r in (1000.0, 100.0, 10.0, 5.0)]
    assert all(v > 0 for v in vals)
    assert all(b > a for a, b in zip(vals, vals[1:]))
    # compressibility weakens the symmetry breaking (C3 smaller than incompressible)
    assert vals[2] < theory_cubic.cubic_coefficient(10.0, K_over_mu=1e4)


def test_third_variation_matches_odd_part_of_energy():
    """Independent of the tangent: C3 from the odd part of the strain energy along the triad,
    Pi(A) - Pi(-A) = 2 Pi_3 A^3 + O(A^5), Richardson-extrapolated in A."""
    mu_ratio, kom = 10.0, 20.0
    o = theory.onset(mu_ratio, kom)
    k = o.k_c
    z, wz = theory_cubic._z_rule(k, math.inf, n=12)
    s, d = theory_cubic._mode_profiles(o, z)
    st = theory.homogeneous_state(o.eps_c, mu_ratio, kom)
    lam = 2 * math.pi / k
    nx, ny = 16, 8
    X, Y = np.meshgrid(np.arange(nx) * 2 * lam / nx, np.arange(ny) * 2 * lam / math.sqrt(3) / ny, indexing="ij")
    dirs = [(1.0, 0.0), (-0.5, math.sqrt(3) / 2), (-0.5, -math.sqrt(3) / 2)]

    def odd_energy(A):
        tot = 0.0
        for iz in range(len(z)):
            a, b, da, db = s[iz, 0], s[iz, 1], d[iz, 0], d[iz, 1]
            if z[iz] >= 0:
                F0, mu, K, g = np.diag([1.0, 1.0, st.l]), st.mu_f, st.K_f, st.g
            else:
                F0, mu, K, g = np.eye(3), 1.0, kom, 1.0
            acc = 0.0
            for ix in range(nx):
                for iy in range(ny):
                    H = np.zeros((3, 3))
                    for ex, ey in dirs:
                        phi = k * (ex * X[ix, iy] + ey * Y[ix, iy])
                        e = np.array([ex, ey, 0.0])
                        H[:, :2] += np.outer(a * k * math.cos(phi) * e - [0, 0, b * k * math.sin(phi)], e[:2])
                        H[:2, 2] += da * math.sin(phi) * e[:2]
                        H[2, 2] += db * math.cos(phi)
                    acc += (material.energy(F0 + A * H, mu, K, g) - material.energy(F0 - A * H, mu, K, g))
            tot += wz[iz] * acc / (nx * ny)
        return tot / (2 * A ** 3)

    c1, c2 = odd_energy(0.02), odd_energy(0.01)
    c3_energy = (4 * c2 - c1) / 3 / (k * k)  # removes the A^2 error of the A^5 term
    c3_tangent = theory_cubic.cubic_coefficient(mu_ratio, kom)
    assert c3_energy == pytest.approx(c3_tangent, rel=1e-6)
