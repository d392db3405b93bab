"""Permanent (stress-free) imperfection w0 of the reduced model and the ReducedModel(imperfection=) API.

Energy: strains measured from the imperfect shape (wrinkletk.reduced.energy, "Permanent
imperfection"); below onset each mode settles at w^ = w0^ L_stiff / L = w0^ / (1 - N0/N_n(k)).
"""

import math

import numpy as np
import pytest

from wrinkletk.errors import InputError
from wrinkletk.reduced import onset as onset_link
from wrinkletk.reduced.energy import Material, ReducedEnergy
from wrinkletk.reduced.grid import Grid
from wrinkletk.reduced.model import ReducedModel, grid_shape
from wrinkletk.results import describe
from wrinkletk.scene import Scene

from test_reduced_energy import CASES, real_random


@pytest.mark.parametrize("mat,C3,eps,Eyy", CASES)
def test_gradient_with_permanent_imperfection_matches_finite_differences(mat, C3, eps, Eyy):
    g = Grid(41.0, 37.0, 48, 40)
    en = ReducedEnergy(g, mat, C3=C3)
    en.set_load(eps, 0.0, Eyy)
    rng = np.random.default_rng(2)
    en.set_imperfection(real_random(g, rng, 0.3))
    wh = real_random(g, rng, 0.4)
    E, G = en.energy_gradient(wh)
    v = real_random(g, rng, 1.0)
    s = 1e-4
    fd = (en.energy(wh + s * v) - en.energy(wh - s * v)) / (2 * s)
    assert fd == pytest.approx(g.mean_product(G, v), rel=1e-6)


@pytest.mark.parametrize("mat,C3,eps,Eyy", CASES[1:3])
def test_fused_kernels_equal_numpy_reference_with_imperfection(mat, C3, eps, Eyy):
    g = Grid(41.0, 37.0, 48, 40)
    en = ReducedEnergy(g, mat, C3=C3)
    en.set_load(eps, 0.0, Eyy)
    rng = np.random.default_rng(6)
    en.set_imperfection(real_random(g, rng, 0.3))
    wh = real_random(g, rng, 0.4)
    E1, G1 = en.energy_gradient(wh)
    E2, G2 = en._energy_gradient_numpy(wh)
    assert E1 == pytest.approx(E2, rel=1e-12)
    assert np.allclose(G1, G2, rtol=1e-12, atol=1e-14 * np.abs(G2).max())


def test_imperfect_shape_is_stress_free_and_pushed_only_by_the_prestress():
    """E[w0] = 0 (the flat-state energy) and G[w0] = k.N0.k w0^ exactly (N = N0, u = 0, v = 0)."""
    g = Grid(40.0, 36.0, 40, 36)
    en = ReducedEnergy(g, Material(10.0, 20.0, 15.0, "expanded"), C3=0.3)
    en.set_load(0.07, 0.0, 0.02)
    w0 = real_random(g, np.random.default_rng(7), 0.2)
    E_free, _ = en.energy_gradient(w0)
    en.set_imperfection(w0)
    E, G = en.energy_gradient(w0)
    assert E_free < -1e-4 or E_free > 1e-4  # without w0 the same shape costs/gains energy
    assert abs(E) < 1e-15
    N = en.N0ab
    kNk = g.KX ** 2 * N[0, 0] + 2 * g.KX * g.KY * N[0, 1] + g.KY ** 2 * N[1, 1]
    ref = np.where(g.mask, kNk * w0, 0.0)
    assert np.allclose(G, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())
    en.set_imperfection(None)
    assert en.energy(w0) == pytest.approx(E_free, rel=1e-14)


def scene_at(factor, kind="permanent", amp=1e-4, ppw=8, n_lambda=8, extra=()):
    eps_c, k_c, _ = onset_link.onset(10.0, 20.0, math.inf, "expanded")
    L = n_lambda * 2 * math.pi / k_c
    eps = factor if isinstance(factor, list) else [factor]
    s = Scene.default().with_overrides([
        f"geometry.Lx={L}", f"geometry.Ly={L}", f"loading.eps_p={[e * eps_c for e in eps]}",
        f"reduced.points_per_wavelength={ppw}", f"imperfection.kind='{kind}'",
        f"imperfection.amplitude={amp}", "imperfection.seed=3", *extra])
    return s, eps_c, k_c


@pytest.mark.parametrize("factor", [0.6, 0.9])
def test_below_onset_each_mode_is_the_amplified_imperfection(factor):
    """Linear law per mode.  The deviation is of relative order the amplitude a (cubic energy terms:
    C3 and the cross term of the Kxz-driven in-plane strain with grad w grad w; measured 2.5 a at
    0.6 eps_c and 32 a at 0.9 eps_c, a = 1e-4 .. 1e-8), so a = 1e-8 here."""
    s, eps_c, k_c = scene_at(factor, amp=1e-8, extra=["reduced.rtol=1e-10"])
    m = ReducedModel(s)
    r = m.run()
    snap = r.snapshots[0]
    assert snap.info["stop"] == "steady"
    g, en = m.grid, m.energy
    wh = np.where(g.mask, g.forward(snap.w), 0.0)
    pred = np.where(g.mask, en.L_stiff / np.where(g.mask, en.L, 1.0) * m.w0h, 0.0)
    big = np.abs(m.w0h) > 1e-3 * np.abs(m.w0h).max()
    err = np.abs(wh - pred)[big] / np.abs(pred)[big]
    assert err.max() < 2e-6
    # equibiaxial: L_stiff / L = 1 / (1 - N0 / N_n(k)); the largest factor is at the resolved
    # mode nearest k_c and exceeds 1 / (1 - factor)'s order (> 1 always, unbounded as factor -> 1)
    fac = np.abs(wh[big] / m.w0h[big])
    assert fac.min() > 1.0
    Nn = en.L_stiff[big] / g.K2[big]
    assert np.allclose(fac, 1.0 / (1.0 - en.N0 / Nn), rtol=1e-5)
    kmax = g.K[big][np.argmax(fac)]
    assert abs(kmax - k_c) < 0.1 * k_c


def test_above_onset_the_pattern_grows_from_the_permanent_imperfection():
    """A single permanent stripe mode near k_c at 1.05 eps_c (cubic term off: the up-down symmetric
    energy) grows, in its phase, into the checkerboard: under equibiaxial compression straight
    stripes are never stable and the square pattern is selected (Audoly & Boudaoud, J. Mech. Phys.
    Solids 56 (2008) 2401, Part I).  Both schemes at the defect-count tolerance reach the same
    squares, the imperfection's mode their largest part.  (The stripes grown first are a saddle:
    the semi-implicit flow can stop on them at rtol 1e-4, 3 % higher in energy; docs/physics.md.)"""
    energies = {}
    for scheme in ("lbfgs", "semi_implicit"):
        s, eps_c, k_c = scene_at(1.05, extra=["reduced.cubic='off'", "reduced.rtol=1e-6", f"reduced.scheme={scheme}"])
        ny, nx = grid_shape(s)
        L = float(s.geometry.Lx)
        x = np.arange(nx) * L / nx
        w0 = 1e-3 * np.cos(2 * math.pi * 8 * x / L)[None, :] * np.ones((ny, 1))  # 8 wavelengths in the box
        w0 = w0 + 1e-5 * np.random.default_rng(0).standard_normal((ny, nx))
        snap = ReducedModel(s, imperfection=w0).run().snapshots[0]
        assert snap.info["stop"] == "steady"
        assert describe(snap.w, snap.x, snap.y, True)["pattern"] == "squares"
        w = snap.w - snap.w.mean()
        rms = float(np.sqrt(np.mean(w ** 2)))
        assert rms > 30 * 1e-3 / math.sqrt(2)
        corr = float(np.mean(w * w0)) / (rms * float(np.sqrt(np.mean(w0 ** 2))))
        assert 0.75 < corr < 0.95  # in phase, and not the stripes alone (corr 1)
        energies[scheme] = snap.energy
    assert energies["lbfgs"] == pytest.approx(energies["semi_implicit"], rel=1e-6)
    # the same load with kind = "initial" and no imperfection in the energy also wrinkles, but the
    # permanent one leaves a memory: at 0.9 eps_c 'initial' decays to flat, 'permanent' does not
    s2, _, _ = scene_at(0.9, kind="initial", amp=1e-3)
    assert ReducedModel(s2).run().snapshots[0].info["stop"] == "flat"
    s3, _, _ = scene_at(0.9, kind="permanent", amp=1e-3)
    d = ReducedModel(s3).run().summary()["snapshots"][0]
    assert d["stop"] == "steady" and d["amplitude_rms"] > 1e-3


def test_given_imperfection_replaces_the_seeded_noise():
    """The seeded noise given as an imperfection array is the same run (the semi-implicit flow repeats a
    run to round-off; L-BFGS amplifies a 1e-15 input difference to ~1e-7, docs/physics.md)."""
    s, _, _ = scene_at(1.05, kind="initial", amp=0.01, extra=["reduced.scheme=semi_implicit"])
    m1 = ReducedModel(s)
    w_noise = m1.grid.inverse(m1.initial_state())
    assert grid_shape(s) == w_noise.shape
    m2 = ReducedModel(s, imperfection=w_noise)
    assert np.allclose(m2.initial_state(), m1.initial_state(), rtol=0, atol=1e-15)
    r1, r2 = m1.run(), m2.run()
    assert np.allclose(r1.snapshots[0].w, r2.snapshots[0].w, rtol=0, atol=1e-12)
    assert r2.info["imperfection"]["given"] and not r1.info["imperfection"]["given"]
    m3 = ReducedModel(s, imperfection=2.0 * w_noise)  # the amplitude is the caller's
    assert m3.meta()["imperfection"]["rms"] == pytest.approx(0.02, rel=1e-9)


@pytest.mark.parametrize("bad,msg", [
    (np.zeros((10, 12)), "shape"),
    (np.zeros((64, 64), complex), "real"),
    (np.full((64, 64), np.nan), "non-finite"),
])
def test_bad_imperfection_array_is_an_input_error(bad, msg):
    s, _, _ = scene_at(1.05)
    assert grid_shape(s) == (64, 64)
    with pytest.raises(InputError, match=msg):
        ReducedModel(s, imperfection=bad)


def test_imperfection_kind_is_a_checked_scene_key():
    assert Scene.default().imperfection.kind == "initial"
    with pytest.raises(InputError, match="permanent"):
        Scene.default().with_overrides(["imperfection.kind='permanant'"])


def test_sequential_protocol_with_permanent_imperfection():
    """Both stages settle with w0 in the energy (coarse start on, steps summed over the release)."""
    s = Scene.default().with_overrides(["geometry.Lx=60", "geometry.Ly=60", "loading.protocol='sequential'",
                                        "loading.eps_p=[0.08]", "loading.stretch_y=0.008",
                                        "imperfection.kind='permanent'"])
    m = ReducedModel(s)
    assert m.coarse is not None and m.energy.w0h is not None and m.coarse[1].w0h is not None
    snaps = m.run().summary()["snapshots"]
    assert [d["stretch_y"] for d in snaps] == [0.008, 0.0]
    assert all(d["stop"] == "steady" and d["amplitude_rms"] > 0.05 for d in snaps)
    assert snaps[1]["coarse"]["steps"] >= int(s.reduced.release_steps)


def test_given_imperfection_with_lbfgs_gives_the_same_state():
    """The L-BFGS scheme from the given field equal to the seeded noise (to 1e-15): the same run
    (steps, stop) and the same state up to round-off, which the L-BFGS path (line search, pairs)
    amplifies more than the flow (measured 1.2e-7 max |dw| on this scene; validation/report/reduced/schemes.md).
    On the one-grid path (coarse_ppw 0): with the default coarse start (6 points per wavelength on
    this 8-point scene) the same two runs take the same steps and differ by 1.4e-5 (coarse_ppw 4:
    9e-12), the round-off amplified on another path (validation/report/reduced/coarse_ppw.md)."""
    s, _, _ = scene_at(1.05, kind="initial", amp=0.01, extra=("reduced.scheme=lbfgs", "reduced.coarse_ppw=0"))
    m1 = ReducedModel(s)
    m2 = ReducedModel(s, imperfection=m1.grid.inverse(m1.initial_state()))
    a, b = m1.run().snapshots[0], m2.run().snapshots[0]
    assert a.info["stop"] == b.info["stop"] == "steady" and a.info["steps"] == b.info["steps"]
    assert np.allclose(a.w, b.w, rtol=0, atol=1e-5)
    assert b.energy == pytest.approx(a.energy, rel=1e-8)
