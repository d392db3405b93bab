"""Substrate kernel (wrinkletk.reduced.kernel): closed-form limits and an independent implementation."""

import math

import numpy as np
import pytest

from wrinkletk.substrate import SubstrateKernel, half_space_closed_form, lame_ratio, stiffness_nd, substrate_S


@pytest.mark.parametrize("K_over_mu", [1.0, 5.0, 20.0, 1e3])
def test_half_space_matches_huang_hong_suo(K_over_mu):
    S, STT = stiffness_nd(np.array([np.inf]), K_over_mu)
    ref = half_space_closed_form(K_over_mu)
    # the real sin/cos basis flips the sign of the coupling relative to the i-convention
    ref[0, 1] = ref[1, 0] = -ref[0, 1]
    assert np.allclose(S[0], ref, rtol=1e-12, atol=1e-12)
    assert STT[0] == 1.0


def test_deep_layer_tends_to_half_space():
    S_inf, _ = stiffness_nd(np.array([np.inf]), 20.0)
    S_deep, STT = stiffness_nd(np.array([30.0, 60.0]), 20.0)
    assert np.allclose(S_deep, S_inf[0], rtol=1e-11)
    assert np.allclose(STT, 1.0, rtol=1e-12)
    # not yet converged at kH = 1: the bottom must be felt
    S1, _ = stiffness_nd(np.array([1.0]), 20.0)
    assert abs(S1[0, 1, 1] - S_inf[0, 1, 1]) > 0.1


def test_incompressible_limit():
    S, _ = stiffness_nd(np.array([np.inf]), 1e7)
    assert np.allclose(S[0], [[2.0, 0.0], [0.0, 2.0]], atol=1e-5)


@pytest.mark.parametrize("K_over_mu", [3.0, 20.0])
def test_thin_roller_layer_is_a_winkler_foundation(K_over_mu):
    # k S_zz -> (lambda + 2 mu)/H as kH -> 0 (uniaxial strain through a thin layer on rollers)
    lam = lame_ratio(K_over_mu)
    for q in (1e-3, 1e-4):
        S, STT = stiffness_nd(np.array([q]), K_over_mu)
        assert S[0, 1, 1] * q == pytest.approx(lam + 2.0, rel=5 * q)
        assert STT[0] == pytest.approx(q, rel=1e-6)  # shear-free bottom: tanh(kH)


@pytest.mark.parametrize("q", [0.05, 0.7, 3.0, np.inf])
def test_symmetric_positive_definite_and_sign_of_coupling(q):
    S, _ = stiffness_nd(np.array([q]), 20.0)
    S = S[0]
    assert S[0, 1] == pytest.approx(S[1, 0], rel=1e-10)
    assert np.all(np.linalg.eigvalsh(S) > 0)
    if not math.isfinite(q):
        # Boussinesq: a downward load pulls the surface towards it (u_x ~ a sin kx with a < 0)
        a, b = np.linalg.solve(S, [0.0, -1.0])
        assert a < 0 and b < 0


def test_grid_kernel_uses_same_values():
    k = np.array([[0.0, 0.5], [1.0, 0.5]])
    ker = SubstrateKernel(k, 20.0, 4.0)
    S = substrate_S(0.5, 20.0, 4.0)
    assert ker.Kzz[0, 0] == 0.0
    assert ker.Kzz[0, 1] == pytest.approx(0.5 * S[1, 1], rel=1e-14)
    assert ker.Kxz[1, 1] == pytest.approx(0.5 * S[0, 1], rel=1e-14)


@pytest.mark.parametrize("depth", [math.inf, 2.0, 8.0, 30.0])
@pytest.mark.parametrize("k", [0.1, 0.7, 2.5])
def test_against_theory_substrate_stiffness(k, depth):
    theory = pytest.importorskip("wrinkletk.theory")
    if not hasattr(theory, "substrate_stiffness"):
        pytest.skip("theory.substrate_stiffness not available")
    ref = np.asarray(theory.substrate_stiffness(k, 20.0, depth))
    assert np.allclose(substrate_S(k, 20.0, depth), ref, rtol=1e-8, atol=1e-10)
