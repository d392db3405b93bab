"""The fused Galerkin coarse operator (wrinkletk.fe.galerkin) against the sparse product P^T (A + sigma M_f) P."""

import numba
import numpy as np
import pytest
import scipy.sparse as sp

from wrinkletk.fe import assembly as fa
from wrinkletk.fe import bcs
from wrinkletk.fe import elements as el
from wrinkletk.fe import mesh as fm
from wrinkletk.fe.bsr import ShiftedView, BSROperator
from wrinkletk.fe.galerkin import GalerkinProduct, _rap, _rap_par, _symmetrize, _symmetrize_par
from wrinkletk.fe.krylov import dof_prolongation
from wrinkletk.fe.multigrid import PMultigrid


def tangent(periodic: bool, n=4, noise=0.02):
    """A stressed Hex20 bilayer tangent (random displacement) with identity rows on the constraints (the
    z-DOFs of the bottom face), on rollers or folded onto a periodic box."""
    m = fm.box_mesh(2.0 * n, 2.0 * n, 8.0, n, n, element="hex20", film_layers=2, grading=1.3,
                    periodic=(0, 1) if periodic else (), noise=noise, seed=3)
    nmap = bcs.periodic_node_map(m) if periodic else None
    asm = fa.Assembler(m, el.element_rule("hex20"), node_map=nmap)
    asm.set_layers(mu_f=50.0, eps_p=0.05)
    asm.assemble(0.05 * np.random.default_rng(0).standard_normal((m.n_nodes, 3)))
    bottom = np.flatnonzero(np.abs(m.X[:, 2] - m.X[:, 2].min()) < 1e-9)
    fixed = np.unique(3 * (nmap[bottom] if periodic else bottom) + 2)
    mask = bcs.fixed_mask(asm.n_dof, fixed)
    bcs.apply_dirichlet(asm.indptr, asm.indices, asm.data, mask)
    return m, nmap, asm, mask


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("sigma", [0.0, 0.37])
def test_the_fused_product_is_the_sparse_product(periodic, sigma):
    m, nmap, asm, mask = tangent(periodic)
    pmg = PMultigrid(m, nmap, coarse_direct_below=10**9)
    A = BSROperator(asm.matrix())
    Mf = asm.bsr(asm.mass_data()).masked((~mask).astype(float))
    op = ShiftedView(A, sigma, Mf) if sigma else A
    pmg.update(op)
    pmg.build_coarse()
    P = dof_prolongation(pmg.P_s, mask, pmg.corner_nodes)
    dense_M = sp.diags(Mf.f) @ sp.bsr_matrix((Mf.blocks(), Mf.indices, Mf.indptr), shape=Mf.shape) @ sp.diags(Mf.f)
    ref = (P.T @ (A.A + sigma * dense_M) @ P).toarray()
    ref = 0.5 * (ref + ref.T)
    got = pmg.Ac.toarray()
    assert mask.any() and np.abs(got - ref).max() <= 1e-13 * np.abs(ref).max()
    assert np.array_equal(got, got.T)  # symmetric to the bit
    Ac = pmg.Ac
    assert Ac.has_sorted_indices and Ac.blocksize == (3, 3)


def test_serial_and_threaded_kernels_give_the_same_bits():
    m, nmap, asm, mask = tangent(False, n=5)
    P_s = PMultigrid(m).P_s
    g = GalerkinProduct(P_s, mask, PMultigrid(m).corner_nodes, asm.indptr, asm.indices)
    outs = []
    for rap, sym in ((_rap, _symmetrize), (_rap_par, _symmetrize_par)):
        out = np.empty((g.nnzb, 3, 3))
        rap(g.c_indptr, g.c_indices, g.r_indptr, g.r_indices, g.r_w, g.indptr, g.indices, asm.data,
            g.p_indptr, g.p_indices, g.p_w, 0.0, np.zeros(1), np.zeros(1), out)
        sym(g.c_indptr, g.c_indices, out)
        outs.append(out)
    assert numba.get_num_threads() >= 1 and np.array_equal(outs[0], outs[1])


def test_a_metric_on_another_pattern_is_refused():
    m, nmap, asm, mask = tangent(False)
    pmg = PMultigrid(m)
    g = GalerkinProduct(pmg.P_s, mask, pmg.corner_nodes, asm.indptr, asm.indices)
    Mbad = asm.bsr(asm.mass_data())
    Mbad.indices = Mbad.indices[:-1]
    with pytest.raises(ValueError, match="pattern"):
        g(asm.data, 1.0, Mbad)


def test_a_coarse_rebuild_frees_the_old_hierarchy_before_it_builds_the_new():
    """build_coarse drops the old A_c, its SA hierarchy and the operator on it before the product and
    pyamg's set-up run (the peak of a large run sits in that set-up: fe_at_scale.md, section 16)."""
    import gc
    import weakref

    m, nmap, asm, mask = tangent(False)
    pmg = PMultigrid(m, nmap, coarse_direct_below=0)  # the SA path
    pmg.update(BSROperator(asm.matrix()))
    pmg.build_coarse()
    old = [weakref.ref(x) for x in (pmg.Ac, pmg.ml, pmg.Ac_op)]
    alive = []
    build_sa = pmg._build_sa

    def spy(Ac):
        gc.collect()
        alive.append([r() is not None for r in old])
        build_sa(Ac)

    pmg._build_sa = spy
    pmg.build_coarse()
    assert alive == [[False, False, False]]
