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
    energies = []
    m.progress = lambda label, info, E, res: energies.append(E)
    r = m.run()
    snap = r.snapshots[0]
    assert snap.info["stop"] == "flat"
    assert np.sqrt(np.mean((snap.w - snap.w.mean()) ** 2)) < 1e-6
    assert np.all(np.diff(energies) <= 1e-12 * np.abs(energies[:-1]) + 1e-30)


@pytest.mark.parametrize("accelerate", [True, False])
@pytest.mark.parametrize("mu_ratio", [10, 1000, pytest.param(5, marks=pytest.mark.slow), pytest.param(100, marks=pytest.mark.slow)])
def test_wrinkles_at_theory_wavelength_above_onset(mu_ratio, accelerate):
    s, _, lam = scene_at(mu_ratio, 1.05, extra=[f"reduced.accelerate={str(accelerate).lower()}"])
    m = ReducedModel(s)
    energies = []
    m.progress = lambda label, info, E, res: energies.append(E)
    r = m.run()
    d = r.summary()["snapshots"][0]
    assert d["stop"] == "steady"
    assert d["amplitude_rms"] > 0.05
    assert d["energy"] < 0
    assert d["wavelength"] == pytest.approx(lam, rel=0.03)
    assert np.all(np.diff(energies) <= 1e-12 * np.abs(energies[:-1]) + 1e-30)
