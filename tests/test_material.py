"""Neo-Hookean kernels (paper Eq. 1-2): derivatives, symmetries, stress-free states."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from wrinkletk import material
from wrinkletk.errors import InputError


def random_F(rng, scale=0.3):
    F = np.eye(3) + scale * rng.standard_normal((3, 3))
    if np.linalg.det(F) <= 0.2:
        F[:, 0] *= -1.0 if np.linalg.det(F) < 0 else 1.0
        F += 0.5 * np.eye(3)
    assert np.linalg.det(F) > 0
    return F


CASES = [(1.0, 20.0, 1.0), (10.0, 200.0, 1.08 ** 3), (3.0, 5.0, 1.3), (1000.0, 2.0e4, 1.004 ** 3)]


@pytest.mark.parametrize("mu,K,g", CASES)
def test_stress_matches_finite_differences_of_energy(mu, K, g):
    rng = np.random.default_rng(1)
    for _ in range(5):
        F = random_F(rng)
        P = np.empty((3, 3))
        material.stress(F, mu, K, g, P)
        Pfd = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                h = 1e-6
                Fp = F.copy(); Fp[i, j] += h
                Fm = F.copy(); Fm[i, j] -= h
                Pfd[i, j] = (material.energy(Fp, mu, K, g) - material.energy(Fm, mu, K, g)) / (2 * h)
        assert np.max(np.abs(P - Pfd)) <= 1e-6 * np.max(np.abs(P))


@pytest.mark.parametrize("mu,K,g", CASES)
def test_tangent_matches_finite_differences_of_stress(mu, K, g):
    rng = np.random.default_rng(2)
    for _ in range(5):
        F = random_F(rng)
        P, A = material.tangent(F, mu, K, g)
        Afd = np.empty((3, 3, 3, 3))
        for k in range(3):
            for L in range(3):
                h = 1e-6
                Fp = F.copy(); Fp[k, L] += h
                Fm = F.copy(); Fm[k, L] -= h
                Pp = np.empty((3, 3)); Pm = np.empty((3, 3))
                material.stress(Fp, mu, K, g, Pp)
                material.stress(Fm, mu, K, g, Pm)
                Afd[:, :, k, L] = (Pp - Pm) / (2 * h)
        assert np.max(np.abs(A - Afd)) <= 1e-6 * np.max(np.abs(A))


@pytest.mark.parametrize("mu,K,g", CASES)
def test_tangent_has_major_symmetry(mu, K, g):
    rng = np.random.default_rng(3)
    F = random_F(rng)
    _, A = material.tangent(F, mu, K, g)
    A2 = A.reshape(9, 9)
    assert np.max(np.abs(A2 - A2.T)) <= 1e-13 * np.max(np.abs(A2))


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    mu=st.floats(0.5, 1000.0),
    k=st.floats(2.0, 200.0),
    eps=st.floats(0.0, 0.3),
)
def test_frame_indifference(seed, mu, k, eps):
    """W(QF) = W(F) and P(QF) = Q P(F) for any rotation Q."""
    rng = np.random.default_rng(seed)
    F = random_F(rng, 0.25)
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    Q = q @ np.diag(np.sign(np.diag(r)))
    if np.linalg.det(Q) < 0:
        Q[:, 0] *= -1
    g = (1 + eps) ** 3
    K = k * mu
    W = material.energy(F, mu, K, g)
    WQ = material.energy(Q @ F, mu, K, g)
    assert abs(WQ - W) <= 1e-10 * max(1.0, abs(W)) * (1 + K)
    P = np.empty((3, 3)); PQ = np.empty((3, 3))
    material.stress(F, mu, K, g, P)
    material.stress(np.ascontiguousarray(Q @ F), mu, K, g, PQ)
    assert np.allclose(PQ, Q @ P, atol=1e-10 * (mu + K))


@pytest.mark.parametrize("energy_per", ["reference", "expanded"])
@pytest.mark.parametrize("eps_p", [0.0, 0.004, 0.08, 0.2])
def test_free_expansion_is_stress_free(eps_p, energy_per):
    mu, K, g = material.layer_constants(10.0, 200.0, eps_p, energy_per)
    F = (1.0 + eps_p) * np.eye(3)
    P, A = material.tangent(F, mu, K, g)
    assert np.max(np.abs(P)) < 1e-12 * K
    assert abs(material.energy(F, mu, K, g)) < 1e-12 * K
    # and the energy is a minimum there: A is positive semidefinite on symmetric
    # perturbations (positive definite up to rotations)
    sym = []
    for i in range(3):
        for j in range(i, 3):
            E = np.zeros((3, 3)); E[i, j] = E[j, i] = 1.0
            sym.append(E.ravel())
    S = np.array(sym).T
    eig = np.linalg.eigvalsh(S.T @ A.reshape(9, 9) @ S)
    assert eig.min() > 0


def test_expanded_convention_scales_moduli():
    mu, K, g = material.layer_constants(10.0, 200.0, 0.1, "expanded")
    assert g == pytest.approx(1.1 ** 3)
    assert mu == pytest.approx(10.0 * 1.1 ** 3) and K == pytest.approx(200.0 * 1.1 ** 3)
    mu, K, g = material.layer_constants(10.0, 200.0, 0.1, "reference")
    assert (mu, K) == (10.0, 200.0)
    with pytest.raises(InputError, match="energy_per"):
        material.layer_constants(10.0, 200.0, 0.1, "current")


def test_small_strain_limit_is_linear_isotropic():
    """At F = I the tangent is the isotropic elasticity tensor with lambda = K - 2mu/3."""
    mu, K = 1.0, 20.0
    _, A = material.tangent(np.eye(3), mu, K, 1.0)
    d = np.eye(3)
    lam = K - 2.0 * mu / 3.0
    C = (lam * np.einsum("ij,kl->ijkl", d, d)
         + mu * (np.einsum("ik,jl->ijkl", d, d) + np.einsum("il,jk->ijkl", d, d)))
    assert np.allclose(A, C, atol=1e-12)
    assert material.poisson_ratio(20.0) == pytest.approx(58.0 / 122.0)


def test_inverted_element_energy_is_nan():
    F = np.diag([1.0, 1.0, -0.5])
    assert np.isnan(material.energy(F, 1.0, 20.0, 1.0))
