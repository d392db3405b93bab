"""Coarse-to-fine start of the reduced model (reduced.coarse_ppw): spectral transfer between grids and
the same steady state as the direct run on the fine grid."""

import math

import numpy as np
import pytest

from wrinkletk.reduced import onset as onset_link
from wrinkletk.reduced.grid import Grid, resample
from wrinkletk.reduced.model import ReducedModel
from wrinkletk.results import describe
from wrinkletk.scene import Scene

from test_reduced_energy import real_random


def test_prolongation_interpolates_and_restriction_inverts_it():
    gc, gf = Grid(30.0, 20.0, 40, 24), Grid(30.0, 20.0, 80, 48)
    wc = real_random(gc, np.random.default_rng(1))
    wf = resample(wc, gc, gf)
    # trigonometric interpolation: the fine field equals the coarse one at the coarse points
    assert np.allclose(gf.inverse(wf)[::2, ::2], gc.inverse(wc), atol=1e-13)
    assert np.allclose(resample(wf, gf, gc), wc, atol=1e-15)
    assert gf.mean_product(wf, wf) == pytest.approx(gc.mean_product(wc, wc), rel=1e-13)
    # restriction keeps exactly the modes both grids resolve (the coarse mask)
    wf2 = real_random(gf, np.random.default_rng(2))
    back = resample(resample(wf2, gf, gc), gc, gf)
    kept = np.abs(back) > 0
    assert np.allclose(back[kept], wf2[kept], atol=1e-15) and kept.sum() == gc.mask.sum()
    with pytest.raises(ValueError):
        resample(wc, gc, Grid(31.0, 20.0, 80, 48))


def scene(extra):
    eps_c, k_c, _ = onset_link.onset(10.0, 20.0, math.inf, "expanded")
    L = 8 * 2 * math.pi / k_c
    return Scene.default().with_overrides([f"geometry.Lx={L}", f"geometry.Ly={L}", f"loading.eps_p=[{1.05 * eps_c}]",
                                           "reduced.points_per_wavelength=16", *extra])


def test_coarse_to_fine_reaches_the_direct_steady_state():
    """Same noise, mu_ratio 10, 1.05 eps_c, 8 x 8 wavelengths at 16 points: 8 -> 16 vs 16 directly,
    with the semi-implicit flow, whose two paths end in the same field (the L-BFGS scheme: the test
    below, up to a translation)."""
    runs = {}
    for cp in (0, 8):
        m = ReducedModel(scene([f"reduced.coarse_ppw={cp}", "reduced.rtol=1e-5", "reduced.scheme=semi_implicit"]))
        assert (m.coarse is None) == (cp == 0)
        labels = []
        m.progress = lambda label, info, E, res: labels.append(label)
        snap = m.run().snapshots[0]
        assert snap.info["stop"] == "steady"
        runs[cp] = (snap, describe(snap.w, snap.x, snap.y, True), labels)
    (a, da, la), (b, db, lb) = runs[0], runs[8]
    assert not any(s.startswith("coarse") for s in la) and any(s.startswith("coarse") for s in lb)
    assert b.info["coarse"]["steps"] > 5 * b.info["steps"]  # the slow part ran on the coarse grid
    assert b.energy == pytest.approx(a.energy, rel=1e-5)
    assert da["pattern"] == db["pattern"] and da["defects"] == db["defects"]
    amp = float(np.sqrt(np.mean((a.w - a.w.mean()) ** 2)))
    assert float(np.abs(a.w - b.w).max()) < 1e-2 * amp


def test_coarse_to_fine_with_lbfgs_reaches_the_direct_state_up_to_a_translation():
    """The L-BFGS scheme, same scene: 8 -> 16 and 16 directly end in the same hexagon lattice
    (energy, pattern, defects, power spectrum), at positions that differ by a translation (an exact
    zero mode of the periodic box, which the L-BFGS pairs of the two grids do not carry alike:
    2.7 % of the RMS pointwise, 0.6 % after the best shift; validation/report/reduced/schemes.md)."""
    runs = {}
    for cp in (0, 8):
        snap = ReducedModel(scene([f"reduced.coarse_ppw={cp}", "reduced.rtol=1e-5", "reduced.scheme=lbfgs"])).run().snapshots[0]
        assert snap.info["stop"] == "steady"
        runs[cp] = (snap, describe(snap.w, snap.x, snap.y, True))
    (a, da), (b, db) = runs[0], runs[8]
    assert b.info["coarse"]["steps"] > 5 * b.info["steps"]
    assert b.energy == pytest.approx(a.energy, rel=1e-5)
    assert da["pattern"] == db["pattern"] and da["defects"] == db["defects"]
    sa, sb = (np.abs(np.fft.rfft2(s.w - s.w.mean())) ** 2 for s in (a, b))
    assert float(np.abs(sa - sb).max()) < 1e-3 * float(sa.max())  # translation invariant
