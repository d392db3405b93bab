"""Exact onset consistency (issue 3 item 2): onset and wavelength measured from the reduced energy
agree with ``wrinkletk theory`` within 2 % at mu_ratio 5, 10, 100, 1000 (both energy conventions),
and plain FvK (exact_onset = false) does not at small ratios, so the test can tell them apart."""

import math

import pytest

from wrinkletk.reduced import onset as onset_link
from wrinkletk.reduced.energy import Material
from wrinkletk.reduced.measure import measured_onset


@pytest.mark.parametrize("energy_per", ["expanded", "reference"])
@pytest.mark.parametrize("mu_ratio", [5.0, 10.0, 100.0, 1000.0])
def test_measured_onset_matches_theory(mu_ratio, energy_per):
    eps_c, k_c, source = onset_link.onset(mu_ratio, 20.0, math.inf, energy_per)
    assert source == "theory"  # wrinkletk.theory.onset, cached
    eps, k = measured_onset(Material(mu_ratio, 20.0, math.inf, energy_per), k_c)
    assert eps == pytest.approx(eps_c, rel=0.02)
    assert k == pytest.approx(k_c, rel=0.02)


def test_finite_depth_onset_matches_theory():
    eps_c, k_c, _ = onset_link.onset(10.0, 20.0, 25.0, "expanded")
    eps, k = measured_onset(Material(10.0, 20.0, 25.0, "expanded"), k_c)
    assert eps == pytest.approx(eps_c, rel=0.02)
    assert k == pytest.approx(k_c, rel=0.02)


def test_plain_fvk_misses_the_exact_onset_at_small_ratio():
    eps_c, k_c, _ = onset_link.onset(5.0, 20.0, math.inf, "expanded")
    eps, k = measured_onset(Material(5.0, 20.0, math.inf, "expanded"), k_c, exact_onset=False)
    assert abs(eps / eps_c - 1) > 0.05
