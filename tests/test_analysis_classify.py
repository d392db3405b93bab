"""Pattern classification, wavelength and order parameters on synthetic fields with known answers."""

import numpy as np
import pytest

from wrinkletk.analysis import analyze, synthetic as S

L, LAM = 240.0, 10.0


@pytest.fixture(scope="module")
def labyrinth():
    return S.swift_hohenberg(n=192, r=0.3, g=0.0, steps=150, seed=4)


@pytest.mark.parametrize("noise", [0.0, 0.3])
def test_stripes(noise):
    w, x, y = S.stripes(L, LAM, angle_deg=30.0, noise=noise, seed=1)
    a = analyze(w, x, y)
    assert a.pattern == "stripes"
    m, n = round(L / LAM * np.cos(np.radians(30))), round(L / LAM * np.sin(np.radians(30)))
    # exact for the pure wave; noise in the peak shell biases the power-weighted mean a little
    assert a.wavelength == pytest.approx(L / np.hypot(m, n), rel=1e-9 if noise == 0 else 1e-3)
    assert a.metrics["S_global"] > 0.95
    assert a.spectrum.peaks[0]["angle_deg"] == pytest.approx(np.degrees(np.arctan2(n, m)), abs=0.01)
    assert a.metrics["director_deg"] == pytest.approx(np.degrees(np.arctan2(n, m)) + 90, abs=2)


@pytest.mark.parametrize("noise", [0.0, 0.3])
def test_squares(noise):
    w, x, y = S.squares(L, LAM, noise=noise, seed=2)
    a = analyze(w, x, y)
    assert a.pattern == "squares"
    nsite = round(L / LAM) ** 2
    assert a.n_sites == nsite
    assert a.counts["4"] == nsite  # after the short-ridge filter
    assert a.psi4 > 0.98 and a.psi6 < 0.1
    assert a.wavelength == pytest.approx(LAM, rel=1e-6)
    assert a.metrics["A4"] > 0.95 and a.metrics["A2"] < 0.05


@pytest.mark.parametrize("noise", [0.0, 0.3])
def test_herringbone(noise):
    beta = 30.0
    w, x, y = S.herringbone(L, LAM, beta_deg=beta, n_zigzag=6, noise=noise, seed=3)
    a = analyze(w, x, y)
    assert a.pattern == "herringbone"
    # the arms are stripes of wavevector (k, +-k tan beta): local wavelength lambda cos beta;
    # the zigzag discretises ky, so allow a few percent
    assert a.wavelength == pytest.approx(LAM * np.cos(np.radians(beta)), rel=0.05)
    assert 0.3 < a.metrics["S_global"] < 0.7  # two orientations at +-30 deg: cos 60 = 0.5
    assert a.metrics["two_orientations"] > 0.9


@pytest.mark.parametrize("beta,n_zigzag", [(15.0, 3), (45.0, 4)])
def test_herringbone_other_angles(beta, n_zigzag):
    w, x, y = S.herringbone(L, LAM, beta_deg=beta, n_zigzag=n_zigzag, noise=0.2, seed=8)
    assert analyze(w, x, y).pattern == "herringbone"


@pytest.mark.parametrize("seed", [5, 6])
def test_labyrinth_other_seeds(seed):
    w, x, y = S.swift_hohenberg(n=192, r=0.3, g=0.0, steps=150, seed=seed)
    a = analyze(w, x, y)
    assert a.pattern == "labyrinth"
    assert a.metrics["two_orientations"] < 0.7


@pytest.mark.parametrize("noise", [0.0, 0.3])
def test_labyrinth(labyrinth, noise):
    w, x, y = labyrinth
    w = w + noise * w.std() * np.random.default_rng(9).standard_normal(w.shape)
    a = analyze(w, x, y)
    assert a.pattern == "labyrinth"
    assert a.wavelength == pytest.approx(2 * np.pi, rel=0.05)  # SH critical wavelength
    assert a.metrics["S_global"] < 0.5 < a.metrics["S_local"]
    assert abs(a.metrics["chi(0)"]) < 0.15


def test_hexagons_and_stripes_side_by_side_is_mixed():
    w, x, y = S.hexagons(24, 14, LAM)
    X, _ = np.meshgrid(x, y)
    Lx = x[-1] + x[1]
    ramp = 0.5 * (1 + np.tanh((X - Lx / 2) / 5))
    st = 1.5 * np.cos(2 * np.pi * X / LAM)
    a = analyze(w * (1 - ramp) + st * ramp, x, y)
    assert a.pattern == "mixed"
    assert a.euler_sum == 0


@pytest.mark.parametrize("rms", [0.0, 0.01])
def test_flat(rms):
    w = rms * np.random.default_rng(0).standard_normal((128, 128))
    a = analyze(w)
    assert a.pattern == "flat"
    assert a.n_cells == 0 and a.defects == 0
    assert a.to_dict()["psi6"] is None


def test_white_noise_is_flat_even_when_large():
    a = analyze(np.random.default_rng(1).standard_normal((128, 128)))
    assert a.pattern == "flat" and "contrast" in a.reason


def test_flat_threshold_is_for_heights_only():
    w, x, y = S.hexagons(12, 7, LAM)
    small = 0.005 * w
    assert analyze(small, x, y).pattern == "flat"
    assert analyze(small, x, y, field="von_mises").pattern == "hexagons"
    assert analyze(small, x, y, flat_rms=None).pattern == "hexagons"


def test_bounded_stripes_wavelength():
    """Hann window on a bounded grid: wavelength of an incommensurate crop within 2%."""
    n = 300
    x = np.arange(n) * 0.8
    X, Y = np.meshgrid(x, x)
    w = np.cos(2 * np.pi * (X * np.cos(0.4) + Y * np.sin(0.4)) / 11.3)
    a = analyze(w, x, x, periodic=False)
    assert a.pattern == "stripes"
    assert a.wavelength == pytest.approx(11.3, rel=0.02)


def test_polarity_override_picks_the_other_extrema():
    """Dimples analysed as bumps: the maxima of -sum cos form a honeycomb, two per lattice site."""
    w, x, y = S.hexagons(12, 7, LAM, sign=-1)
    assert analyze(w, x, y).polarity == "dimples"
    b = analyze(w, x, y, polarity="bumps")
    assert b.polarity == "bumps" and b.n_sites == 2 * (2 * 12 * 7)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_one_triad_periodic_box_is_tessellated_through_its_images(sign):
    """The hexagon-commensurate 2-site box (Lx = 2 lambda / sqrt 3, Ly = 2 lambda: the FE/reduced
    cross-model cell) is counted through the periodic images: 2 six-sided cells, no defect.  (Before
    18 Dec 2026 fewer than 3 sites gave no tessellation and the label 'mixed' with nan order.)"""
    w, x, y = S.hexagons(1, 1, LAM, sign=sign)
    a = analyze(w, x, y, periodic=True)
    assert a.n_sites == 2 and a.n_cells == 2
    assert a.counts["6"] == 2 and a.defects == 0 and a.euler_sum == 0
    assert a.pattern == "hexagons" and a.psi6 == pytest.approx(1.0, abs=1e-6)
    # one period of stripes in the same box stays stripes
    ws, xs, ys = S.stripes(2 * LAM, LAM, angle_deg=0.0)
    assert analyze(ws, xs, ys, periodic=True).pattern == "stripes"


def test_one_site_periodic_rectangle_gives_no_cells_not_an_error():
    """1 site in a periodic rectangle: its Voronoi cell is a rectangle (cocircular images), the
    Euler check sum(6 - n) = 0 cannot hold; the analysis reports no cells instead of failing."""
    x = np.arange(48) * (LAM / 12)
    X, Y = np.meshgrid(x, x)
    c = 0.5 * x[-1]
    w = -np.exp(-((X - c) ** 2 + (Y - c) ** 2) / (0.2 * LAM) ** 2)
    a = analyze(w, x, x, periodic=True, polarity="dimples")
    assert a.n_sites == 1 and a.n_cells == 0


def test_classifiers_are_a_registry_and_analyze_uses_the_one_named():
    """analyze(..., classifier=NAME) labels with the registered classifier NAME; the default "tree" is
    the decision tree; an unknown name is refused before any work."""
    from wrinkletk.analysis.classify import CLASSIFIERS, classify, register_classifier
    from wrinkletk.errors import InputError

    w, x, y = S.hexagons()
    a = analyze(w, x, y)
    assert a.pattern == classify(a.metrics, 0.02)[0] == "hexagons"

    @register_classifier
    class AlwaysStripes:
        name = "test-always-stripes"
        patterns = ("stripes",)

        def classify(self, metrics, flat_rms):
            return "stripes", f"psi6_local {metrics['psi6_local']:.2f} ignored"

    try:
        b = analyze(w, x, y, classifier="test-always-stripes")
        assert b.pattern == "stripes" and b.reason.startswith("psi6_local")
        assert b.psi6 == a.psi6  # the numbers are the analysis's, only the label is the classifier's
    finally:
        CLASSIFIERS.pop("test-always-stripes")
    with pytest.raises(InputError, match="classifier: 'nope' is not allowed; allowed: tree"):
        analyze(w, x, y, classifier="nope")
