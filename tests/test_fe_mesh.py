"""Structured bilayer mesh: counts, layers, grading, node sets, noise with consistent mid-edge nodes."""

import math

import numpy as np
import pytest

from wrinkletk.errors import InputError
from wrinkletk.fe import elements as el
from wrinkletk.fe import mesh as fm
from wrinkletk.scene import Scene


def n_nodes_expected(element, nx, ny, nz):
    corners = (nx + 1) * (ny + 1) * (nz + 1)
    if element == "hex8":
        return corners
    return corners + nx * (ny + 1) * (nz + 1) + (nx + 1) * ny * (nz + 1) + (nx + 1) * (ny + 1) * nz


@pytest.mark.parametrize("element", ["hex8", "hex20"])
def test_counts_and_conformity(element):
    m = fm.box_mesh(6.0, 4.0, 5.0, 3, 2, element=element, film_layers=3)
    nx, ny, nz = m.shape
    assert (nx, ny) == (3, 2)
    assert m.n_elements == nx * ny * nz
    assert m.n_nodes == n_nodes_expected(element, nx, ny, nz)
    assert m.conn.dtype == np.int32 and m.conn.shape[1] == el.get(element).npe
    # every node is used, no element repeats a node
    assert np.unique(m.conn).size == m.n_nodes
    assert all(np.unique(row).size == row.size for row in m.conn)
    # conformity: an interior corner node is shared by 8 elements
    count = np.bincount(m.conn.ravel(), minlength=m.n_nodes)
    lat = m.lattice
    mm = 2 if element == "hex20" else 1
    interior_corner = np.all(lat % mm == 0, axis=1) & np.all(lat > 0, axis=1) & np.all(
        lat < np.array([mm * nx, mm * ny, mm * nz]), axis=1)
    assert interior_corner.any()
    assert np.all(count[interior_corner] == 8)
    if element == "hex20":
        # an interior mid-edge node is shared by 4 elements
        interior_mid = (np.sum(lat % 2, axis=1) == 1) & np.all(lat > 0, axis=1) & np.all(
            lat < np.array([2 * nx, 2 * ny, 2 * nz]), axis=1)
        assert interior_mid.any() and np.all(count[interior_mid] == 4)


@pytest.mark.parametrize("element", ["hex8", "hex20"])
def test_cells_fill_box_with_right_orientation(element):
    Lx, Ly, H = 6.0, 4.0, 5.0
    m = fm.box_mesh(Lx, Ly, H, 3, 2, element=element, film_layers=3)
    lo = m.X[m.conn[:, 0]]
    hi = m.X[m.conn[:, 6]]  # corner (+1, +1, +1)
    ext = hi - lo
    assert np.all(ext > 0)  # right-handed local order
    assert math.isclose(np.prod(ext, axis=1).sum(), Lx * Ly * (H + 1.0), rel_tol=1e-13)
    assert math.isclose(m.X[:, 2].min(), -H) and math.isclose(m.X[:, 2].max(), 1.0)
    for name, axis, val in [("xmin", 0, 0.0), ("xmax", 0, Lx), ("ymin", 1, 0.0), ("ymax", 1, Ly),
                            ("bottom", 2, -H), ("top", 2, 1.0)]:
        ids = m.sets[name]
        assert ids.dtype == np.int32
        assert np.all(m.X[ids, axis] == val)
        assert np.sum(m.X[:, axis] == val) == ids.size


@pytest.mark.parametrize("element", ["hex8", "hex20"])
@pytest.mark.parametrize("film_layers", [3, 4])
def test_film_layers_and_grading(element, film_layers):
    dx = 1.5
    m = fm.box_mesh(6.0, 6.0, 30.0, 4, 4, element=element, film_layers=film_layers, grading=1.3, max_aspect=2.0)
    z = m.z_levels
    t = np.diff(z)
    film = t[m.n_sub:]
    assert film.size == film_layers
    assert np.allclose(film, 1.0 / film_layers, rtol=0, atol=1e-15)
    assert np.all(m.layer[m.cell[:, 2] >= m.n_sub] == fm.FILM)
    assert np.all(m.layer[m.cell[:, 2] < m.n_sub] == fm.SUBSTRATE)
    assert np.all(m.X[m.sets["film"], 2] >= 0.0)
    sub = t[:m.n_sub][::-1]  # from the interface downwards
    assert math.isclose(sub.sum(), 30.0, rel_tol=1e-13)
    assert math.isclose(sub[0], 1.0 / film_layers, rel_tol=1e-13)
    ratio = sub[1:] / sub[:-1]
    assert np.all(ratio <= 1.5 + 1e-12) and np.all(ratio >= 1.0 - 1e-12)  # graded, coarser downwards
    assert np.all(ratio[: 3] > 1.29)  # geometric at the top
    assert sub.max() <= 1.5 * 2.0 * dx + 1e-12  # capped (last layer may take up to 1.5 x)


def test_substrate_levels_edge_cases():
    t = fm.substrate_levels(1.0, 0.4, 1.0)
    assert math.isclose(t.sum(), 1.0) and t.size == 2  # 0.4 + 0.6 (0.2 remainder merged)
    with pytest.raises(InputError, match="grading"):
        fm.substrate_levels(1.0, 0.4, 0.9)


def test_in_plane_spacing_from_wavelength():
    lam, epw = 9.3, 10.0
    m = fm.bilayer_mesh(40.0, 20.0, 20.0, lam, element="hex8", elements_per_wavelength=epw)
    nx, ny, _ = m.shape
    assert nx == math.ceil(40.0 * epw / lam) and ny == math.ceil(20.0 * epw / lam)
    assert 40.0 / nx <= lam / epw and 40.0 / (nx - 1) > lam / epw


def test_noise_moves_only_top_corners_and_keeps_midside_consistent():
    amp = 0.01
    clean = fm.box_mesh(30.0, 30.0, 4.0, 40, 40, element="hex20", film_layers=3)
    noisy = fm.box_mesh(30.0, 30.0, 4.0, 40, 40, element="hex20", film_layers=3, noise=amp, seed=7)
    d = noisy.X - clean.X
    assert np.all(d[:, :2] == 0.0)
    moved = np.flatnonzero(d[:, 2] != 0.0)
    lat = noisy.lattice
    top_corner = (lat[:, 2] == lat[:, 2].max()) & (lat[:, 0] % 2 == 0) & (lat[:, 1] % 2 == 0)
    assert np.all(d[top_corner, 2] != 0.0)
    # only nodes of the top face and the vertical mid-edge nodes just below it move
    assert np.all(lat[moved, 2] >= lat[:, 2].max() - 1)
    dz = d[top_corner, 2]
    assert abs(dz.std() / amp - 1.0) < 0.06 and abs(dz.mean()) < 4 * amp / math.sqrt(dz.size)
    # every mid-edge node at the midpoint of its edge, in every element
    Xe = noisy.X[noisy.conn]
    edges = [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7)]
    for n, (a, b) in enumerate(edges):
        assert np.allclose(Xe[:, 8 + n], 0.5 * (Xe[:, a] + Xe[:, b]), rtol=0, atol=1e-14)
    # seeded: same seed, same noise; other seed, other noise
    again = fm.box_mesh(30.0, 30.0, 4.0, 40, 40, element="hex20", film_layers=3, noise=amp, seed=7)
    other = fm.box_mesh(30.0, 30.0, 4.0, 40, 40, element="hex20", film_layers=3, noise=amp, seed=8)
    assert np.array_equal(again.X, noisy.X) and not np.array_equal(other.X, noisy.X)


def test_hex8_noise_same_field_on_same_lattice():
    a = fm.box_mesh(10.0, 10.0, 3.0, 5, 5, element="hex8", noise=0.01, seed=3)
    top = a.top_grid()
    assert top.shape == (6, 6) and np.all(top >= 0)
    assert np.all(a.X[top, 2] != 1.0)


def test_scene_mesh_uses_depth_wavelengths_and_scene_keys():
    s = Scene.default().with_overrides(["geometry.Lx=20", "geometry.Ly=10", "fe.element='hex8'",
                                        "fe.depth_wavelengths=2", "imperfection.amplitude=0"])
    m = fm.scene_mesh(s, wavelength=10.0)
    assert math.isclose(m.depth, 20.0)
    assert m.shape[:2] == (20, 10)
    assert np.all(m.X[m.sets["top"], 2] == 1.0)


def test_bad_element_is_input_error():
    with pytest.raises(InputError, match="fe.element"):
        fm.box_mesh(1.0, 1.0, 1.0, 1, 1, element="tet4")
