"""Viscous stabilisation (ABAQUS-style) passes the wrinkling bifurcation; negative curvature is reported.

Periodic plane-strain strip of one theory wavelength, mu_f/mu_s = 10, 1 % h noise, ramp to
1.15 eps_c in increments of 0.15 eps_c.  Static Newton from the homogeneous predictor lands
on the near-flat branch, which is unstable past eps_c (the tangent has negative
eigenvalues: a saddle); the stabilised ramp (dissipated-energy fraction 2e-4) moves to the
wrinkled branch: amplitude ~ h instead of the noise, a stable equilibrium of lower energy,
with ALLSD/ALLIE <= 0.05 throughout.
"""

import numpy as np
import pytest

from wrinkletk import theory
from wrinkletk.fe import assembly as fa
from wrinkletk.fe import bcs
from wrinkletk.fe import elements as el
from wrinkletk.fe import mesh as fm
from wrinkletk.fe.linsolve import DirectSolver
from wrinkletk.fe.loading import ramp
from wrinkletk.fe.stabilize import Stabilization

MU = 10.0


@pytest.mark.parametrize("name", ["hex20", "hex8fbar"])
def test_unit_density_mass(name):
    rule = el.element_rule(name)
    m = fm.box_mesh(3.0, 2.0, 2.0, 3, 2, element=rule.mesh_element, film_layers=2, noise=0.05)
    asm = fa.Assembler(m, rule)
    M = asm.bsr(asm.mass_data())
    for comp in range(3):
        one = np.zeros(asm.n_dof)
        one[comp::3] = 1.0
        assert np.isclose(one @ (M @ one), asm.volumes.sum(), rtol=1e-13)  # int rho dV, rho = 1
    Md = M.toarray()
    assert np.allclose(Md, Md.T, atol=1e-15)
    assert np.linalg.eigvalsh(Md).min() > 0  # consistent mass: positive definite
    # unknowns of a periodic assembler carry the mass of all their images
    nm = bcs.periodic_node_map(m)
    a2 = fa.Assembler(m, rule, node_map=nm)
    one = np.zeros(a2.n_dof)
    one[2::3] = 1.0
    assert np.isclose(one @ (a2.bsr(a2.mass_data()) @ one), asm.volumes.sum(), rtol=1e-13)


def test_calibration_formula():
    """c = f W_1 T / (du^T M du) (ABAQUS dissipated energy fraction); dissipation = c/dt du M du."""
    M = np.diag([2.0, 3.0])
    st = Stabilization(np.empty(0), fraction=2e-4, period=0.5)
    du = np.array([0.1, 0.2])
    c = st.calibrate(10.0, du, M)
    assert np.isclose(c, 2e-4 * 10.0 * 0.5 / (0.02 + 0.12))
    assert np.isclose(st.dissipation(du, 0.01, M), c / 0.01 * 0.14)


def strip_problem():
    th = theory.onset(MU)
    L, nx = th.wavelength, 10
    m = fm.box_mesh(L, L / nx, 1.5 * L, nx, 1, element="hex20", film_layers=3, grading=1.3, noise=0.01, seed=1,
                    periodic=(0, 1))
    nm = bcs.periodic_node_map(m)
    asm = fa.Assembler(m, el.element_rule("hex20"), node_map=nm)
    return th, m, nm, asm, bcs.periodic_dofs(m, nm, plane_strain=True)


def run(asm, fixed, th, stab):
    return ramp(asm, fixed, DirectSolver(), [1.15 * th.eps_c], lambda e: dict(mu_f=MU, eps_p=e, energy_per="expanded"),
                stretch=lambda e: theory.homogeneous_state(e, MU).l, d0=0.15 * th.eps_c, d_max=0.15 * th.eps_c,
                stab=stab, inertia=True)


def top_ptp(m, nm, u):
    top = m.sets["top"]
    z = m.X[top, 2] + bcs.expand_field(nm, u)[top, 2]
    return z.max() - z.min()


def test_stabilisation_passes_the_bifurcation_static_newton_does_not():
    th, m, nm, asm, fixed = strip_problem()
    noise_ptp = top_ptp(m, nm, np.zeros((asm.n_nodes, 3)))
    static = run(asm, fixed, th, None)
    _, u_s, res_s = static.snapshots[-1]
    assert res_s.converged
    assert static.history[-1]["n_negative"] >= 1  # a saddle: negative curvature reported
    assert top_ptp(m, nm, u_s) < 3 * noise_ptp

    st = Stabilization(asm.mass_data(), fraction=2e-4)
    out = run(asm, fixed, th, st)
    _, u, res = out.snapshots[-1]
    last = out.history[-1]
    assert last["kind"] == "static" and last["static"] and res.converged
    assert last["n_negative"] == 0  # a stable equilibrium
    assert top_ptp(m, nm, u) > 0.5  # wrinkles of amplitude ~ h, not the 1 % noise
    assert res.energy < res_s.energy  # below the saddle
    assert any(h.get("negative") for h in out.history)  # the passage was detected
    ratios = [h["ratio"] for h in out.history if h.get("ok") and "ratio" in h]
    assert max(ratios) <= 0.05 and max(ratios) > 0  # ALLSD / ALLIE logged and within the ABAQUS limit
    assert st.c > 0 and np.isclose(out.history[0]["c"], st.c)  # calibrated at the first increment, kept
