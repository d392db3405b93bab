"""Reduced energy (wrinkletk.reduced.energy / grid): exact gradient, real-field projection, linear operator."""

import math

import numpy as np
import pytest

from wrinkletk.reduced.energy import Material, ReducedEnergy
from wrinkletk.reduced.grid import Grid, fft_friendly, size_for


def real_random(g, rng, scale=1.0):
    wh = np.where(g.mask, g.forward(scale * rng.standard_normal((g.ny, g.nx))), 0.0)
    return np.where(g.mask, g.project(wh), 0.0)


def test_fft_friendly_sizes():
    assert fft_friendly(97) == 98
    assert fft_friendly(121) == 126
    assert fft_friendly(1024) == 1024
    assert size_for(100.0, 10.0, 16.0) == 160
    for n in range(4, 400):
        m = fft_friendly(n)
        assert m >= n and m % 2 == 0


def test_forward_inverse_and_parseval():
    g = Grid(30.0, 20.0, 40, 24)
    rng = np.random.default_rng(3)
    f = rng.standard_normal((24, 40))
    h = rng.standard_normal((24, 40))
    fh, hh = g.forward(f), g.forward(h)
    assert np.allclose(g.inverse(fh), f, atol=1e-13)
    assert g.mean_product(fh, hh) == pytest.approx(float(np.mean(f * h)), rel=1e-12)


def test_projection_restores_hermitian_symmetry():
    g = Grid(30.0, 20.0, 40, 24)
    rng = np.random.default_rng(4)
    wh = rng.standard_normal(g.K.shape) + 1j * rng.standard_normal(g.K.shape)  # not a real field
    col = wh[:, 0]
    assert not np.allclose(col[1:], np.conj(col[1:][::-1]))
    p = g.project(wh)
    col = p[:, 0]
    assert np.allclose(col[1:], np.conj(col[1:][::-1]), atol=1e-14)  # ky <-> -ky conjugate pairs
    assert abs(p[0, 0].imag) < 1e-15 and abs(p[12, 0].imag) < 1e-15 and abs(p[0, -1].imag) < 1e-15
    assert np.allclose(g.project(p), p, atol=1e-14)  # idempotent


CASES = [
    (Material(10.0, 20.0, math.inf, "reference"), 0.0, 0.08, 0.0),
    (Material(10.0, 20.0, math.inf, "reference"), 0.3, 0.08, 0.05),
    (Material(100.0, 20.0, 12.0, "expanded"), 0.2, 0.02, 0.0),
    (Material(5.0, 3.0, 3.0, "reference"), -0.4, 0.15, 0.1),
]


@pytest.mark.parametrize("mat,C3,eps,Eyy", CASES)
def test_gradient_matches_finite_differences(mat, C3, eps, Eyy):
    g = Grid(41.0, 37.0, 48, 40)
    en = ReducedEnergy(g, mat, C3=C3)
    en.set_load(eps, 0.0, Eyy)
    rng = np.random.default_rng(0)
    wh = real_random(g, rng, 0.4)
    E, G = en.energy_gradient(wh)
    v = real_random(g, rng, 1.0)
    s = 1e-4
    fd = (en.energy(wh + s * v) - en.energy(wh - s * v)) / (2 * s)
    an = g.mean_product(G, v)
    assert fd == pytest.approx(an, rel=1e-6)


def test_flat_state_has_zero_energy_and_gradient():
    g = Grid(40.0, 40.0, 32, 32)
    en = ReducedEnergy(g, Material(), C3=0.3)
    en.set_load(0.08, 0.0, 0.02)
    E, G = en.energy_gradient(np.zeros(g.K.shape, complex))
    assert E == 0.0 and np.all(G == 0)


@pytest.mark.parametrize("exact", [False, True])
def test_small_mode_energy_is_the_linear_operator(exact):
    """E of w = a cos(k.x), a -> 0, equals L(k) a^2 / 4: the operator the stepper uses is that of E."""
    mat = Material(10.0, 20.0, 15.0, "reference")
    g = Grid(40.0, 30.0, 40, 30)
    en = ReducedEnergy(g, mat, C3=0.0, exact_onset=exact)
    en.set_load(0.07, 0.0, 0.03)
    for iy, ix in [(0, 3), (2, 1), (27, 4)]:
        wh = np.zeros(g.K.shape, complex)
        wh[iy, ix] = 0.5e-4
        wh = np.where(g.mask, g.project(wh), 0.0)
        a = 1e-4
        E = en.energy(wh)
        assert E == pytest.approx(en.L[iy, ix] * a * a / 4, rel=1e-6)


@pytest.mark.parametrize("mat,C3,eps,Eyy", CASES[1:3])
def test_fused_kernels_equal_the_numpy_reference(mat, C3, eps, Eyy):
    g = Grid(41.0, 37.0, 48, 40)
    en = ReducedEnergy(g, mat, C3=C3)
    en.set_load(eps, 0.0, Eyy)
    wh = real_random(g, np.random.default_rng(5), 0.4)
    E1, G1 = en.energy_gradient(wh)
    E2, G2 = en._energy_gradient_numpy(wh)
    assert E1 == pytest.approx(E2, rel=1e-12)
    assert np.allclose(G1, G2, rtol=1e-12, atol=1e-14 * np.abs(G2).max())
