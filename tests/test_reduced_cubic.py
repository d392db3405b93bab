"""Cubic symmetry-breaking term (issue 3 item 3): its coefficient, its normalisation, and pattern
selection: at mu_ratio 10 just above onset hexagonal dents beat stripes and squares (relaxed unit-cell
energies and a run from noise); at mu_ratio 1000 the effect is negligible (the ranking is unchanged)."""

import math

import numpy as np
import pytest
from scipy import ndimage
from scipy.spatial import Delaunay

from wrinkletk.reduced import cubic
from wrinkletk.reduced import onset as onset_link
from wrinkletk.reduced.cells import lattice_energies, lattice_energy
from wrinkletk.reduced.energy import Material, ReducedEnergy
from wrinkletk.reduced.grid import Grid
from wrinkletk.reduced.model import ReducedModel
from wrinkletk.scene import Scene

EP = "expanded"


def test_auto_coefficient_is_the_exact_triad_coefficient():
    from wrinkletk.theory_cubic import cubic_coefficient

    mat = Material(10.0, 20.0, math.inf, EP)
    assert cubic.auto_C3(mat) == cubic_coefficient(10.0, 20.0, math.inf, energy_per=EP)
    assert cubic.auto_C3(mat) > cubic.auto_C3(Material(1000.0, 20.0, math.inf, EP)) > 0


def test_thin_film_coefficient_matches_theory_cubic_for_incompressible_layers():
    from wrinkletk.theory_cubic import cubic_coefficient

    assert cubic.thin_film_C3(1e5) == pytest.approx(cubic_coefficient(1e5, 1e5, math.inf, energy_per=EP), abs=5e-4)


def test_thin_film_coefficient():
    # incompressible substrate: the exact thin-film value 1/4 (notes Sec. 4.2, Cheewaruangroj & Biggins)
    assert cubic.thin_film_C3(1e6) == pytest.approx(0.25, abs=2e-4)
    # the paper's K/mu = 20: smaller, still positive (dents); K/mu = 3: changes sign (bumps)
    assert 0.15 < cubic.thin_film_C3(20.0) < 0.20
    assert cubic.thin_film_C3(3.0) < 0 < cubic.thin_film_C3(5.0)


def test_cubic_energy_of_a_triad_on_the_critical_circle():
    """E3 = C3 mu_s k_c^2 a1 a2 a3 for w = sum a_j cos(k_j.x), |k_j| = k_c."""
    mat = Material(10.0, 20.0, math.inf, EP)
    kc = 0.6
    lam = 2 * math.pi / kc
    g = Grid(2 * lam, 2 * lam / math.sqrt(3), 32, 20)
    X, Y = np.meshgrid(g.x, g.y)
    a = np.array([0.01, -0.02, 0.015])
    w = (a[0] * np.cos(kc * X) + a[1] * np.cos(kc * (-X / 2 + math.sqrt(3) / 2 * Y))
         + a[2] * np.cos(kc * (-X / 2 - math.sqrt(3) / 2 * Y)))
    wh = np.where(g.mask, g.forward(w), 0.0)
    e0 = ReducedEnergy(g, mat, C3=0.0, k_c=kc)
    e1 = ReducedEnergy(g, mat, C3=0.3, k_c=kc)
    for e in (e0, e1):
        e.set_load(0.07)
    assert e1.energy(wh) - e0.energy(wh) == pytest.approx(0.3 * kc ** 2 * a.prod(), rel=1e-10)


def relaxed_energy(mu, factor, kind, C3):
    return lattice_energy(Material(mu, 20.0, math.inf, EP), factor, kind, C3)


def energies(mu, factor, C3):
    return lattice_energies(Material(mu, 20.0, math.inf, EP), factor, C3)


def test_hexagonal_dents_have_the_lowest_energy_at_ratio_10_just_above_onset():
    C3 = cubic.auto_C3(Material(10.0, 20.0, math.inf, EP))
    E = energies(10.0, 1.05, C3)
    assert all(E[k] < 0 for k in E)
    assert E["dents"] < E["squares"] < E["stripes"]
    assert E["dents"] < E["bumps"]
    # without the term, plain FvK ranks squares first (Audoly & Boudaoud; Cai et al.): the term does it
    E0 = energies(10.0, 1.05, 0.0)
    assert E0["squares"] < min(E0["dents"], E0["stripes"])


def test_cubic_term_negligible_at_ratio_1000():
    C3 = cubic.auto_C3(Material(1000.0, 20.0, math.inf, EP))
    E = energies(1000.0, 1.05, C3)
    E0 = energies(1000.0, 1.05, 0.0)
    assert E["squares"] < E["dents"]  # hexagons do not win
    gain_1000 = E["dents"] / E0["dents"] - 1
    C3_10 = cubic.auto_C3(Material(10.0, 20.0, math.inf, EP))
    gain_10 = relaxed_energy(10.0, 1.05, "dents", C3_10) / relaxed_energy(10.0, 1.05, "dents", 0.0) - 1
    assert 0 < gain_1000 < 0.1 and gain_1000 < gain_10 / 3


def minima_order(w, Lx, Ly):
    """Number of local minima (dents), their coordination counts and mean |psi6| (periodic Delaunay)."""
    mn = (w == ndimage.minimum_filter(w, size=5, mode="wrap")) & (w < 0)
    iy, ix = np.nonzero(mn)
    ny, nx = w.shape
    P = np.c_[ix * Lx / nx, iy * Ly / ny]
    n = len(P)
    imgs = np.concatenate([P + [dx * Lx, dy * Ly] for dx in (-1, 0, 1) for dy in (-1, 0, 1)])
    base = 4 * n  # the (0, 0) image block
    nb = [set() for _ in range(n)]
    for simp in Delaunay(imgs).simplices:
        for a in simp:
            if base <= a < base + n:
                nb[a - base].update(int(b) for b in simp if b != a)
    psi, coord = [], []
    for i in range(n):
        d = imgs[sorted(nb[i])] - P[i]
        psi.append(abs(np.mean(np.exp(6j * np.arctan2(d[:, 1], d[:, 0])))))
        coord.append(len(d))
    return n, np.bincount(coord, minlength=9), float(np.mean(psi))


@pytest.mark.parametrize("cub", ["auto", "off"])
def test_run_from_noise_at_ratio_10_gives_hexagonal_dents(cub):
    eps_c, kc, _ = onset_link.onset(10.0, 20.0, math.inf, EP)
    lam = 2 * math.pi / kc
    Lx, Ly = 8 * lam, 7 * 2 * lam / math.sqrt(3)  # holds a 56-cell hexagonal lattice
    s = Scene.default().with_overrides([
        "material.mu_ratio=10", f"material.energy_per='{EP}'", f"geometry.Lx={Lx}", f"geometry.Ly={Ly}",
        f"loading.eps_p=[{1.05 * eps_c}]", "reduced.points_per_wavelength=10", f"reduced.cubic='{cub}'",
        "imperfection.seed=1"])
    snap = ReducedModel(s).run().snapshots[0]
    w = snap.w - snap.w.mean()
    skew = np.mean(w ** 3) / np.mean(w ** 2) ** 1.5
    n, counts, psi6 = minima_order(w, Lx, Ly)
    if cub == "auto":
        assert skew < -0.5  # dents
        assert psi6 > 0.9 and counts[6] >= 0.9 * n
        assert abs(n - 56) <= 3
    else:  # plain FvK: up/down symmetric, disordered
        assert abs(skew) < 0.2
        assert psi6 < 0.8
