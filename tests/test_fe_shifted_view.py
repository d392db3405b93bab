"""The shifted operator A + sigma M_f as a view (bsr.ShiftedView) equals the assembled matrix in
everything the multigrid reads: the product, the nodal and line block diagonals, and the coarse
Galerkin operator P^T (A + sigma M_f) P (docs/architecture.md, 'Extension points': linear solvers)."""

import numpy as np
import pytest
import scipy.sparse as sp

from wrinkletk import theory
from wrinkletk.fe import assembly as fa
from wrinkletk.fe import bcs
from wrinkletk.fe import elements as el
from wrinkletk.fe import mesh as fm
from wrinkletk.fe.bsr import BSROperator, ScalarBSR, ShiftedView, add_scaled, dirichlet_mask
from wrinkletk.fe.lines import LineBlocks, LineStructure
from wrinkletk.fe.multigrid import PMultigrid
from wrinkletk.fe.states import homogeneous_displacement


def tangent_and_mass(periodic: bool):
    m = fm.box_mesh(6.0, 6.0, 8.0, 3, 3, element="hex20", film_layers=2, grading=1.3, max_aspect=1.0,
                    noise=0.01, seed=3, periodic=(0, 1) if periodic else ())
    nmap = bcs.periodic_node_map(m) if periodic else None
    asm = fa.Assembler(m, el.element_rule("hex20"), node_map=nmap)
    eps = 1.2 * theory.onset(10.0).eps_c  # past the onset: A indefinite, as where the shift is used
    asm.set_layers(mu_f=10.0, eps_p=eps)
    asm.assemble(bcs.reduce_field(nmap, homogeneous_displacement(m, theory.homogeneous_state(eps, 10.0).l)))
    fixed = bcs.periodic_dofs(m, nmap) if periodic else bcs.roller_dofs(m)
    bcs.apply_dirichlet(asm.indptr, asm.indices, asm.data, bcs.fixed_mask(asm.n_dof, fixed))
    return m, nmap, asm, asm.matrix(), asm.mass_data()


@pytest.mark.parametrize("periodic", [False, True])
def test_shifted_view_equals_the_assembled_shifted_matrix(periodic):
    m, nmap, asm, A, mass = tangent_and_mass(periodic)
    op = BSROperator(A)
    free = ~dirichlet_mask(op)
    Mf = asm.bsr(mass).masked(free)
    sigma = 0.37
    B = ShiftedView(op, sigma, Mf)
    # the assembled reference: blocks of A + sigma D_f (M* (x) I3) D_f
    D = sp.diags(free.astype(float))
    Mfull = sp.csr_matrix(asm.bsr(mass).tobsr())
    Bref = (sp.csr_matrix(A) + sigma * (D @ Mfull @ D)).tocsr()
    x = np.random.default_rng(1).standard_normal(A.shape[0])
    assert np.allclose(B @ x, Bref @ x, rtol=1e-13, atol=1e-13 * np.abs(Bref @ x).max())
    assert np.allclose(B.diagonal(), Bref.diagonal(), rtol=1e-14, atol=0)
    Bb = B.assembled()
    assert abs(sp.csr_matrix(Bb) - Bref).max() <= 1e-14 * abs(Bref).max()
    assert np.allclose(B.block_diagonal(), BSROperator(Bb).block_diagonal(), rtol=1e-14, atol=0)
    # M_f vanishes on the constraints: B keeps A's identity rows
    assert np.array_equal(dirichlet_mask(B), dirichlet_mask(BSROperator(Bb)))
    # the line blocks of the view are those of the assembled B
    st = LineStructure(m.lattice, nmap)
    r = np.random.default_rng(2).standard_normal(A.shape[0])
    y_view, y_ref = LineBlocks(B, st).solve(r), LineBlocks(BSROperator(Bb), st).solve(r)
    assert np.allclose(y_view, y_ref, rtol=1e-10, atol=1e-12 * np.abs(y_ref).max())
    # the coarse Galerkin operator: A_c + sigma P^T M_f P against P^T B P
    p = PMultigrid(m, nmap, coarse_direct_below=10**7)
    p.update(B)
    p.build_coarse()
    Ac_view = sp.csr_matrix(p.Ac)
    P = p.P
    Ac_ref = (P.T @ Bref @ P)
    Ac_ref = 0.5 * (Ac_ref + Ac_ref.T)
    assert abs(Ac_view - Ac_ref).max() <= 1e-12 * abs(Ac_ref).max()


def test_scalar_mass_blocks_and_the_in_place_shift():
    """M* = m_ab I3: ScalarBSR's product, diagonal and blocks agree, and add_scaled with the scalars
    adds s m_ab I3 to the tangent's blocks."""
    m, nmap, asm, A, mass = tangent_and_mass(False)
    M = asm.bsr(mass)
    assert isinstance(M, ScalarBSR) and mass.shape == (asm.indices.size,)
    full = M.tobsr()
    x = np.random.default_rng(3).standard_normal(A.shape[0])
    assert np.allclose(M @ x, full @ x, rtol=1e-13, atol=1e-16)
    assert np.allclose(M.diagonal(), full.diagonal(), rtol=0, atol=0)
    assert np.isclose(np.ones(A.shape[0]) @ (M @ np.ones(A.shape[0])), 3 * asm.volumes.sum(), rtol=1e-13)
    data = asm.data.copy()
    add_scaled(data, 0.5, mass)
    # (a + s m) - a: the round-off of the subtraction, ~eps max|a|
    assert np.allclose(data - asm.data, 0.5 * full.data, rtol=0, atol=4 * np.finfo(float).eps * np.abs(asm.data).max())
    with pytest.raises(ValueError, match="same shape"):
        add_scaled(data, 1.0, mass[:-1])
