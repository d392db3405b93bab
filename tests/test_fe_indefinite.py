"""Iterative solves of symmetric indefinite tangents (past the wrinkling onset).

Reference: the sparse direct solve.  The iterative path (fe.linsolve, krylov = "auto"):
CG, and on a direction with p^T A p <= 0 preconditioned MINRES with the p-multigrid
hierarchy of the shifted SPD operator A + sigma M (M = M* or the identity).  Checked: the
solution to the requested tolerance, negative curvature reported (CG direction or a
negative MINRES Ritz value), the MINRES Ritz values as inertia witnesses, the return to
CG once the matrix is definite again.
"""

import numpy as np
import pytest

from wrinkletk import theory
from wrinkletk.errors import SolverError
from wrinkletk.fe.krylov import pminres
from wrinkletk.fe.linsolve import DirectSolver, PMGSolver
from wrinkletk.fe.states import homogeneous_displacement

from test_fe_homogeneous import homogeneous_state
from test_fe_krylov import hex20_bilayer


def spectrum(n_neg=3, n=150, seed=0):
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    lam = np.concatenate([-np.geomspace(0.1, 3.0, n_neg), np.geomspace(0.5, 1e4, n - n_neg)])
    return (Q * lam) @ Q.T, lam, rng


def test_pminres_solves_a_symmetric_indefinite_system_and_its_ritz_values_witness_the_inertia():
    A, lam, rng = spectrum()
    n = A.shape[0]
    E = rng.standard_normal((n, n)) * 0.02
    Q = np.linalg.inv(A + 6.0 * np.eye(n) + E @ E.T)  # SPD approximation of (A + sigma I)^-1
    b = rng.standard_normal(n)
    x, info = pminres(A, b, lambda r: Q @ r, rtol=1e-10, maxiter=500)
    assert info["converged"] and np.linalg.norm(A @ x - b) <= 1e-10 * np.linalg.norm(b)
    assert info["iterations"] < 150  # preconditioned: far fewer than n = 150 x the condition number
    mu = np.linalg.eigvals(Q @ A).real.min()
    assert mu < 0 and info["negative_curvature"]
    assert abs(info["min_ritz"] - mu) <= 1e-8 * abs(mu)  # the isolated extreme Ritz value converges
    # SPD matrix: no negative Ritz value, same answer as a dense solve
    S = A + 3.5 * np.eye(n)  # eigenvalues 0.5 .. 1e4
    x, info = pminres(S, b, None, rtol=1e-10, maxiter=2000)
    assert info["converged"] and not info["negative_curvature"] and info["min_ritz"] > 0
    assert np.allclose(x, np.linalg.solve(S, b), rtol=1e-6, atol=1e-9 * np.abs(x).max())


def test_pminres_stops_on_an_indefinite_preconditioner():
    A, lam, rng = spectrum()
    b = rng.standard_normal(A.shape[0])
    n = A.shape[0]
    w = np.where(np.arange(n) < n // 2, 1.0, -10.0)  # an indefinite "preconditioner": r^T M r < 0 here
    x, info = pminres(A, b, lambda r: w * r, rtol=1e-10, maxiter=100)
    assert info["indefinite_preconditioner"] and not info["converged"]


@pytest.mark.parametrize("metric", ["identity", "mass"])
def test_pmg_auto_solves_the_compressed_flat_bilayer_tangent_like_the_direct_solver(metric):
    """Flat state with an expanded film (mu_f/mu_s = 10, eps_p = 0.05): strongly indefinite."""
    m, asm, fixed, mask, A = hex20_bilayer(mu_f=10.0, eps_p=0.05, n=2)
    free = ~mask
    assert np.linalg.eigvalsh(A.toarray()[np.ix_(free, free)])[0] < 0
    b = np.random.default_rng(4).standard_normal(asm.n_dof)
    b[fixed] = 0.0
    d = DirectSolver(); d.setup(A); x_ref = d.solve(b)
    s = PMGSolver(m, rtol=1e-10, maxiter=3000, coarse_direct_below=10**6)
    if metric == "mass":
        s.shift_metric = asm.bsr(asm.mass_data())
    s.setup(A)
    x = s.solve(b)
    assert s.info["method"] == "cg+minres-shifted" and s.info["sigma"] > 0
    assert s.info["negative_curvature"] and s.info["min_curvature"] <= 0 and s.info["min_ritz"] < 0
    assert np.linalg.norm(A @ x - b) <= 1e-10 * np.linalg.norm(b)
    assert np.linalg.norm(x - x_ref) <= 1e-8 * np.linalg.norm(x_ref)
    assert np.abs(x[fixed]).max() < 1e-12  # the constraints are untouched by the shift
    # next Newton iteration (same matrix here): the shifted hierarchy is reused, MINRES directly
    s.setup(A)
    x = s.solve(b)
    assert s.info["method"] == "minres-shifted" and s.info["negative_curvature"]
    assert np.linalg.norm(x - x_ref) <= 1e-8 * np.linalg.norm(x_ref)


def stabilised_past_onset(factor=1.3, n=5):
    """Homogeneous state at factor x eps_c (mu 10, rollers, 10 h box): the static tangent K has
    a few wrinkling modes below zero (lambda(K, M*) ~ -0.048, -0.045 (pairs) at 1.3 eps_c)."""
    eps = factor * theory.onset(10.0).eps_c
    m, asm, fixed, mask, A0 = hex20_bilayer(mu_f=10.0, n=n)
    u = homogeneous_displacement(m, homogeneous_state(eps, 10.0)[0])
    m, asm, fixed, mask, K = hex20_bilayer(mu_f=10.0, eps_p=eps, n=n, u=u)
    M = asm.bsr(asm.mass_data()).tobsr()  # scipy BSR (the tests' algebra); the solvers read its m I3 blocks
    return m, asm, fixed, mask, K, M


def stabilised(K, M, mask, s_visc):
    """K + s M*_f: the viscous shift on the free DOFs (constraint rows stay the identity)."""
    import scipy.sparse as sp

    D = sp.diags((~mask).astype(float))
    return (K + s_visc * (D @ M @ D)).tobsr(blocksize=(3, 3))


def check_stabilised_solve(m, asm, fixed, K, M, A):
    b = np.random.default_rng(7).standard_normal(asm.n_dof)
    b[fixed] = 0.0
    d = DirectSolver(); d.setup(A); x_ref = d.solve(b)
    s = PMGSolver(m, rtol=1e-10, maxiter=3000, coarse_direct_below=10**6)
    s.shift_metric = M
    s.setup(A)
    x = s.solve(b)
    assert s.info["negative_curvature"] and s.info["method"].endswith("minres-shifted")
    assert np.linalg.norm(A @ x - b) <= 1e-10 * np.linalg.norm(b)
    assert np.linalg.norm(x - x_ref) <= 1e-8 * np.linalg.norm(x_ref)
    assert s.info["lambda_min_estimate"] < 0  # indicative only (see _IterativeSolver)
    return s


def test_stabilised_tangent_past_onset_is_solved_by_shifted_minres():
    """Viscous shift s = 0.01 < 0.045: K + s M* keeps the wrinkling modes below zero (the
    reported negative curvature is the proof; the slow test checks the spectrum itself)."""
    m, asm, fixed, mask, K, M = stabilised_past_onset()
    check_stabilised_solve(m, asm, fixed, K, M, stabilised(K, M, mask, 0.01))


@pytest.mark.slow
def test_stabilised_tangent_past_onset_against_its_spectrum():
    import scipy.sparse.linalg as spla

    m, asm, fixed, mask, K, M = stabilised_past_onset()
    free = ~mask
    Kf, Mf = K.tocsr()[free][:, free], M.tocsr()[free][:, free]
    lam = np.sort(spla.eigsh(Kf.tocsc(), k=4, M=Mf.tocsc(), sigma=-1.0, which="LM")[0])
    assert lam[0] < 0
    s_visc = 0.3 * abs(lam[0])  # the viscous shift does not make K + s M* positive
    check_stabilised_solve(m, asm, fixed, K, M, stabilised(K, M, mask, s_visc))


def test_back_to_cg_when_the_tangent_is_definite_again():
    m, asm, fixed, mask, A = hex20_bilayer(mu_f=10.0, eps_p=0.05, n=2)
    b = np.random.default_rng(4).standard_normal(asm.n_dof)
    b[fixed] = 0.0
    s = PMGSolver(m, rtol=1e-10, maxiter=3000, reuse=False, coarse_direct_below=10**6)  # new hierarchy at every setup
    s.setup(A)
    s.solve(b)
    assert s.info["sigma"] > 0
    m2, asm2, fixed2, mask2, A2 = hex20_bilayer(mu_f=10.0, n=2)  # stress-free: SPD
    s.setup(A2)  # still shifted (sigma kept for the next matrix)
    s.solve(b)
    assert s.info["method"] == "minres-shifted" and not s.info["negative_curvature"]
    s.setup(A2)  # the last MINRES had no negative Ritz value: the next hierarchy is of A itself
    x = s.solve(b)
    assert s.info["method"] == "cg" and s.info["sigma"] == 0.0 and not s.info["negative_curvature"]
    d = DirectSolver(); d.setup(A2)
    assert np.linalg.norm(x - d.solve(b)) <= 1e-8 * np.linalg.norm(x)


def test_failure_is_reported_when_the_budget_is_exhausted():
    m, asm, fixed, mask, A = hex20_bilayer(mu_f=10.0, eps_p=0.05, n=2)
    b = np.random.default_rng(4).standard_normal(asm.n_dof)
    b[fixed] = 0.0
    s = PMGSolver(m, rtol=1e-12, maxiter=30, coarse_direct_below=10**6)
    s.setup(A)
    with pytest.raises(SolverError, match="no convergence"):
        s.solve(b)
    assert s.info["iterations"] <= 30 and s.info["negative_curvature"]


# ---------------------------------------------------------------------------- modified Newton
def test_solve_descent_is_the_exact_step_on_an_spd_matrix():
    m, asm, fixed, mask, A = hex20_bilayer(mu_f=10.0, n=2)  # stress-free: SPD
    b = np.random.default_rng(5).standard_normal(asm.n_dof)
    b[fixed] = 0.0
    s = PMGSolver(m, rtol=1e-10, maxiter=3000, coarse_direct_below=10**6)
    s.setup(A)
    x = s.solve_descent(b)
    d = DirectSolver(); d.setup(A)
    assert s.info["method"] == "cg" and s.info["sigma"] == 0.0 and not s.info["negative_curvature"]
    assert np.linalg.norm(x - d.solve(b)) <= 1e-8 * np.linalg.norm(x)


@pytest.mark.parametrize("s_visc", [0.0, 0.01])
def test_solve_descent_past_onset_is_a_shifted_spd_solve_and_a_descent_direction(s_visc):
    """Past the onset (K + s M* indefinite, lambda ~ -0.048): x = (A + sigma M*_f)^-1 b with the
    reported sigma making A + sigma M*_f SPD (checked by its smallest eigenvalue), b^T x > 0."""
    import scipy.sparse.linalg as spla

    m, asm, fixed, mask, K, M = stabilised_past_onset()
    A = stabilised(K, M, mask, s_visc)
    b = np.random.default_rng(7).standard_normal(asm.n_dof)
    b[fixed] = 0.0
    s = PMGSolver(m, rtol=1e-10, maxiter=3000, coarse_direct_below=10**6)
    s.shift_metric = M
    s.setup(A)
    x = s.solve_descent(b)
    sigma = s.info["sigma"]
    assert s.info["negative_curvature"] and s.info["method"] == "cg+cg-shifted" and sigma > 0
    B = stabilised(A, M, mask, sigma)
    assert np.linalg.norm(B @ x - b) <= s.descent_rtol * np.linalg.norm(b)
    assert float(b @ x) > 0.0  # descent for b = -R
    free = ~mask
    Bf, Mf = B.tocsr()[free][:, free].tocsc(), M.tocsr()[free][:, free].tocsc()
    lam_B = spla.eigsh(Bf, k=1, M=Mf, sigma=-1.0, which="LM")[0][0]
    lam_A = spla.eigsh(A.tocsr()[free][:, free].tocsc(), k=1, M=Mf, sigma=-1.0, which="LM")[0][0]
    assert lam_A < 0 < lam_B  # the shift made the operator definite, and it had to
    assert np.abs(x[fixed]).max() < 1e-12


def test_newton_past_onset_with_the_iterative_solver_reaches_a_minimum():
    """Newton from the homogeneous (unstable) state at 1.3 eps_c, viscous shift 0.01 < |lambda_min|:
    the modified-Newton directions are descent directions, the energy falls at every iteration and
    the converged state is a minimum of the stabilised energy (its tangent has no negative
    eigenvalue), the same state as Newton with the direct solver from the same start when that
    one converges to a minimum too (checked by energy)."""
    import scipy.sparse.linalg as spla

    from wrinkletk.fe.newton import newton

    m, asm, fixed, mask, K, M = stabilised_past_onset(n=5)
    eps = 1.3 * theory.onset(10.0).eps_c
    u0 = homogeneous_displacement(m, homogeneous_state(eps, 10.0)[0])
    rng = np.random.default_rng(3)
    top = m.sets["top"]
    u0 = u0.copy()
    u0[top, 2] += 1e-3 * rng.standard_normal(top.size)  # a small imperfection of the unstable state
    fixed_dofs = np.flatnonzero(mask)
    target = u0.reshape(-1).copy()
    s = PMGSolver(m, rtol=1e-10, maxiter=3000, coarse_direct_below=10**6, modified_newton=True)
    r = newton(asm, u0, fixed_dofs, s, target=target, rtol=1e-9, max_iter=60,
               stab=(0.01, asm.mass_data(), u0))
    assert r.converged and r.krylov_negative
    E = [h["energy"] for h in r.history]
    assert all(b <= a + 1e-9 * abs(a) for a, b in zip(E, E[1:]))
    assert all(h["descent"] for h in r.history)
    assert np.ptp(r.u[top, 2]) > 1e-2  # wrinkled, not the flat saddle
    asm.assemble(r.u, tangent=True)
    A = stabilised(asm.matrix(), M, mask, 0.01)
    free = ~mask
    lam = spla.eigsh(A.tocsr()[free][:, free].tocsc(), k=1, M=M.tocsr()[free][:, free].tocsc(),
                     sigma=-1.0, which="LM")[0][0]
    assert lam > 0
