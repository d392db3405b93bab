"""validation/fe_fig4_reduced.py: the roller box as the quarter of a mirror-doubled periodic box."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "validation"))

import fe_fig4_reduced as f4  # noqa: E402


def wall_field(ny, nx, Ly, Lx):
    """A field even about x = 0, Lx and y = 0, Ly (cosines of the box's own modes), wall to wall."""
    y = np.linspace(0.0, Ly, ny)[:, None]
    x = np.linspace(0.0, Lx, nx)[None, :]
    return (np.cos(3 * np.pi * x / Lx) * np.cos(2 * np.pi * y / Ly) + 0.3 * np.cos(np.pi * x / Lx)
            + 0.2 * np.cos(5 * np.pi * y / Ly) + 0.1)


def test_mirror_then_quarter_gives_the_field_back_on_any_grid():
    f = wall_field(13, 17, 6.0, 8.0)
    m = f4.mirror(f)
    assert m.shape == (24, 32) and f4.asymmetry(m) < 1e-14
    assert np.allclose(m[:13, :17], f, rtol=0, atol=1e-15)
    for shape in ((24, 32), (30, 40), (27, 45)):  # the reduced grid may be finer and of another parity
        g = f4.fourier_resample(m, shape)
        assert f4.asymmetry(g) < 1e-12
        assert np.allclose(f4.quarter(g, 8.0, 6.0, f.shape), f, rtol=0, atol=1e-12)


def test_asymmetry_sees_a_field_that_is_not_even_about_the_walls():
    x = np.arange(32) * 2 * np.pi / 32
    w = np.sin(x)[None, :] * np.ones((16, 1))
    assert f4.asymmetry(w) == pytest.approx(2.0, rel=1e-12)
