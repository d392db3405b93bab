"""Parallel assembly: pattern, scatter map, colouring, agreement with a plain loop, derivatives."""

import numpy as np
import pytest
import scipy.sparse as sp

from wrinkletk.fe import assembly as fa
from wrinkletk.fe import elements as el
from wrinkletk.fe import mesh as fm

RULES = el.RULES


def small_mesh(rule, nx=3, ny=2, noise=0.05):
    return fm.box_mesh(3.0, 2.0, 2.0, nx, ny, element=rule.mesh_element, film_layers=2, grading=1.5,
                       max_aspect=1.0, noise=noise, seed=1)


def make(name, eps_p=0.07, mu_f=10.0, **kw):
    rule = el.element_rule(name)
    m = small_mesh(rule, **kw)
    asm = fa.Assembler(m, rule)
    asm.set_layers(mu_f=mu_f, K_over_mu=20.0, eps_p=eps_p)
    return m, rule, asm


@pytest.mark.parametrize("element", ["hex8", "hex20"])
def test_pattern_scatter_and_colours(element):
    rule = el.element_rule(element)
    m = small_mesh(rule, nx=4, ny=3)
    indptr, indices, scat, cptr, order = fa.build_pattern(m.conn, m.n_nodes)
    for arr in (indptr, indices, scat, cptr, order):
        assert arr.dtype == np.int32
    # node graph against scipy
    npe = m.conn.shape[1]
    rows = np.repeat(m.conn, npe, axis=1).ravel()
    cols = np.tile(m.conn, (1, npe)).ravel()
    G = sp.coo_matrix((np.ones(rows.size), (rows, cols)), shape=(m.n_nodes,) * 2).tocsr()
    G.sum_duplicates(); G.sort_indices()
    assert np.array_equal(G.indptr, indptr) and np.array_equal(G.indices, indices)
    # scatter map points at the right block of the right row
    a_rows = np.repeat(m.conn[:, :, None], npe, axis=2)
    assert np.array_equal(indices[scat], np.repeat(m.conn[:, None, :], npe, axis=1))
    assert np.all(scat >= indptr[a_rows]) and np.all(scat < indptr[a_rows + 1])
    # colours: a permutation of the elements; no node twice within a colour; 8 on a structured mesh
    assert np.array_equal(np.sort(order), np.arange(m.n_elements))
    assert cptr.size - 1 == 8
    for c in range(cptr.size - 1):
        nodes = m.conn[order[cptr[c]:cptr[c + 1]]].ravel()
        assert np.unique(nodes).size == nodes.size


@pytest.mark.parametrize("name", RULES)
def test_parallel_assembly_equals_plain_loop(name):
    m, rule, asm = make(name)
    rng = np.random.default_rng(0)
    u = 0.03 * rng.standard_normal((m.n_nodes, 3))
    E = asm.assemble(u)
    A = asm.matrix().toarray()
    # reference: plain Python loop over elements with dense scatter
    n = m.n_nodes
    Rref = np.zeros((n, 3)); Aref = np.zeros((3 * n, 3 * n)); Eref = 0.0
    npe = rule.npe
    Re = np.empty((npe, 3)); Ke = np.empty((npe, npe, 3, 3))
    for e, conn in enumerate(m.conn):
        Eref += el.element_kernel(m.X[conn], u[conn], rule.dN, rule.w, asm.mu[e], asm.K[e], asm.g[e],
                                  rule.mean_dilatation, True, Re, Ke)
        Rref[conn] += Re
        dofs = (3 * conn[:, None] + np.arange(3)).ravel()
        Aref[np.ix_(dofs, dofs)] += Ke.transpose(0, 2, 1, 3).reshape(3 * npe, 3 * npe)
    assert np.isclose(E, Eref, rtol=1e-13)
    assert np.abs(asm.R - Rref).max() <= 1e-13 * np.abs(Rref).max()
    assert np.abs(A - Aref).max() <= 1e-13 * np.abs(Aref).max()
    assert np.abs(A - A.T).max() <= 1e-13 * np.abs(A).max()
    assert np.isclose(asm.energy(u), E, rtol=1e-13)
    # residual-only pass leaves the matrix alone and gives the same R
    data0 = asm.data.copy()
    R0 = asm.R.copy()
    asm.data[:] = 7.0
    assert asm.assemble(u, tangent=False) == pytest.approx(E, rel=1e-13)
    assert np.all(asm.data == 7.0)
    assert np.abs(asm.R - R0).max() <= 1e-14 * np.abs(R0).max()
    asm.data[:] = data0
    # both layers present with their own constants
    assert set(np.unique(asm.g)) == {1.0, 1.07 ** 3}


@pytest.mark.parametrize("name", RULES)
def test_residual_and_tangent_match_finite_differences(name):
    """R = dE/du (FD of the total energy) and K = dR/du (FD of the residual), random directions."""
    m, rule, asm = make(name)
    rng = np.random.default_rng(1)
    # smooth finite deformation plus nodal noise small enough to keep every J > 0
    X = m.X
    u = 0.1 * np.stack((np.sin(X[:, 1]), np.cos(X[:, 0]) * X[:, 2], np.sin(X[:, 0] + X[:, 1])), axis=1)
    u += 0.01 * rng.standard_normal((m.n_nodes, 3))
    asm.assemble(u)
    R = asm.R.copy()
    A = asm.matrix().tocsr()
    h = 1e-6
    for _ in range(3):
        d = rng.standard_normal(u.shape)
        dE = (asm.energy(u + h * d) - asm.energy(u - h * d)) / (2 * h)
        assert abs(dE - np.sum(R * d)) <= 1e-7 * np.sum(np.abs(R * d))
        asm.assemble(u + h * d, tangent=False); Rp = asm.R.copy()
        asm.assemble(u - h * d, tangent=False); Rm = asm.R.copy()
        dR = (Rp - Rm).ravel() / (2 * h)
        Kd = A @ d.ravel()
        assert np.linalg.norm(dR - Kd) <= 1e-7 * np.linalg.norm(Kd)


def test_homogeneous_expansion_of_free_film_is_stress_free():
    """With every layer expanded freely, u = eps_p X in the film only cannot balance; but a
    single-material box (film everywhere) with u = eps_p X is stress free: R = 0, E = 0."""
    rule = el.element_rule("hex20")
    m = small_mesh(rule)
    asm = fa.Assembler(m, rule)
    asm.set_layers(mu_f=10.0, eps_p=0.05)
    asm.mu[:], asm.K[:], asm.g[:] = 10.0, 200.0, 1.05 ** 3
    E = asm.assemble(0.05 * m.X)
    assert abs(E) < 1e-12 and np.abs(asm.R).max() < 1e-11
