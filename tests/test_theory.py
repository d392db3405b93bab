"""Exact onset theory (PHYSICS.md Sec. 3-4) against its defining conditions and a second method."""

import math

import numpy as np
import pytest

from wrinkletk import material, theory, theory_sem
from wrinkletk.errors import InputError

CONVENTIONS = ["reference", "expanded"]


@pytest.mark.parametrize("energy_per", CONVENTIONS)
@pytest.mark.parametrize("eps_p", [0.0, 0.0035, 0.08, 0.16, 0.4])
@pytest.mark.parametrize("mu_ratio", [5.0, 1000.0])
def test_homogeneous_state_is_equilibrium(eps_p, mu_ratio, energy_per):
    """F = diag(1, 1, l): P33 = 0 to round-off and P11 equals the kernel's stress."""
    st = theory.homogeneous_state(eps_p, mu_ratio, 20.0, energy_per)
    P = np.empty((3, 3))
    material.stress(np.diag([1.0, 1.0, st.l]), st.mu_f, st.K_f, st.g, P)
    assert abs(P[2, 2]) <= 1e-12 * st.K_f
    assert P[0, 0] == pytest.approx(st.P11, rel=1e-12, abs=1e-13 * st.K_f)
    assert P[1, 1] == pytest.approx(st.P11, rel=1e-12, abs=1e-13 * st.K_f)
    assert 1.0 <= st.l <= st.g
    if eps_p > 0:
        assert st.P11 < 0  # confined expansion compresses the film in-plane


def test_homogeneous_state_conventions():
    """Same thickness stretch in both conventions; stress scaled by g = (1+eps)^3."""
    r = theory.homogeneous_state(0.1, 10.0, 20.0, "reference")
    e = theory.homogeneous_state(0.1, 10.0, 20.0, "expanded")
    assert e.l == pytest.approx(r.l, rel=1e-13)
    assert e.P11 == pytest.approx(1.1 ** 3 * r.P11, rel=1e-12)
    # small strain: P11 ~ -Ebar_f (1 + nu) eps = -2 mu (1+nu)/(1-nu) eps
    s = theory.homogeneous_state(1e-6, 10.0, 20.0, "reference")
    nu = material.poisson_ratio(20.0)
    assert s.P11 == pytest.approx(-2 * 10.0 * (1 + nu) / (1 - nu) * 1e-6, rel=1e-4)


def test_half_space_stiffness_matches_closed_form():
    for kom in [5.0, 20.0, 1000.0]:
        nu = material.poisson_ratio(kom)
        S = theory.substrate_stiffness(0.7, kom)
        kzz = 4 * (1 - nu) / (3 - 4 * nu)
        kzl = 2 * (1 - 2 * nu) / (3 - 4 * nu)
        assert np.allclose(S, [[kzz, -kzl], [-kzl, kzz]], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("kH", [0.3, 1.0, 3.0, 10.0, 16.0])
def test_finite_depth_stiffness_is_symmetric_positive_and_converges(kH):
    S = theory.substrate_stiffness(0.5, 20.0, kH / 0.5)
    assert np.allclose(S, S.T, rtol=1e-10, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(0.5 * (S + S.T)) > 0)
    # a roller bottom stiffens the layer: normal stiffness above the half-space value
    assert S[1, 1] > theory.substrate_stiffness(0.5, 20.0)[1, 1] * (1 - 1e-12)
    # the bottom's influence decays like (kH)^2 exp(-2 kH)
    if kH >= 3:
        diff = np.max(np.abs(S - theory.substrate_stiffness(0.5, 20.0)))
        assert diff <= 10 * kH ** 2 * math.exp(-2 * kH)


@pytest.mark.parametrize("energy_per", CONVENTIONS)
@pytest.mark.parametrize("mu_ratio", [1.5, 5.0, 10.0, 100.0, 1000.0, 1e4])
def test_determinant_vanishes_at_onset_and_not_below(mu_ratio, energy_per):
    o = theory.onset(mu_ratio, 20.0, math.inf, energy_per)
    D = lambda e, k=o.k_c: theory.determinant(e, k, mu_ratio, 20.0, math.inf, energy_per)
    # sign change exactly at eps_c
    assert D(o.eps_c * (1 - 1e-7)) > 0 > D(o.eps_c * (1 + 1e-7))
    # the 2x2 bifurcation matrix is singular there (relative smallest singular value)
    sv = np.linalg.svd(theory.bifurcation_matrix(o.eps_c, o.k_c, mu_ratio, 20.0, math.inf, energy_per),
                       compute_uv=False)
    assert sv[1] / sv[0] < 1e-9
    # ... and regular below onset for this k: no root on a fine grid of (0, eps_c)
    for e in np.linspace(1e-5, o.eps_c * (1 - 1e-6), 60):
        assert D(e) > 0
    # no other wave number goes unstable first
    for k in o.k_c * np.geomspace(0.3, 3.0, 15):
        assert theory.neutral_curve(k, mu_ratio, 20.0, math.inf, energy_per) >= o.eps_c * (1 - 1e-10)


@pytest.mark.parametrize("energy_per", CONVENTIONS)
def test_classical_limit_and_growing_gap(energy_per):
    """Exact and thin-film results agree within 2% at mu_ratio 1000; the gap grows as the ratio falls."""
    gaps_eps, gaps_lam = [], []
    for r in [1000.0, 100.0, 10.0, 5.0]:
        o = theory.onset(r, 20.0, math.inf, energy_per)
        gaps_eps.append(abs(o.eps_c / o.eps_c_fvk - 1))
        gaps_lam.append(abs(o.wavelength / o.wavelength_fvk - 1))
    assert gaps_eps[0] < 0.02 and gaps_lam[0] < 0.02
    assert all(b > a for a, b in zip(gaps_eps, gaps_eps[1:]))
    assert all(b > a for a, b in zip(gaps_lam, gaps_lam[1:]))
    assert gaps_eps[-1] > 0.1  # tens of percent at mu_ratio 5 (PHYSICS.md Sec. 4)


def test_depth_independence_for_deep_substrates():
    inf = theory.onset(10.0)
    deep = theory.onset(10.0, depth=5 * inf.wavelength)
    assert deep.eps_c == pytest.approx(inf.eps_c, rel=1e-9)
    assert deep.wavelength == pytest.approx(inf.wavelength, rel=1e-6)
    shallow = theory.onset(10.0, depth=0.3 * inf.wavelength)
    assert shallow.eps_c > 1.01 * inf.eps_c  # a thin layer on rollers is stiffer


def test_conventions_order():
    """The expanded convention stiffens the film, so it wrinkles earlier and at a longer wavelength."""
    for r in [5.0, 10.0, 100.0]:
        ref = theory.onset(r, energy_per="reference")
        exp = theory.onset(r, energy_per="expanded")
        assert exp.eps_c < ref.eps_c and exp.wavelength > ref.wavelength


@pytest.mark.parametrize("energy_per", CONVENTIONS)
@pytest.mark.parametrize("mu_ratio,depth", [(5.0, math.inf), (10.0, math.inf), (100.0, math.inf),
                                            (1000.0, math.inf), (10.0, 8.0)])
def test_spectral_element_method_agrees(mu_ratio, depth, energy_per):
    """Second, independent method (spectral elements in Z, smallest eigenvalue) agrees to 1e-4."""
    o = theory.onset(mu_ratio, 20.0, depth, energy_per)
    e_sem = theory_sem.neutral_curve(o.k_c, mu_ratio, 20.0, depth, energy_per)
    assert e_sem == pytest.approx(o.eps_c, rel=1e-4)
    # the spectral-element neutral curve has its minimum at the same k
    for f in (0.97, 1.03):
        e_off = theory_sem.neutral_curve(f * o.k_c, mu_ratio, 20.0, depth, energy_per)
        assert e_off > e_sem
        assert e_off == pytest.approx(theory.neutral_curve(f * o.k_c, mu_ratio, 20.0, depth, energy_per), rel=1e-4)


@pytest.mark.slow
def test_spectral_element_onset_minimisation():
    eps, k = theory_sem.onset(10.0)
    o = theory.onset(10.0)
    assert eps == pytest.approx(o.eps_c, rel=1e-6)
    assert k == pytest.approx(o.k_c, rel=1e-3)


def test_bad_inputs_are_input_errors():
    with pytest.raises(InputError, match="mu_ratio"):
        theory.onset(1.0)
    with pytest.raises(InputError, match="K_over_mu"):
        theory.onset(10.0, K_over_mu=-1)
    with pytest.raises(InputError, match="energy_per"):
        theory.onset(10.0, energy_per="current")
    with pytest.raises(InputError, match="depth"):
        theory.onset(10.0, depth=0.0)


def test_expm_small_matches_scipy():
    from scipy.linalg import expm
    rng = np.random.default_rng(0)
    for scale in [1e-3, 0.3, 3.0, 30.0]:
        A = scale * rng.standard_normal((4, 4))
        ref = expm(A)
        assert np.allclose(theory.expm_small(A), ref, rtol=1e-12, atol=1e-13 * np.abs(ref).max())
    # a film propagator (nearly degenerate eigenvalues) and a stiff-film contrast
    for r, eps in [(10.0, 0.08), (1e4, 0.001)]:
        st = theory.homogeneous_state(eps, r)
        _, A = material.tangent(np.diag([1.0, 1.0, st.l]), st.mu_f, st.K_f, st.g)
        M = theory.system_matrix(A)
        d = np.array([1.0, 1.0, 1.0 / st.mu_f, 1.0 / st.mu_f])
        Ms = d[:, None] * M / d[None, :] * 0.6
        assert np.allclose(theory.expm_small(Ms), expm(Ms), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("mu_ratio,eps_c,wavelength", [(5.0, 0.1159, 9.79), (10.0, 0.0739, 11.22),
                                                       (100.0, 0.0161, 21.05)])
def test_incompressible_limit_matches_independent_biot_calculation(mu_ratio, eps_c, wavelength):
    """K/mu -> inf in the expanded convention reproduces an independent incompressible calculation.

    Reference: incremental Biot-type theory in the current configuration with
    pressure and incompressible modes (shared/notes/reduced_model.md, table 3.2:
    g_c and the reference-thickness wavelength L/h0), quoted to 3-4 digits.
    """
    o = theory.onset(mu_ratio, K_over_mu=1e5, energy_per="expanded")
    assert o.eps_c == pytest.approx(eps_c, abs=6e-5)  # quoted to 4 decimals
    assert o.wavelength == pytest.approx(wavelength, abs=0.006)  # quoted to 2 decimals


def test_near_biot_limit_and_extreme_ratios():
    """Down to mu_ratio -> 1 (Biot surface instability) and up to 1e6 the onset is found."""
    near = theory.onset(1.01)
    assert 0.25 < near.eps_c < 0.5
    stiff = theory.onset(1e6)
    assert stiff.eps_c == pytest.approx(stiff.eps_c_fvk, rel=0.01)
    assert stiff.wavelength == pytest.approx(stiff.wavelength_fvk, rel=0.01)
