"""Periodic in-plane boundary conditions and the FE onset of wrinkling against the exact theory.

Onset (issue 5, item 8): on a periodic plane-strain strip of length L the FE tangent at the
homogeneous state loses positive definiteness at eps_c^FE(L); the exact theory gives the
neutral curve eps_c(k = 2 pi/L) for the same depth and roller bottom.  Because the FE
space is a subspace of the continuous one and the Gauss rule integrates the second
variation at the homogeneous state exactly (constant moduli per layer, affine elements),
eps_c^FE(L) >= eps_c(L) (Rayleigh-Ritz), and it must come within 1 %.  The minimum over L
(fitted through three strips) gives the FE eps_c and wavelength, within 1 % of theory.onset.
"""

import math

import numpy as np
import pytest

from wrinkletk import theory
from wrinkletk.fe import assembly as fa
from wrinkletk.fe import bcs
from wrinkletk.fe import elements as el
from wrinkletk.fe import mesh as fm
from wrinkletk.fe import onset as fo
from wrinkletk.fe.linsolve import DirectSolver
from wrinkletk.fe.newton import newton
from wrinkletk.fe.states import homogeneous_displacement


def test_periodic_node_map_identifies_images_only():
    m = fm.box_mesh(3.0, 2.0, 2.0, 3, 2, element="hex20", film_layers=2, grading=1.5)
    nm = bcs.periodic_node_map(m, (0, 1))
    n_unknown = nm.max() + 1
    assert np.array_equal(np.unique(nm), np.arange(n_unknown))
    # nodes sharing an unknown differ by a multiple of (Lx, Ly, 0)
    first = np.zeros(n_unknown, int)
    first[nm[::-1]] = np.arange(m.n_nodes)[::-1]
    d = m.X - m.X[first[nm]]
    assert np.allclose(d[:, 2], 0.0)
    assert np.allclose(np.round(d[:, 0] / 3.0) * 3.0, d[:, 0]) and np.allclose(np.round(d[:, 1] / 2.0) * 2.0, d[:, 1])
    # lattice (2nx+1, 2ny+1) in-plane per level becomes (2nx, 2ny): count of removed nodes
    lat = m.lattice
    on_max = (lat[:, 0] == lat[:, 0].max()) | (lat[:, 1] == lat[:, 1].max())
    assert n_unknown == m.n_nodes - on_max.sum()
    u = np.random.default_rng(0).standard_normal((n_unknown, 3))
    assert np.array_equal(bcs.reduce_field(nm, bcs.expand_field(nm, u)), u)


def test_periodic_noise_is_periodic():
    m = fm.box_mesh(4.0, 3.0, 2.0, 4, 3, element="hex20", film_layers=2, noise=0.05, seed=3, periodic=(0, 1))
    top = m.sets["top"]
    X = m.X[top]
    z0 = {(round(x, 9) % 4.0, round(y, 9) % 3.0): z for x, y, z in X}
    for x, y, z in X:
        assert z == z0[(round(x, 9) % 4.0, round(y, 9) % 3.0)]
    assert np.std(X[:, 2]) > 0.01


@pytest.mark.parametrize("name", ["hex20", "hex8fbar"])
def test_periodic_homogeneous_state(name):
    """Periodic sides, roller bottom: Newton from u = 0 reaches the exact homogeneous state."""
    rule = el.element_rule(name)
    m = fm.box_mesh(3.0, 2.0, 3.0, 3, 2, element=rule.mesh_element, film_layers=3, grading=1.3)
    nm = bcs.periodic_node_map(m)
    asm = fa.Assembler(m, rule, node_map=nm)
    asm.set_layers(mu_f=10.0, eps_p=0.05, energy_per="expanded")
    fixed = bcs.periodic_dofs(m, nm)
    res = newton(asm, np.zeros((asm.n_nodes, 3)), fixed, DirectSolver(), rtol=1e-13, atol=1e-13, max_iter=15)
    assert res.converged
    l = theory.homogeneous_state(0.05, 10.0, energy_per="expanded").l
    u = bcs.expand_field(nm, res.u)
    assert np.abs(u - homogeneous_displacement(m, l)).max() < 1e-10
    assert l - 1.0 > 0.05


@pytest.mark.parametrize("mu_ratio", [10.0, 100.0])
def test_strip_onset_matches_exact_theory(mu_ratio):
    """Hex20 strips at L = lambda_c (1 + s), s = -5 %, 0, +5 %; depth 3 lambda_c, 10 elements per L."""
    d = fo.fe_onset(mu_ratio, rel_lengths=(-0.05, 0.0, 0.05), elements_per_wavelength=10, depth_wavelengths=3.0)
    th = theory.onset(mu_ratio, depth=d["depth"])
    for s in d["strips"]:
        assert s["n_waves"] == 1
        assert s["residual"] < 1e-10 * mu_ratio  # the homogeneous state is in equilibrium
        rel = s["eps_c_fe"] / s["eps_c_theory"] - 1.0
        assert -1e-6 <= rel < 0.01, s  # Rayleigh-Ritz: FE is never below the exact neutral curve
    assert abs(d["eps_c_fe"] / th.eps_c - 1.0) < 0.01
    assert abs(d["wavelength_fe"] / th.wavelength - 1.0) < 0.01
    # the shortest strip is off-critical: its onset is higher than at L = lambda_c
    assert d["strips"][0]["eps_c_fe"] > d["strips"][1]["eps_c_fe"]


@pytest.mark.slow
@pytest.mark.parametrize("mu_ratio", [10.0, 100.0])
def test_strip_onset_3d_five_lengths(mu_ratio):
    """Without the plane-strain constraint (u_y free, periodic in y) the same mode comes first;
    five strips +-10 %, 12 elements per wavelength: eps_c and wavelength within 0.3 %."""
    th_inf = theory.onset(mu_ratio)
    H = 3.0 * th_inf.wavelength
    th = theory.onset(mu_ratio, depth=H)
    st = fo.strip(th.wavelength, H, 12, mu_ratio, plane_strain=False)
    r = fo.strip_onset(st, theory.neutral_curve(th.k_c, mu_ratio, depth=H))
    assert np.abs(r.mode[:, 1]).max() < 1e-8
    assert 0 <= r.eps_c / th.eps_c - 1 < 0.003
    d = fo.fe_onset(mu_ratio, elements_per_wavelength=12, depth_wavelengths=3.0)
    assert abs(d["eps_c_fe"] / th.eps_c - 1.0) < 0.003
    assert abs(d["wavelength_fe"] / th.wavelength - 1.0) < 0.003
