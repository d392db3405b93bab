"""wrinkletk.analysis.triad: the cell shape of a 2-cell box from its three triad amplitudes."""

import math

import numpy as np
import pytest

from wrinkletk.analysis import triad_cell
from wrinkletk.analysis.triad import triad_amplitudes, triad_angles

LAM = 9.7


def box(transpose=False, ny=40, nx=24):
    Lx, Ly = 2 * LAM / math.sqrt(3), 2 * LAM
    if transpose:
        Lx, Ly, ny, nx = Ly, Lx, nx, ny
    y, x = np.meshgrid(np.arange(ny) * Ly / ny, np.arange(nx) * Lx / nx, indexing="ij")
    k = 2 * math.pi / LAM
    waves = [np.cos(k * (math.cos(math.radians(a)) * x + math.sin(math.radians(a)) * y))
             for a in triad_angles(Lx, Ly)]
    return Lx, Ly, waves


@pytest.mark.parametrize("transpose", [False, True])
def test_triad_cell_labels_hexagons_stripes_rhombic_flat(transpose):
    Lx, Ly, waves = box(transpose)
    hexa = triad_cell(sum(waves), Lx, Ly, LAM)
    assert hexa["cell"] == "hexagons" and hexa["balance"] == pytest.approx(1.0)
    assert hexa["triad"] == pytest.approx([1.0, 1.0, 1.0])
    assert triad_cell(-sum(waves), Lx, Ly, LAM)["cell"] == "hexagons"  # polarity does not change the cell
    s = triad_cell(0.3 * waves[1] + 0.05 * waves[2], Lx, Ly, LAM)
    assert s["cell"] == "stripes" and s["triad"] == pytest.approx([0.0, 0.3, 0.05], abs=1e-12)
    assert triad_cell(waves[0] + 0.6 * waves[1] + 0.2 * waves[2], Lx, Ly, LAM)["cell"] == "rhombic"
    assert triad_cell(waves[0] + 0.5 * waves[1] + 0.5 * waves[2], Lx, Ly, LAM)["cell"] == "hexagons"  # b = 0.5
    flat = triad_cell(np.full_like(waves[0], 0.3), Lx, Ly, LAM)
    assert flat == {"triad": [0.0, 0.0, 0.0], "balance": 0.0, "cell": "flat"}


def test_triad_amplitudes_ignore_other_modes_and_refuse_a_foreign_box():
    Lx, Ly, waves = box()
    y, x = np.meshgrid(np.arange(40) * Ly / 40, np.arange(24) * Lx / 24, indexing="ij")
    other = 0.7 * np.cos(2 * math.pi * 4 * y / Ly)  # |k| = 2 k_c: not a triad mode
    assert triad_amplitudes(sum(waves) + other + 5.0, Lx, Ly, LAM) == pytest.approx([1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="not commensurate"):
        triad_cell(sum(waves), Lx * 1.1, Ly, LAM)
