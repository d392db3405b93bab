"""Euler characteristic, psi_k and spectrum helpers on cases with exact answers."""

import numpy as np
import pytest

from wrinkletk.analysis.field import check_grid
from wrinkletk.analysis.order import euler_characteristic, psi
from wrinkletk.analysis.spectrum import spectrum


def disk(n, cx, cy, r):
    y, x = np.mgrid[:n, :n]
    return (x - cx) ** 2 + (y - cy) ** 2 <= r * r


@pytest.mark.parametrize("periodic", [False, True])
def test_euler_of_simple_sets(periodic):
    n = 40
    assert euler_characteristic(np.zeros((n, n)), periodic) == 0
    one = np.zeros((n, n), bool)
    one[5, 5] = True
    assert euler_characteristic(one, periodic) == 1
    two = disk(n, 10, 10, 4) | disk(n, 28, 25, 5)
    assert euler_characteristic(two, periodic) == 2
    ring = disk(n, 20, 20, 9) & ~disk(n, 20, 20, 5)
    assert euler_characteristic(ring, periodic) == 0  # one object, one hole
    diag = np.zeros((n, n), bool)
    diag[3, 3] = diag[4, 4] = True  # corner contact: 8-connected, one object
    assert euler_characteristic(diag, periodic) == 1


def test_euler_on_the_torus():
    n = 32
    full = np.ones((n, n), bool)
    assert euler_characteristic(full, True) == 0  # the torus itself
    assert euler_characteristic(full, False) == 1  # a filled square
    band = np.zeros((n, n), bool)
    band[:, 8:14] = True  # a stripe closed on itself: a cylinder
    assert euler_characteristic(band, True) == 0
    assert euler_characteristic(band, False) == 1
    holes = ~(disk(n, 8, 8, 3) | disk(n, 22, 20, 4))
    assert euler_characteristic(holes, True) == -2  # torus minus two disks
    # a blob cut by the seam is one object on the torus, four pieces on the plane
    corner = disk(n, 0, 0, 4) | disk(n, n, 0, 4) | disk(n, 0, n, 4) | disk(n, n, n, 4)
    assert euler_characteristic(corner, True) == 1
    assert euler_characteristic(corner, False) == 4


def test_psi_of_ideal_stars():
    ang6 = np.radians(np.arange(6) * 60 + 17)
    ang4 = np.radians(np.arange(4) * 90 + 17)
    vec = np.concatenate([np.column_stack([np.cos(ang6), np.sin(ang6)]),
                          np.column_stack([np.cos(ang4), np.sin(ang4)])])
    src = np.array([0] * 6 + [1] * 4)
    p6, p4 = psi(6, 2, src, vec), psi(4, 2, src, vec)
    assert abs(p6[0]) == pytest.approx(1) and abs(p6[1]) == pytest.approx(0, abs=1e-12)
    assert abs(p4[1]) == pytest.approx(1) and abs(p4[0]) == pytest.approx(0, abs=1e-12)
    assert np.angle(p6[0]) == pytest.approx(np.radians(6 * 17), abs=1e-9)


def test_spectrum_peaks_and_harmonics():
    n = 128
    x = np.arange(n) * 0.5
    X, Y = np.meshgrid(x, x)
    L = n * 0.5
    w = np.cos(2 * np.pi * 8 * X / L) + 0.5 * np.cos(2 * np.pi * 8 * Y / L)
    f, g = check_grid(w, x, x, True)
    s = spectrum(f, g)
    assert s.wavelength == pytest.approx(L / 8)
    assert [p["angle_deg"] for p in s.peaks[:2]] == pytest.approx([0.0, 90.0])
    assert [p["power_fraction"] for p in s.peaks[:2]] == pytest.approx([0.8, 0.2])
    assert s.harmonics["A4"] == pytest.approx(1.0)
    assert s.harmonics["A2"] == pytest.approx(0.6)  # |0.8 - 0.2|
