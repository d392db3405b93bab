"""wrinkletk.twin: the reduced model's twin of an FE scene (same box and imperfection)."""

import numpy as np
import pytest

from wrinkletk import twin
from wrinkletk.fe.warmstart import mirror_asymmetry
from wrinkletk.reduced.model import grid_shape
from wrinkletk.scene import Scene


def wall_field(ny, nx, Ly, Lx):
    """A field even about x = 0, Lx and y = 0, Ly (cosines of the box's own modes), wall to wall."""
    y = np.linspace(0.0, Ly, ny)[:, None]
    x = np.linspace(0.0, Lx, nx)[None, :]
    return (np.cos(3 * np.pi * x / Lx) * np.cos(2 * np.pi * y / Ly) + 0.3 * np.cos(np.pi * x / Lx)
            + 0.2 * np.cos(5 * np.pi * y / Ly) + 0.1)


def test_mirror_then_quarter_gives_the_field_back_on_any_grid():
    f = wall_field(13, 17, 6.0, 8.0)
    m = twin.mirror(f)
    assert m.shape == (24, 32) and mirror_asymmetry(m) < 1e-14
    assert np.allclose(m[:13, :17], f, rtol=0, atol=1e-15)
    for shape in ((24, 32), (30, 40), (27, 45)):  # the reduced grid may be finer and of another parity
        g = twin.fourier_resample(m, shape)
        assert mirror_asymmetry(g) < 1e-12
        assert np.allclose(twin.quarter(g, f.shape), f, rtol=0, atol=1e-12)


def test_asymmetry_sees_a_field_that_is_not_even_about_the_walls():
    x = np.arange(32) * 2 * np.pi / 32
    w = np.sin(x)[None, :] * np.ones((16, 1))
    assert mirror_asymmetry(w) == pytest.approx(2.0, rel=1e-12)


@pytest.mark.parametrize("boundary", ["rollers", "periodic"])
def test_the_twin_carries_the_fe_imperfection(boundary):
    """Roller box: the doubled box, the noise even about the walls, its quarter the FE top-lattice noise;
    periodic box: the same box and the noise on the lattice without its periodic copy.  Permanent
    imperfection, the reduced section at today's defaults, the imperfection on the twin's grid."""
    sc = Scene.default().with_overrides(["geometry.Lx=22.0", "geometry.Ly=18.0", f"fe.boundary='{boundary}'",
                                         "reduced.rtol=1e-7", "imperfection.amplitude=0.01"])
    dz = twin.top_imperfection(sc)
    nx, ny = (2 * n + 1 for n in (twin_size(sc, "x"), twin_size(sc, "y")))
    assert dz.shape == (ny, nx) and np.isfinite(dz).all() and 0.005 < dz.std() < 0.02
    rs, noise, mirrored = twin.reduced_twin(sc)
    assert mirrored == (boundary == "rollers")
    assert noise.shape == grid_shape(rs) and rs.imperfection.kind == "permanent"
    assert rs.reduced.rtol == Scene.default().reduced.rtol
    k = 2.0 if mirrored else 1.0
    assert (rs.geometry.Lx, rs.geometry.Ly) == pytest.approx((k * 22.0, k * 18.0), rel=1e-14)
    if mirrored:
        assert mirror_asymmetry(noise) < 1e-12
        back = twin.quarter(noise, dz.shape)
    else:
        back = twin.fourier_resample(noise, (ny - 1, nx - 1))
        dz = dz[:-1, :-1]
    # the FE noise is white on the corner nodes and linear between them (straight-edged Hex20 faces), so it
    # has no component at the top lattice's Nyquist frequency: the round trip to the twin's grid is exact
    assert np.allclose(back, dz, rtol=0, atol=1e-12 * np.abs(dz).max())


def twin_size(sc, axis):
    from wrinkletk import theory
    from wrinkletk.fe.mesh import scene_mesh_size

    sz = scene_mesh_size(sc, theory.onset_for_scene(sc).wavelength)
    return sz["nx"] if axis == "x" else sz["ny"]
