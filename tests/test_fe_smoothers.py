"""Vertical line relaxation (wrinkletk.fe.lines, wrinkletk.fe.smoothers) and the p-multigrid with it."""

import numpy as np
import pytest

from wrinkletk import theory
from wrinkletk.fe import assembly as fa
from wrinkletk.fe import bcs
from wrinkletk.fe import elements as el
from wrinkletk.fe import mesh as fm
from wrinkletk.fe.bsr import BSROperator
from wrinkletk.fe.linsolve import DirectSolver, PMGSolver
from wrinkletk.fe.lines import LineBlocks, LineStructure, vertical_lines
from wrinkletk.fe.smoothers import RELAXATIONS, Chebyshev, get_relaxation
from wrinkletk.fe.states import homogeneous_displacement


def bilayer_tangent(mu_f=100.0, factor=0.9, n=4, periodic=False, element="hex20", max_aspect=1.0):
    """Tangent of the homogeneous confined state at ``factor`` x eps_c of the exact theory (rollers
    or periodic), constrained rows set to the identity."""
    m = fm.box_mesh(2.0 * n, 2.0 * n, 8.0, n, n, element=element, film_layers=3, grading=1.3,
                    max_aspect=max_aspect, noise=0.01, seed=3, periodic=(0, 1) if periodic else ())
    nmap = bcs.periodic_node_map(m) if periodic else None
    asm = fa.Assembler(m, el.element_rule(element), node_map=nmap)
    eps = factor * theory.onset(mu_f).eps_c
    asm.set_layers(mu_f=mu_f, eps_p=eps)
    u = homogeneous_displacement(m, theory.homogeneous_state(eps, mu_f).l)
    asm.assemble(bcs.reduce_field(nmap, u))
    fixed = bcs.periodic_dofs(m, nmap) if periodic else bcs.roller_dofs(m)
    bcs.apply_dirichlet(asm.indptr, asm.indices, asm.data, bcs.fixed_mask(asm.n_dof, fixed))
    return m, nmap, fixed, asm.matrix()


def direct_reference(A, fixed, seed):
    """A random right-hand side (zero on the constraints) and its sparse-LU solution."""
    b = np.random.default_rng(seed).standard_normal(A.shape[0])
    b[fixed] = 0.0
    d = DirectSolver()
    d.setup(A)
    return b, d.solve(b)


@pytest.mark.parametrize("element,periodic", [("hex20", False), ("hex20", True), ("hex8", False), ("hex8", True)])
def test_vertical_lines_partition_the_unknown_nodes_bottom_to_top(element, periodic):
    m = fm.box_mesh(6.0, 4.0, 5.0, 3, 2, element=element, film_layers=2, periodic=(0, 1) if periodic else ())
    nmap = bcs.periodic_node_map(m) if periodic else None
    n_unknown = int(nmap.max()) + 1 if periodic else m.n_nodes
    groups = vertical_lines(m.lattice, nmap)
    ids = np.concatenate([g.ravel() for g in groups])
    assert np.array_equal(np.sort(ids), np.arange(n_unknown))  # every unknown node in exactly one line
    master = np.empty(n_unknown, np.int64)
    master[nmap if periodic else np.arange(m.n_nodes)] = np.arange(m.n_nodes)
    for g in groups:
        X = m.X[master[g]]
        assert np.all(np.diff(X[:, :, 2], axis=1) > 0)  # bottom -> top
        assert np.allclose(X[:, :, :2], X[:, :1, :2])  # one in-plane position per line (as mesh nodes)
    if element == "hex20":  # corner lines (2 nz + 1 nodes) and mid-edge lines (nz + 1 nodes)
        nz = m.shape[2]
        assert [g.shape[1] for g in groups] == [2 * nz + 1, nz + 1]


@pytest.mark.parametrize("periodic", [False, True])
def test_line_blocks_solve_the_block_diagonal_of_the_lines_exactly(periodic):
    m, nmap, fixed, A = bilayer_tangent(n=3, periodic=periodic)
    Aop = BSROperator(A)
    st = LineStructure(m.lattice, nmap)
    lb = LineBlocks(Aop, st)
    assert lb.bad == 0 and lb.nbytes > 0
    line = np.empty(A.shape[0] // 3, np.int64)
    for gi, g in enumerate(vertical_lines(m.lattice, nmap)):
        line[g] = gi * 10**6 + np.arange(g.shape[0])[:, None]
    dof_line = np.repeat(line, 3)
    Ad = A.toarray()
    D = np.where(dof_line[:, None] == dof_line[None, :], Ad, 0.0)  # the line block diagonal of A
    r = np.random.default_rng(0).standard_normal(A.shape[0])
    assert np.allclose(lb.solve(r), np.linalg.solve(D, r), rtol=1e-10, atol=1e-12 * np.abs(np.linalg.solve(D, r)).max())


@pytest.mark.parametrize("periodic", [False, True])
def test_threaded_kernels_give_the_serial_bits(periodic, monkeypatch):
    """The BSR product, the scalar-block product, the line Cholesky and the line solves on Numba's
    threads (bsr.threaded) give the serial kernels' results bit for bit (one thread per output row / line)."""
    from wrinkletk.fe import bsr, lines
    m, nmap, fixed, A = bilayer_tangent(n=3, periodic=periodic)
    st = LineStructure(m.lattice, nmap)
    x = np.random.default_rng(1).standard_normal(A.shape[0])
    M = bsr.ScalarBSR(A.indptr, A.indices, np.abs(np.random.default_rng(2).standard_normal(A.indices.size)), A.shape)
    out = {}
    for par in (False, True):
        monkeypatch.setattr(bsr, "threaded", lambda n, par=par: par)
        monkeypatch.setattr(lines, "threaded", lambda n, par=par: par)
        op, Ms = BSROperator(A), bsr.ScalarBSR(M.indptr, M.indices, M.m, M.shape)
        assert op.parallel is par and Ms.parallel is par
        view = bsr.ShiftedView(op, 0.3, Ms)
        lb = LineBlocks(view, st)
        out[par] = (op @ x, Ms @ x, lb.solve(x), np.concatenate([Ab.ravel() for Ab, _ in lb.factors]))
    for a, b in zip(out[False], out[True]):
        assert np.array_equal(a, b)


def test_relaxation_registry_and_chebyshev_with_a_given_relaxation():
    assert set(RELAXATIONS) >= {"node", "line"}
    with pytest.raises(ValueError, match="allowed"):
        get_relaxation("nope")
    m, nmap, fixed, A = bilayer_tangent(n=3)
    Aop = BSROperator(A)
    relax = get_relaxation("line")(Aop, get_relaxation("line").structure(m, nmap))
    ch = Chebyshev(Aop, 3, relaxation=relax)
    assert ch.nbytes == relax.nbytes and ch.lmax > 0
    # smoothing is linear and symmetric in b (fixed polynomial): S(b) . c = b . S(c)
    rng = np.random.default_rng(2)
    b, c = rng.standard_normal(A.shape[0]), rng.standard_normal(A.shape[0])
    assert abs(ch.smooth(b) @ c - b @ ch.smooth(c)) <= 1e-10 * abs(ch.smooth(b) @ c)


@pytest.mark.parametrize("mu_f,periodic", [(5.0, False), (1000.0, False), (100.0, True)])
def test_pmg_with_the_line_smoother_matches_direct_in_few_iterations(mu_f, periodic):
    """Below the onset (0.9 eps_c) CG with the line-smoothed p-multigrid reaches the direct
    solution in at most 30 iterations (rtol 1e-8), fewer than with the nodal blocks."""
    m, nmap, fixed, A = bilayer_tangent(mu_f=mu_f, n=4, periodic=periodic)
    b, x_ref = direct_reference(A, fixed, 1)
    its = {}
    for sm in ("line", "node"):
        s = PMGSolver(m, nmap, rtol=1e-8, krylov="cg", smoother=sm, coarse_direct_below=10**6)
        s.setup(A)
        x = s.solve(b)
        its[sm] = s.info["iterations"]
        assert np.linalg.norm(x - x_ref) <= 1e-6 * np.linalg.norm(x_ref)
    assert its["line"] <= 30 and its["line"] < its["node"]


def test_pmg_with_the_line_smoother_past_the_onset_matches_direct():
    """1.1 eps_c, flat film on rollers, mu 100: the tangent is indefinite; the default krylov
    ("auto": CG, then MINRES with the line-smoothed cycle of the shifted operator) gives the
    direct solution."""
    m, nmap, fixed, A = bilayer_tangent(mu_f=100.0, factor=1.1, n=5, max_aspect=1.0)
    free = np.ones(A.shape[0], bool)
    free[fixed] = False
    assert np.linalg.eigvalsh(A.toarray()[np.ix_(free, free)])[0] < 0
    b, x_ref = direct_reference(A, fixed, 5)
    s = PMGSolver(m, rtol=1e-10, maxiter=3000, coarse_direct_below=10**6)
    s.setup(A)
    x = s.solve(b)
    assert s.info["negative_curvature"] and s.info["sigma"] > 0
    assert np.linalg.norm(x - x_ref) <= 1e-6 * np.linalg.norm(x_ref)
