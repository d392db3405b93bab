"""Lattice sites, Voronoi coordination and defects on synthetic fields with known answers."""

import numpy as np
import pytest
from scipy.spatial import Delaunay

from wrinkletk.analysis import analyze, synthetic as S
from wrinkletk.analysis.voronoi import tessellate

LAM = 10.0
A = 2 * LAM / np.sqrt(3)  # nearest-neighbour spacing of the hexagonal lattice
N1, N2 = 24, 14
LX, LY = N1 * A, N2 * np.sqrt(3) * A


def dipole(xc, yc, c=(1, -1, 0), sep=(3 * A, A)):
    """Two opposite penta-hepta defects (total winding zero, as a torus requires)."""
    return [(xc, yc, c), (xc + sep[0], yc + sep[1], tuple(-v for v in c))]


@pytest.mark.parametrize("sign,polarity", [(1, "bumps"), (-1, "dimples")])
@pytest.mark.parametrize("noise", [0.0, 0.3])
def test_perfect_hexagons_have_no_defects(sign, polarity, noise):
    w, x, y = S.hexagons(N1, N2, LAM, sign=sign, noise=noise, seed=3)
    a = analyze(w, x, y, periodic=True)
    assert a.polarity == polarity
    assert a.n_sites == a.n_cells == 2 * N1 * N2
    assert a.counts == {"4": 0, "5": 0, "6": 2 * N1 * N2, "7": 0, "8": 0}
    assert a.defects == 0 and a.euler_sum == 0
    assert a.psi6 > 0.99 and a.psi6_local > 0.99
    assert a.pattern == "hexagons"
    assert a.wavelength == pytest.approx(LAM, rel=1e-3)


def test_sites_sit_on_the_lattice():
    """Sub-pixel sites of a perfect lattice lie on the analytic maxima (a x, a y / 2 ...)."""
    w, x, y = S.hexagons(N1, N2, LAM, px=9.3)  # pixel grid incommensurate with the lattice
    a = analyze(w, x, y)
    # maxima of sum cos(k e_j . r): r = i a1 + j a2 with a1 = (a, 0), a2 = (a/2, sqrt(3) a / 2)
    u = a.sites[:, 1] / (np.sqrt(3) * A / 2)
    v = (a.sites[:, 0] - u * A / 2) / A
    err = np.hypot((v - np.rint(v)) * A, (u - np.rint(u)) * np.sqrt(3) * A / 2)
    assert err.max() < 0.02 * A


@pytest.mark.parametrize("noise", [0.0, 0.3])
def test_one_dipole_gives_two_5_7_pairs(noise):
    wind = dipole(0.3 * LX, 0.4 * LY)
    w, x, y = S.hexagons(N1, N2, LAM, windings=wind, noise=noise, seed=5)
    a = analyze(w, x, y)
    assert a.counts["5"] == 2 and a.counts["7"] == 2
    assert a.counts["4"] == a.counts["8"] == 0
    assert a.euler_sum == 0
    assert a.dislocations == 2
    assert [(c.size, c.charge) for c in a.clusters] == [(2, 0), (2, 0)]
    # each 5-7 pair sits within about one lattice spacing of a winding point
    for x0, y0, _ in wind:
        d = min(np.hypot(c.x - x0, c.y - y0) for c in a.clusters)
        assert d < 1.5 * A
    assert 0.95 < a.psi6 < 0.999
    assert a.pattern == "hexagons"


@pytest.mark.parametrize("noise", [0.0, 0.3])
def test_two_dipoles_give_four_5_7_pairs(noise):
    wind = dipole(0.3 * LX, 0.4 * LY) + dipole(0.6 * LX, 0.75 * LY, c=(0, 1, -1), sep=(3 * A, 0))
    w, x, y = S.hexagons(N1, N2, LAM, windings=wind, noise=noise, seed=7)
    a = analyze(w, x, y)
    assert (a.counts["5"], a.counts["7"], a.defects) == (4, 4, 8)
    assert a.dislocations == 4 and a.euler_sum == 0


def test_bounded_grid_excludes_border_cells():
    """A crop of the lattice that is not a period: border cells are not counted, the rest are 6."""
    w, x, y = S.hexagons(LAM, box=(230.3, 201.7), noise=0.2, seed=1)
    a = analyze(w, x, y, periodic=False)
    assert not a.periodic
    assert 0.6 * a.n_sites < a.n_cells < 0.95 * a.n_sites
    assert a.counts["6"] == a.n_cells and a.defects == 0
    assert a.pattern == "hexagons"
    # counted cells keep about a lattice spacing from the edges
    s = a.sites[a.counted]
    edge = np.minimum.reduce([s[:, 0] - x[0], x[-1] - s[:, 0], s[:, 1] - y[0], y[-1] - s[:, 1]])
    assert edge.min() > 0.5 * A


def test_bounded_grid_single_penta_hepta():
    w, x, y = S.hexagons(LAM, box=(230.3, 201.7), windings=[(115.0, 100.0, (1, -1, 0))])
    a = analyze(w, x, y, periodic=False)
    assert (a.counts["5"], a.counts["7"], a.defects, a.dislocations) == (1, 1, 2, 1)
    c = a.clusters[0]
    assert np.hypot(c.x - 115.0, c.y - 100.0) < 1.5 * A


def test_swift_hohenberg_polycrystal_charge_neutral():
    """A hexagonal polycrystal has many defects, but on the torus sum(6 - n) = 0 exactly."""
    w, x, y = S.swift_hohenberg(n=192, r=0.1, g=1.0, steps=150, seed=2)
    a = analyze(w, x, y)
    assert a.defects > 10
    assert a.euler_sum == 0
    assert sum((6 - int(k)) * v for k, v in a.counts.items()) == 0
    assert a.psi6_local > 0.6 > a.psi6  # grains: locally hexagonal, globally not
    assert a.pattern == "hexagons"


def test_site_straddling_the_periodic_seam_is_one_site():
    """A single bump cut by the box edge (and a plateau across it) gives one site, not two or four."""
    n = 64
    x = np.arange(n, dtype=float)
    X, Y = np.meshgrid(x, x)
    dxw = np.minimum(np.abs(X - 0.0), n - np.abs(X - 0.0))
    dyw = np.minimum(np.abs(Y - 0.0), n - np.abs(Y - 0.0))
    w = np.exp(-(dxw ** 2 + dyw ** 2) / 20)
    from wrinkletk.analysis.field import check_grid
    from wrinkletk.analysis.peaks import find_sites

    f, g = check_grid(w, x, x, True)
    pts, _ = find_sites(f, g, radius=8.0)
    assert len(pts) == 1
    assert min(pts[0][0], n - pts[0][0]) < 1e-6 and min(pts[0][1], n - pts[0][1]) < 1e-6
    flat_top = np.minimum(w, 0.9)  # plateau of 0.9 straddling both seams
    pts, _ = find_sites(flat_top, g, radius=8.0)
    assert len(pts) == 1
    assert min(pts[0][0], n - pts[0][0]) < 0.5 and min(pts[0][1], n - pts[0][1]) < 0.5


def _brute_force_periodic_sides(p, L):
    """Sides on the torus from a Delaunay of the full 5 x 5 tiling (a slower, independent way)."""
    n = len(p)
    shifts = [(i, j) for i in range(-2, 3) for j in range(-2, 3)]
    allp = np.concatenate([p + np.array(s) * L for s in shifts])
    tri = Delaunay(allp)
    ind, nbr = tri.vertex_neighbor_vertices
    centre = shifts.index((0, 0))
    return np.diff(ind)[centre * n:(centre + 1) * n]


@pytest.mark.parametrize("kind", ["poisson", "jittered_square"])
def test_periodic_tessellation_matches_full_tiling(kind):
    rng = np.random.default_rng(11)
    L = 20.0
    if kind == "poisson":
        p = rng.uniform(0, L, (400, 2))
    else:  # co-circular quadruples everywhere, broken only by the internal offset
        g = np.arange(20) + 0.5
        p = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    t = tessellate(p, (0.0, 0.0, L, L), periodic=True)
    sides = t.coordination()
    assert (6 - sides).sum() == 0
    if kind == "poisson":
        assert np.array_equal(sides, _brute_force_periodic_sides(p, L))
    else:
        assert np.array_equal(t.coordination(0.1), np.full(len(p), 4))


def test_sparse_sites_need_wider_images():
    """Two sites only (far apart compared with 3 a): the images are widened until the star is right."""
    p = np.array([[1.0, 1.0], [6.0, 3.0]])
    t = tessellate(p, (0.0, 0.0, 10.0, 10.0), periodic=True)
    assert (6 - t.coordination()).sum() == 0
    assert np.array_equal(t.coordination(), _brute_force_periodic_sides(p, 10.0))
