"""Reduced model dynamics: energy decrease, noise decay below onset, wrinkling at the theory wavelength above."""

import math

import numpy as np
import pytest

from wrinkletk.reduced import onset as onset_link
from wrinkletk.reduced.model import ReducedModel
from wrinkletk.scene import Scene


def scene_at(mu_ratio, factor, n_lambda=8, ppw=10, extra=(), energy_per="expanded"):
    eps_c, k_c, _ = onset_link.onset(float(mu_ratio), 20.0, math.inf, energy_per)
    lam = 2 * math.pi / k_c
    L = n_lambda * lam
    s = Scene.default().with_overrides([
        f"material.mu_ratio={mu_ratio}", f"material.energy_per='{energy_per}'", f"geometry.Lx={L}", f"geometry.Ly={L}",
        f"loading.eps_p=[{factor * eps_c}]", f"reduced.points_per_wavelength={ppw}",
        "reduced.cubic='off'", *extra])
    return s, eps_c, lam


@pytest.mark.parametrize("mu_ratio", [10, 1000, pytest.param(5, marks=pytest.mark.slow), pytest.param(100, marks=pytest.mark.slow)])
def test_noise_decays_below_onset(mu_ratio):
    s, _, _ = scene_at(mu_ratio, 0.95)
    m = ReducedModel(s)
    energies = {}
    m.progress = lambda label, info, E, res: energies.setdefault(label, []).append(E)
    r = m.run()
    snap = r.snapshots[0]
    assert snap.info["stop"] == "flat"
    assert np.sqrt(np.mean((snap.w - snap.w.mean()) ** 2)) < 1e-6
    assert_non_increasing(energies)


def assert_non_increasing(energies):
    """Energy non-increasing in every relaxation (coarse start and fine grid are separate energies)."""
    assert energies
    for e in energies.values():
        assert np.all(np.diff(e) <= 1e-12 * np.abs(e[:-1]) + 1e-30)


@pytest.mark.parametrize("accelerate,coarse", [(True, 8), (False, 0)])
@pytest.mark.parametrize("mu_ratio", [10, 1000, pytest.param(5, marks=pytest.mark.slow), pytest.param(100, marks=pytest.mark.slow)])
def test_wrinkles_at_theory_wavelength_above_onset(mu_ratio, accelerate, coarse):
    s, _, lam = scene_at(mu_ratio, 1.05, extra=[f"reduced.accelerate={str(accelerate).lower()}",
                                                f"reduced.coarse_ppw={coarse}"])
    m = ReducedModel(s)
    energies = {}
    m.progress = lambda label, info, E, res: energies.setdefault(label, []).append(E)
    r = m.run()
    d = r.summary()["snapshots"][0]
    assert d["stop"] == "steady"
    assert d["amplitude_rms"] > 0.05
    assert d["energy"] < 0
    assert d["wavelength"] == pytest.approx(lam, rel=0.03)
    assert_non_increasing(energies)


def test_initial_noise_is_the_same_field_at_every_resolution():
    fields = []
    for ppw in (8, 12):
        s, _, lam = scene_at(10, 1.05, ppw=ppw)
        m = ReducedModel(s)
        wh = m.initial_state()
        w = m.grid.inverse(wh)
        assert np.sqrt(np.mean(w ** 2)) == pytest.approx(0.01, rel=1e-12)
        # the coarse grid's points are a subset only if the sizes divide; compare spectra instead
        fields.append((m.grid, wh))
    (g1, a), (g2, b) = fields
    kx1, ky1 = g1.KX[g1.mask], g1.KY[g1.mask]
    a1 = a[g1.mask]
    lookup = {(round(x, 9), round(y, 9)): v for x, y, v in zip(g2.KX[g2.mask], g2.KY[g2.mask], b[g2.mask])}
    common = [(v, lookup[(round(x, 9), round(y, 9))]) for x, y, v in zip(kx1, ky1, a1)
              if (round(x, 9), round(y, 9)) in lookup and abs(v) > 0]
    assert len(common) > 100
    assert np.allclose([p for p, _ in common], [q for _, q in common], rtol=1e-12, atol=1e-16)
