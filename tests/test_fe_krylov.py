"""p-multigrid Hex20 -> Hex8, Krylov solvers with negative-curvature detection, LOBPCG."""

import numpy as np
import pytest

from wrinkletk.errors import InputError
from wrinkletk.fe import assembly as fa
from wrinkletk.fe import bcs
from wrinkletk.fe import elements as el
from wrinkletk.fe import mesh as fm
from wrinkletk.fe.bsr import BSROperator
from wrinkletk.fe.elements.hex20 import corner_prolongation
from wrinkletk.fe.krylov import pcg, smallest_eigenpairs
from wrinkletk.fe.linsolve import AMGSolver, DirectSolver, PMGSolver, make_solver
from wrinkletk.fe.newton import newton
from wrinkletk.fe.states import homogeneous_displacement

from test_fe_homogeneous import homogeneous_state


def hex20_bilayer(mu_f=100.0, eps_p=0.0, n=4, dx=2.0, noise=0.0, u=None):
    rule = el.element_rule("hex20")
    m = fm.box_mesh(dx * n, dx * n, 8.0, n, n, element="hex20", film_layers=3, grading=1.3, max_aspect=1.0,
                    noise=noise, seed=3)
    asm = fa.Assembler(m, rule)
    asm.set_layers(mu_f=mu_f, eps_p=eps_p)
    asm.assemble(np.zeros((m.n_nodes, 3)) if u is None else u)
    fixed = bcs.roller_dofs(m)
    mask = bcs.fixed_mask(asm.n_dof, fixed)
    bcs.apply_dirichlet(asm.indptr, asm.indices, asm.data, mask)
    return m, asm, fixed, mask, asm.matrix()


def test_corner_prolongation_reproduces_affine_fields_on_a_noisy_mesh():
    """Trilinear (here affine) corner fields are in the Hex20 space: P u_c = u_f exactly."""
    m = fm.box_mesh(6.0, 4.0, 5.0, 3, 2, element="hex20", film_layers=2, noise=0.05, seed=1)
    P, corners, Xc = corner_prolongation(m)
    assert P.shape == (m.n_nodes, corners.size)
    assert np.allclose(np.asarray(P.sum(axis=1)).ravel(), 1.0)  # partition of unity
    G = np.array([[0.3, -1.2, 0.7], [2.0, 0.1, -0.4], [0.5, 0.9, 1.1]])
    f = lambda X: X @ G.T + np.array([1.0, -2.0, 0.5])  # noqa: E731
    assert np.abs(P @ f(Xc) - f(m.X)).max() < 1e-12


def test_corner_prolongation_on_a_periodic_node_map():
    m = fm.box_mesh(6.0, 6.0, 4.0, 3, 3, element="hex20", film_layers=1, periodic=(0, 1))
    nmap = bcs.periodic_node_map(m)
    P, corners, _ = corner_prolongation(m, nmap)
    assert P.shape == (nmap.max() + 1, corners.size)
    assert corners.size == 3 * 3 * (len(m.z_levels))  # corners of the 3 x 3 periodic columns
    assert np.allclose(np.asarray(P.sum(axis=1)).ravel(), 1.0)


def test_galerkin_coarse_operator_is_symmetric_and_decouples_the_constraints():
    m, asm, fixed, mask, A = hex20_bilayer(n=3)
    s = PMGSolver(m)
    s.setup(A)
    Ac = s.pmg.Ac.tocsr()
    assert abs(Ac - Ac.T).max() <= 1e-12 * abs(Ac).max()
    cfix = mask.reshape(-1, 3)[s.pmg.corner_nodes].reshape(-1)
    off = Ac[cfix][:, ~cfix]
    assert cfix.any() and abs(off).max() == 0.0
    assert np.all(Ac.diagonal()[cfix] > 0)


def test_pmg_cg_matches_direct_mu_ratio_100():
    m, asm, fixed, mask, A = hex20_bilayer(mu_f=100.0, n=3, noise=0.01)
    b = np.random.default_rng(1).standard_normal(asm.n_dof)
    b[fixed] = 0.0
    d = DirectSolver(); d.setup(A); x_ref = d.solve(b)
    s = PMGSolver(m, rtol=1e-10, krylov="cg")
    s.setup(A)
    x = s.solve(b)
    assert np.linalg.norm(x - x_ref) <= 1e-7 * np.linalg.norm(x_ref)
    assert 0 < s.info["iterations"] < 500 and s.info["levels"] >= 2


@pytest.mark.slow
@pytest.mark.parametrize("mu_f", [10.0, 100.0])
def test_pmg_cg_matches_direct_and_beats_plain_sa(mu_f):
    """Hex20 graded bilayer (stress-free tangent, rollers): p-MG == LU to the CG tolerance,
    and fewer CG iterations than SA-AMG applied to the Hex20 matrix directly (notes: 170 vs 359)."""
    m, asm, fixed, mask, A = hex20_bilayer(mu_f=mu_f, n=4, noise=0.01)
    b = np.random.default_rng(1).standard_normal(asm.n_dof)
    b[fixed] = 0.0
    d = DirectSolver(); d.setup(A); x_ref = d.solve(b)
    its = {}
    for s in (PMGSolver(m, rtol=1e-10, krylov="cg"), AMGSolver(m.X, rtol=1e-10, krylov="cg")):
        s.setup(A)
        x = s.solve(b)
        its[s.name] = s.info["iterations"]
        assert np.linalg.norm(x - x_ref) <= 1e-7 * np.linalg.norm(x_ref), s.name
        assert not s.info["negative_curvature"] and s.info["min_curvature"] > 0
    print("CG iterations", its)
    assert its["pmg"] < its["amg"]
    s = PMGSolver(m, rtol=1e-10, coarse_direct_below=10**6)  # exact coarse solve: fewer iterations still
    s.setup(A)
    x = s.solve(b)
    assert s.info["coarse"] == "lu" and s.info["iterations"] <= its["pmg"]
    assert np.linalg.norm(x - x_ref) <= 1e-7 * np.linalg.norm(x_ref)


def test_pmg_hierarchy_is_reused_across_matrices():
    m, asm, fixed, mask, A = hex20_bilayer(mu_f=10.0, n=3)
    b = np.random.default_rng(2).standard_normal(asm.n_dof)
    b[fixed] = 0.0
    s = PMGSolver(m, rtol=1e-10)
    s.setup(A); x1 = s.solve(b)
    s.setup(3.0 * A); x3 = s.solve(b)
    assert s.info["setups"] == 1 and not s.info["rebuilt"]
    assert np.linalg.norm(3.0 * x3 - x1) <= 1e-7 * np.linalg.norm(x1)


def indefinite_case():
    """Flat state u = 0 with an expanded film (mu_f/mu_s = 10, eps_p = 0.05): hydrostatically
    compressed film, the constrained tangent is indefinite (test_fe_linsolve)."""
    return hex20_bilayer(mu_f=10.0, eps_p=0.05, n=2)


def test_cg_reports_negative_curvature_and_auto_switches_to_shifted_minres():
    """auto: CG stops at p^T A p <= 0; MINRES with the p-MG of A + sigma I (SPD) solves the
    indefinite system (GMRES with the p-MG of A itself did not converge past the onset)."""
    m, asm, fixed, mask, A = indefinite_case()
    free = ~mask
    lam_min = np.linalg.eigvalsh(A.toarray()[np.ix_(free, free)])[0]
    assert lam_min < 0
    b = np.random.default_rng(4).standard_normal(asm.n_dof)
    b[fixed] = 0.0
    d = DirectSolver(); d.setup(A); x_ref = d.solve(b)
    s = PMGSolver(m, rtol=1e-10, krylov="auto", maxiter=3000)
    s.setup(A)
    x = s.solve(b)
    assert s.info["negative_curvature"] and s.info["min_curvature"] <= 0.0
    assert s.info["method"] == "cg+minres-shifted" and s.info["sigma"] > 0
    assert s.direction is not None and float(s.direction @ (A @ s.direction)) <= 0.0
    assert np.linalg.norm(x - x_ref) <= 1e-6 * np.linalg.norm(x_ref)
    # on the definite stress-free tangent the same solver stays with CG
    m2, asm2, fixed2, _, A2 = hex20_bilayer(mu_f=10.0, n=3)
    s2 = PMGSolver(m2, rtol=1e-10)
    s2.setup(A2)
    s2.solve(np.where(bcs.fixed_mask(asm2.n_dof, fixed2), 0.0, 1.0))
    assert s2.info["method"] == "cg" and not s2.info["negative_curvature"]


def test_minres_matches_direct_and_falls_back_to_gmres_with_an_indefinite_preconditioner():
    """MINRES needs an SPD preconditioner: fine on the definite tangent; the p-MG cycle of the
    indefinite flat-state tangent is not SPD (scipy detects it), the solve is redone by GMRES."""
    for case, method in ((lambda: hex20_bilayer(mu_f=10.0, n=3)), "minres"), (indefinite_case, "minres->gmres"):
        m, asm, fixed, mask, A = case()
        b = np.random.default_rng(5).standard_normal(asm.n_dof)
        b[fixed] = 0.0
        d = DirectSolver(); d.setup(A); x_ref = d.solve(b)
        s = make_solver("pmg", mesh=m, rtol=1e-10, krylov="minres", maxiter=5000)
        s.setup(A)
        x = s.solve(b)
        assert s.info["method"] == method
        assert np.linalg.norm(x - x_ref) <= 1e-6 * np.linalg.norm(x_ref)


@pytest.mark.parametrize("factor, sign", [pytest.param(0.9, 1.0, marks=pytest.mark.slow), (1.2, -1.0)])
def test_lobpcg_with_pmg_finds_the_smallest_eigenvalues_across_onset(factor, sign):
    """Homogeneous state at 0.9 and 1.2 x the theory eps_c (mu_f/mu_s = 10, 12 h box, rollers):
    LOBPCG preconditioned by the p-MG of the stress-free tangent (SPD, as when the last stable
    hierarchy is reused) gives the two smallest eigenvalues of the free block as shift-invert
    Lanczos does; past onset they are negative (the x / y wrinkling pair)."""
    import scipy.sparse.linalg as spla

    from wrinkletk import theory

    eps = factor * theory.onset(10.0).eps_c
    m, asm, fixed, mask, A0 = hex20_bilayer(mu_f=10.0, n=6)
    u = homogeneous_displacement(m, homogeneous_state(eps, 10.0)[0])
    m, asm, fixed, mask, A = hex20_bilayer(mu_f=10.0, eps_p=eps, n=6, u=u)
    free = ~mask
    ref = np.sort(spla.eigsh(A.tocsr()[free][:, free].tocsc(), k=2, sigma=-1.0, which="LM")[0])
    s = PMGSolver(m)
    s.setup(A0)
    lam, V, its = smallest_eigenpairs(BSROperator(A), M=s.pmg, free=free, k=2, tol=1e-6, maxiter=300)
    assert np.all(np.sign(lam) == sign) and np.all(np.sign(ref) == sign)
    assert np.allclose(lam, ref, rtol=1e-4, atol=0)
    assert np.abs(V[mask]).max() < 1e-12


def test_pcg_without_preconditioner_is_cg():
    rng = np.random.default_rng(0)
    Q = rng.standard_normal((30, 30))
    A = Q @ Q.T + 30 * np.eye(30)
    b = rng.standard_normal(30)
    x, info = pcg(A, b, rtol=1e-12)
    assert info["converged"] and np.allclose(A @ x, b, atol=1e-9)
    assert info["min_curvature"] >= np.linalg.eigvalsh(A)[0] - 1e-9


def test_newton_with_pmg_reaches_the_homogeneous_state_and_counts_krylov_iterations():
    rule = el.element_rule("hex20")
    m = fm.box_mesh(6.0, 6.0, 6.0, 3, 3, element="hex20", film_layers=3, grading=1.3, max_aspect=1.0)
    asm = fa.Assembler(m, rule)
    asm.set_layers(mu_f=10.0, eps_p=0.05)
    fixed = bcs.roller_dofs(m)
    l = homogeneous_state(0.05, 10.0)[0]
    u0 = homogeneous_displacement(m, 1.0 + 1.01 * (l - 1.0))
    u0 += 1e-3 * np.random.default_rng(2).standard_normal(u0.shape)
    u0.reshape(-1)[fixed] = 0.0
    res = newton(asm, u0, fixed, PMGSolver(m, rtol=1e-12), rtol=1e-12, atol=1e-13)
    assert res.converged
    film = m.X[:, 2] > 0
    assert np.abs(res.u[film, 2] / m.X[film, 2] - (l - 1.0)).max() < 1e-10
    assert res.krylov_iterations == sum(h["krylov"] for h in res.history if "krylov" in h) > 0
    assert not res.krylov_negative


def test_pmg_rejects_hex8_and_unknown_krylov():
    m = fm.box_mesh(4.0, 4.0, 4.0, 2, 2, element="hex8", film_layers=1)
    with pytest.raises(InputError, match="hex20"):
        PMGSolver(m)
    with pytest.raises(InputError, match="krylov"):
        AMGSolver(m.X, krylov="bicg")


def test_bsr_matvec_kernels_match_scipy():
    import scipy.sparse as sp

    from wrinkletk.fe.bsr import _bsr_matvec, _bsr_matvec_par

    A = sp.random(60, 60, 0.2, format="csr", random_state=0).tobsr(blocksize=(3, 3))
    A.sort_indices()
    x = np.random.default_rng(0).standard_normal(60)
    op = BSROperator(A)
    assert np.allclose(op @ x, A @ x, rtol=0, atol=1e-14) and op.n_matvec == 1
    for k in (_bsr_matvec, _bsr_matvec_par):
        y = np.empty(60)
        k(A.indptr, A.indices, A.data, x, y)
        assert np.allclose(y, A @ x, rtol=0, atol=1e-14)


def test_maxiter_bounds_the_total_krylov_iterations_after_the_switch_to_gmres():
    """scipy's gmres counts restart cycles; krylov_solve caps the inner iterations (a 2000-cycle
    GMRES past the onset stalled the Fig. 4 benchmark for > 15 min)."""
    from wrinkletk.fe.krylov import krylov_solve

    m, asm, fixed, mask, A = indefinite_case()
    b = np.random.default_rng(4).standard_normal(asm.n_dof)
    b[fixed] = 0.0
    s = PMGSolver(m)
    s.setup(A)
    x, info = krylov_solve(s.A, b, s.pmg, method="auto", rtol=1e-14, maxiter=40)
    assert info["negative_curvature"] and info["method"] == "cg+gmres"
    assert not info["converged"] and info["iterations"] <= 40


def test_dirichlet_mask_finds_the_constrained_rows_from_the_bsr_blocks():
    """The BSR-block kernel gives the identity rows of apply_dirichlet exactly, and agrees with the
    definition on a CSR copy (diag 1, sum |a_ij| = 1) for a row that is 1 on the diagonal but not identity."""
    from wrinkletk.fe.bsr import dirichlet_mask

    m, asm, fixed, mask, A = hex20_bilayer(n=2)
    op = BSROperator(A)
    got = dirichlet_mask(op)
    assert mask.any() and np.array_equal(got, mask)
    # a free row scaled to diag 1 keeps its off-diagonal entries: not a constraint
    free_row = int(np.flatnonzero(~mask)[0])
    C = A.tocsr()
    C = C.multiply(1.0 / C.diagonal()[free_row] * (np.arange(C.shape[0]) == free_row)[:, None]
                   + (np.arange(C.shape[0]) != free_row)[:, None]).tocsr()
    C2 = BSROperator(C.tobsr(blocksize=(3, 3)))
    csr = C2.A.tocsr()
    ref = (csr.diagonal() == 1.0) & (np.abs(np.asarray(abs(csr).sum(axis=1)).ravel() - 1.0) <= 0.0)
    assert np.array_equal(dirichlet_mask(C2), ref) and not ref[free_row]
