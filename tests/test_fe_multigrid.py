"""The p-multigrid's coarse level: exact LU, fixed SA cycle, or CG with the SA cycle (flexible outer CG)."""

import numpy as np
import pytest

from wrinkletk.fe.bsr import BSROperator
from wrinkletk.fe.krylov import pcg
from wrinkletk.fe.linsolve import PMGSolver
from wrinkletk.fe.multigrid import PMultigrid

from test_fe_smoothers import bilayer_tangent, direct_reference


def test_flexible_cg_equals_cg_for_a_fixed_preconditioner_and_survives_a_variable_one():
    rng = np.random.default_rng(0)
    n = 300
    Q = np.linalg.qr(rng.standard_normal((n, n)))[0]
    A = Q @ np.diag(np.logspace(0, 2, n)) @ Q.T
    b = rng.standard_normal(n)
    d = 1.0 / np.diag(A)
    x1, i1 = pcg(A, b, lambda r: d * r, rtol=1e-10, maxiter=500)
    x2, i2 = pcg(A, b, lambda r: d * r, rtol=1e-10, maxiter=500, flexible=True)
    # the same method in exact arithmetic (r_k . z_{k-1} = 0): the same count up to round-off
    assert i1["converged"] and i2["converged"] and abs(i1["iterations"] - i2["iterations"]) <= 0.05 * i1["iterations"]
    assert np.allclose(x1, x2, rtol=1e-8, atol=1e-12)
    # a preconditioner that changes at every application: a few CG steps on A from zero (an inner solve)
    inner = lambda r: pcg(A, r, lambda s: d * s, rtol=0.3, maxiter=50)[0]  # noqa: E731
    x3, i3 = pcg(A, b, inner, rtol=1e-10, maxiter=500, flexible=True)
    assert i3["converged"] and np.linalg.norm(A @ x3 - b) <= 1e-9 * np.linalg.norm(b)


@pytest.mark.parametrize("mu_f,periodic", [(1000.0, False), (100.0, True)])
def test_krylov_coarse_solve_matches_direct_with_the_iterations_of_the_exact_coarse_solve(mu_f, periodic):
    """Below the onset: the coarse level by CG with the SA cycle (rtol 0.1) gives the direct solution
    with at most 3 outer iterations more than the exact coarse LU and no more than with the fixed SA
    cycle (which needs clearly more on large boxes at high modulus ratio:
    validation/report/fe/fe_coarse_solvers_a.md)."""
    m, nmap, fixed, A = bilayer_tangent(mu_f=mu_f, n=6, periodic=periodic)
    b, x_ref = direct_reference(A, fixed, 1)
    its = {}
    for name, kw in {"lu": dict(coarse_direct_below=10**7), "sa": dict(coarse_krylov=False), "sa-cg": {}}.items():
        s = PMGSolver(m, nmap, rtol=1e-10, krylov="cg", **kw)
        s.setup(A)
        x = s.solve(b)
        its[name] = s.info["iterations"]
        assert s.info["coarse"] == name
        assert np.linalg.norm(x - x_ref) <= 1e-7 * np.linalg.norm(x_ref)
        assert s.pmg.variable == (name == "sa-cg")
        with s.pmg.fixed():
            assert not s.pmg.variable
        if name == "sa-cg":
            assert s.pmg.coarse_iterations > 0
    assert its["sa-cg"] <= its["lu"] + 3 and its["sa-cg"] <= its["sa"]


def test_krylov_coarse_solve_past_the_onset_minres_gets_the_fixed_cycle():
    """1.1 eps_c (indefinite): CG meets negative curvature, the shifted MINRES runs with the fixed
    SA coarse cycle (a linear preconditioner) and reaches the direct solution."""
    m, nmap, fixed, A = bilayer_tangent(mu_f=100.0, factor=1.1, n=5)
    b, x_ref = direct_reference(A, fixed, 5)
    s = PMGSolver(m, rtol=1e-10, maxiter=3000)
    s.setup(A)
    seen = []
    cycle = s.pmg.__call__
    s.prec = lambda r: (seen.append(s.pmg.variable), cycle(r))[1]
    x = s.solve(b)
    assert s.info["method"] == "cg+minres-shifted"
    assert np.linalg.norm(x - x_ref) <= 1e-6 * np.linalg.norm(x_ref)
    assert seen[0] and not seen[-1]  # CG with the Krylov coarse solve, MINRES with the fixed cycle


def test_a_slow_solve_with_a_reused_hierarchy_schedules_a_rebuild():
    """Reuse rule (rent or buy): the reused hierarchy's extra iterations (against the iterations per
    decade of the last fresh solve) add up; once they exceed the rebuild's price in iterations the
    next setup rebuilds; otherwise the hierarchy is kept."""
    m, nmap, fixed, A = bilayer_tangent(mu_f=100.0, n=3)
    lu = PMGSolver(m, rtol=1e-10, coarse_direct_below=10**9)
    lu.setup(A)
    assert lu.pmg.coarse_nnz_lu > 0 and lu.rebuild_price() == lu.REBUILD_PRICE_LU > lu.REBUILD_PRICE
    s = PMGSolver(m, rtol=1e-10)  # SA coarse solve
    s.setup(A)
    assert s.rebuild_price() == s.REBUILD_PRICE
    s.rebuild_price = lambda: 20.0
    s._track_rate(True, 20, 1e-10)  # fresh: 2 iterations per decade
    s._track_rate(False, 25, 1e-10)  # 5 extra
    s._track_rate(False, 20, 1e-10)  # as fast as the fresh one: nothing added
    assert not s._rebuild_next and s._excess == 5.0
    for _ in range(3):  # 15 more: 20, not above the price
        s._track_rate(False, 25, 1e-10)
    assert not s._rebuild_next
    s._track_rate(False, 21, 1e-10)  # 21 > 20: rebuild
    assert s._rebuild_next
    setups = s.info["setups"]
    s.setup(A)
    assert s.info["setups"] == setups + 1 and not s._rebuild_next
    b = np.random.default_rng(0).standard_normal(A.shape[0])
    b[fixed] = 0.0
    s.solve(b)  # fresh: the reference rate, the account emptied
    s.setup(A)  # no flag: reused
    assert s.info["setups"] == setups + 1
    s.solve(b)  # a stale solve as fast as the fresh one charges nothing
    assert not s._rebuild_next and s._excess == 0.0


@pytest.mark.parametrize("n, max_coarse, levels", [(4, 2000, 1), (4, 100, 2), (6, 20, 3)])
def test_the_sa_v_cycle_is_pyamgs_preconditioner(n, max_coarse, levels):
    """PMultigrid._v_cycle (no residual norms, threaded level-0 residual) applies the cycle of
    pyamg's aspreconditioner("V"), on one, two and three levels."""
    m, nmap, fixed, A = bilayer_tangent(mu_f=100.0, n=n)
    pm = PMultigrid(m, nmap, max_coarse=max_coarse)
    pm.update(BSROperator(A))
    pm.build_coarse()
    assert pm._lu is None and len(pm.ml.levels) == levels
    b = np.random.default_rng(4).standard_normal(pm.Ac.shape[0])
    ref = pm.ml.aspreconditioner(cycle="V") @ b
    assert np.linalg.norm(pm._v_cycle(b) - ref) <= 1e-12 * np.linalg.norm(ref)


def test_the_fine_smoother_degree_follows_the_coarse_solve():
    """Chebyshev degree 3 with the exact coarse LU (or a fixed SA cycle), 4 with the SA-Krylov coarse
    solve (multigrid.DEGREE_LU / DEGREE_SA); an explicit degree wins."""
    from wrinkletk.fe.multigrid import DEGREE_LU, DEGREE_SA, PMultigrid

    from wrinkletk.fe import mesh as fm

    m = fm.box_mesh(6.0, 6.0, 4.0, 4, 4, element="hex20", film_layers=1)
    assert PMultigrid(m, coarse_direct_below=10**6).degree == DEGREE_LU == 3
    assert PMultigrid(m, coarse_direct_below=0).degree == DEGREE_SA == 4
    assert PMultigrid(m, coarse_direct_below=0, coarse_krylov=False).degree == DEGREE_LU
    assert PMultigrid(m, coarse_direct_below=0, degree=2).degree == 2
