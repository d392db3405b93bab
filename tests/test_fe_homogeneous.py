"""The homogeneous confined state (PHYSICS.md Sec. 3) reproduced to 1e-10 by Newton + direct solver.

Substrate F = I; film F = diag(1, 1, l) with zero vertical stress,
    (2/3) mu_f l^(-5/3) (l^2 - 1) + (K_f / g) (l / g - 1) = 0,
and in-plane nominal stress P11 = mu_f l^(-2/3) (1 - (2 + l^2)/3) + K_f (l/g - 1)(l/g)
(mu_f, K_f the effective moduli of material.layer_constants).  Also the displacement patch
test: affine displacements prescribed on the boundary of a distorted patch are recovered
inside to round-off.
"""

import numpy as np
import pytest

from wrinkletk import material, theory
from wrinkletk.fe import assembly as fa
from wrinkletk.fe import bcs
from wrinkletk.fe import elements as el
from wrinkletk.fe import mesh as fm
from wrinkletk.fe.linsolve import DirectSolver
from wrinkletk.fe.newton import newton


def homogeneous_state(eps_p, mu_ratio, K_over_mu=20.0, energy_per="reference"):
    """(l, P11, (mu_f, K_f, g)) from wrinkletk.theory.homogeneous_state (PHYSICS.md Sec. 3)."""
    s = theory.homogeneous_state(eps_p, mu_ratio, K_over_mu=K_over_mu, energy_per=energy_per)
    return s.l, s.P11, (s.mu_f, s.K_f, s.g)


def test_reference_formula_against_material_kernel():
    """theory's l and P11 agree with P = dW/dF of material.stress at F = diag(1, 1, l)."""
    for energy_per in ("reference", "expanded"):
        l, P11, (mu, K, g) = homogeneous_state(0.08, 10.0, energy_per=energy_per)
        P = np.empty((3, 3))
        material.stress(np.diag([1.0, 1.0, l]), mu, K, g, P)
        assert abs(P[2, 2]) < 1e-12 * abs(P11)
        assert np.isclose(P[0, 0], P11, rtol=1e-14) and np.isclose(P[1, 1], P11, rtol=1e-14)
        assert l > 1.0 and P11 < 0.0


CASES = [("hex20", 0.05, 10.0, "reference"), ("hex20", 0.08, 100.0, "expanded"),
         ("hex20r", 0.05, 10.0, "reference"), ("hex8", 0.05, 10.0, "expanded"),
         ("hex8fbar", 0.1, 5.0, "reference"), ("hex8fbar", 0.004, 1000.0, "expanded")]


@pytest.mark.parametrize("name,eps_p,mu_ratio,energy_per", CASES)
def test_homogeneous_confined_state(name, eps_p, mu_ratio, energy_per):
    rule = el.element_rule(name)
    Lx, Ly = 2.0, 1.5
    m = fm.box_mesh(Lx, Ly, 3.0, 2, 2, element=rule.mesh_element, film_layers=3, grading=1.3, max_aspect=1.0)
    assert m.n_sub >= 4
    asm = fa.Assembler(m, rule)
    asm.set_layers(mu_f=mu_ratio, K_over_mu=20.0, eps_p=eps_p, energy_per=energy_per)
    fixed = bcs.roller_dofs(m)
    res = newton(asm, np.zeros((m.n_nodes, 3)), fixed, DirectSolver(), rtol=1e-13, atol=1e-13, max_iter=15)
    assert res.converged, res.history
    assert res.iterations <= 8  # quadratic convergence from the flat state
    l, P11, _ = homogeneous_state(eps_p, mu_ratio, energy_per=energy_per)
    Z = m.X[:, 2]
    u_exact = np.zeros_like(m.X)
    u_exact[:, 2] = np.where(Z > 0.0, (l - 1.0) * Z, 0.0)
    assert np.abs(res.u - u_exact).max() < 1e-10
    assert abs(l - 1.0) > 10 * eps_p * 0.1  # the film did thicken: the test is not trivial
    # reaction on the x = Lx wall: film nominal stress times film cross-section h Ly
    xmax_x = 3 * m.sets["xmax"]
    R = asm.R.reshape(-1)
    assert np.isclose(R[xmax_x].sum(), P11 * 1.0 * Ly, rtol=1e-10)
    # the free DOFs are in equilibrium to round-off
    free = np.ones(asm.n_dof, bool); free[fixed] = False
    assert np.abs(R[free]).max() < 1e-11 * abs(P11)


@pytest.mark.parametrize("name", el.RULES)
def test_displacement_patch_test(name):
    """Affine u = H X prescribed on the boundary of a distorted 2x2x2 patch: Newton recovers it inside."""
    rule = el.element_rule(name)
    m = fm.box_mesh(2.0, 1.5, 1.0, 2, 2, element=rule.mesh_element, film_layers=1, grading=1.0, max_aspect=10.0)
    bnd = np.unique(np.concatenate([m.sets[s] for s in ("xmin", "xmax", "ymin", "ymax", "bottom", "top")]))
    inner = np.setdiff1d(np.arange(m.n_nodes), bnd)
    rng = np.random.default_rng(0)
    m.X[inner] += 0.12 * rng.uniform(-1, 1, (inner.size, 3))
    asm = fa.Assembler(m, rule)
    # one material everywhere (an expanded film on a substrate would make the affine field
    # non-equilibrated at the interface)
    asm.mu[:], asm.K[:], asm.g[:] = material.layer_constants(10.0, 200.0, 0.05)
    H = np.array([[0.06, -0.08, 0.02], [0.04, -0.1, 0.03], [-0.02, 0.05, 0.12]])
    u_aff = m.X @ H.T
    fixed = (3 * bnd[:, None] + np.arange(3)).ravel().astype(np.int32)
    res = newton(asm, np.zeros_like(m.X), fixed, DirectSolver(), target=u_aff, rtol=1e-13, atol=1e-13)
    assert res.converged
    assert np.abs(res.u - u_aff).max() < 1e-12


@pytest.mark.parametrize("name,stretch", [("hex8fbar", 0.1), ("hex20", 0.05), ("hex20", 0.0)])
def test_periodic_mean_strain_homogeneous_state(name, stretch):
    """Periodic box with the y-stretch s through the periodic jump u(X, Ly) = u(X, 0) + s Ly e_y
    (bcs.make_jump_assembler): Newton from the unstretched confined state finds the stretched
    homogeneous state (film F = diag(1, 1+s, l_f), substrate diag(1, 1+s, l_s), P_33 = 0) to 1e-10,
    with the same energy as the roller box whose y wall is displaced by s Ly."""
    from wrinkletk.fe.states import homogeneous_displacement_stretched, layer_thickness_stretch

    rule = el.element_rule(name)
    mu, eps = 10.0, 0.05
    m = fm.box_mesh(2.0, 1.5, 3.0, 2, 2, element=rule.mesh_element, film_layers=3)
    nmap = bcs.periodic_node_map(m)
    asm = bcs.make_jump_assembler(m, rule, nmap)
    asm.set_layers(mu_f=mu, K_over_mu=20.0, eps_p=eps, energy_per="expanded", stretch_y=stretch)
    fixed = bcs.periodic_dofs(m, nmap)
    l0, _, _ = homogeneous_state(eps, mu, energy_per="expanded")
    u0 = bcs.reduce_field(nmap, homogeneous_displacement_stretched(m, l0, 1.0, 0.0))
    res = newton(asm, u0, fixed, DirectSolver(), rtol=1e-13, atol=1e-13, max_iter=20)
    assert res.converged, res.history
    mf, Kf, g = material.layer_constants(mu, 20.0 * mu, eps, "expanded")
    l_f = layer_thickness_stretch(mf, Kf, g, 1.0 + stretch)
    l_s = layer_thickness_stretch(1.0, 20.0, 1.0, 1.0 + stretch)
    u_ex = homogeneous_displacement_stretched(m, l_f, l_s, stretch)
    uf = asm.mesh_field(res.u)
    # the periodic pin fixes u_x, u_y of the origin only: compare up to the (zero-energy) x/y translation
    assert np.abs(uf - u_ex).max() < 1e-10
    if stretch > 0:
        assert abs(l_s - 1.0) > 1e-3 and np.abs(uf[:, 1]).max() > 0.9 * stretch * 1.5
    # the same state on rollers (y wall displaced) has the same energy
    rol = fa.Assembler(m, rule)
    rol.set_layers(mu_f=mu, K_over_mu=20.0, eps_p=eps, energy_per="expanded")
    assert np.isclose(rol.energy(u_ex), asm.energy(res.u), rtol=1e-12)
    # folded residual and tangent = P^T R, P^T K P of the mesh-level system (finite-difference check
    # of the tangent on a random direction)
    rng = np.random.default_rng(0)
    du = 1e-6 * rng.standard_normal(res.u.shape)
    du.reshape(-1)[fixed] = 0.0
    asm.assemble(res.u + du, tangent=False)
    Rp = asm.R.copy()
    asm.assemble(res.u - du, tangent=False)
    Rm = asm.R.copy()
    asm.assemble(res.u, tangent=True)
    Kdu = asm.matrix() @ du.reshape(-1)
    assert np.abs((Rp - Rm).reshape(-1) / 2 - Kdu).max() < 1e-6 * np.abs(Kdu).max()
