"""The reduced model's twin of an FE scene: the same box, physics and imperfection, so that the two
models can be compared point by point and the FE can start from the reduced equilibrium
(``wrinkletk fe --from-twin``; docs/architecture.md, "Data path").

The FE imperfection is geometric: the top-surface nodes are moved by the seeded noise
(:func:`wrinkletk.fe.mesh.scene_mesh`), a stress-free initial shape.  The twin takes it as
``imperfection.kind = "permanent"`` on its own grid, carried there by Fourier interpolation (zero
padding of the coefficients: exact for the band-limited part), with the reduced section of the scene
at today's defaults (:meth:`wrinkletk.scene.Scene.with_section_defaults`).

- Periodic FE box: the twin's box is the same; the noise is taken on the top node lattice without
  its periodic copy (x = Lx, y = Ly).
- Roller box: u_n = 0 and no shear traction on the walls make them mirror planes of the solution
  (u_x = 0 through the thickness gives dw/dx = 0 there), so the roller box is one quarter of a
  periodic box of 2 Lx x 2 Ly whose fields are even about the walls.  The twin runs on that doubled
  box from the noise mirrored about the walls (:func:`mirror`); the symmetric equations keep the
  symmetry, and the quarter [0, Lx] x [0, Ly] of its solution is the reduced model of the roller
  box itself.  The FE warm start takes such a result as it is (:mod:`wrinkletk.fe.warmstart`,
  ``mirrored``).

The grid of the twin has 2 points per FE element side (the top node lattice's spacing, 4 nx on the
doubled box), rounded up to an FFT-friendly size.  Measured on the Fig. 4 box (mu 5, 0.13):
field correlation 0.85 at 60 h and 0.90 at 20 h against the FE equilibrium
(validation/report/fe/fe_at_scale.md, section 14).
"""

from __future__ import annotations

import numpy as np

from . import theory
from .scene import Scene


def top_imperfection(scene) -> np.ndarray:
    """The FE top-surface imperfection Z - h_top on the whole top node lattice of ``scene``'s mesh,
    (ny_l, nx_l), wall to wall; lattice points without a node (Hex20 face centres) take the mean of
    their 4 diagonal neighbours (the face's corners)."""
    from .fe.mesh import scene_mesh

    mesh = scene_mesh(scene, theory.onset_for_scene(scene).wavelength)
    grid = mesh.top_grid()
    dz = np.full(grid.shape, np.nan)
    have = grid >= 0
    dz[have] = mesh.X[grid[have], 2] - mesh.z_levels[-1]
    j, i = np.nonzero(~have)
    if j.size:
        dz[j, i] = 0.25 * (dz[j - 1, i - 1] + dz[j - 1, i + 1] + dz[j + 1, i - 1] + dz[j + 1, i + 1])
    if not np.isfinite(dz).all():
        raise ValueError("top_imperfection: a top lattice point without a value")
    return dz


def mirror(f: np.ndarray) -> np.ndarray:
    """Even extension of a field sampled wall to wall, f_0 .. f_N on each axis: the periodic sequence
    f_0 .. f_N, f_(N-1) .. f_1 of 2N points per axis."""
    f = np.concatenate([f, f[-2:0:-1]], axis=0)
    return np.concatenate([f, f[:, -2:0:-1]], axis=1)


def fourier_resample(f: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """A periodic real field carried to ``shape`` points by zero padding (or truncation) of its
    Fourier coefficients; the Nyquist rows and columns are dropped (exact for the band-limited part)."""
    ny, nx = f.shape
    F = np.fft.fft2(f) / f.size
    G = np.zeros(shape, complex)
    ky, kx = min(ny, shape[0]) // 2, min(nx, shape[1]) // 2
    for sy in (slice(0, ky), slice(-ky + 1, None) if ky > 1 else slice(0, 0)):
        for sx in (slice(0, kx), slice(-kx + 1, None) if kx > 1 else slice(0, 0)):
            G[sy, sx] = F[sy, sx]
    return np.real(np.fft.ifft2(G)) * G.size


def quarter(w: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """The field of a doubled box on the wall-to-wall lattice of its quarter, ``shape`` points (the FE
    top lattice of the roller box): Fourier interpolation to that lattice's spacing."""
    ny, nx = shape
    return fourier_resample(w, (2 * (ny - 1), 2 * (nx - 1)))[:ny, :nx]


def reduced_twin(scene, scheme: str | None = None) -> tuple[Scene, np.ndarray, bool]:
    """(reduced scene, its imperfection array on the reduced grid, mirrored) of the FE ``scene``
    (module docstring); ``scheme``: reduced.scheme (default: the scene default)."""
    from .reduced.model import grid_shape

    dz = top_imperfection(scene)
    mirrored = scene.fe.boundary == "rollers"
    noise = mirror(dz) if mirrored else dz[:-1, :-1]  # periodic: the max faces repeat the min faces
    g = scene.geometry
    Lx, Ly = (2.0 * float(g.Lx), 2.0 * float(g.Ly)) if mirrored else (float(g.Lx), float(g.Ly))
    ppw = noise.shape[1] * theory.onset_for_scene(scene).wavelength / Lx
    twin = scene.with_section_defaults("reduced").with_overrides(
        ([f"reduced.scheme={scheme}"] if scheme else [])
        + [f"geometry.Lx={Lx!r}", f"geometry.Ly={Ly!r}", f"reduced.points_per_wavelength={ppw:.12g}",
           'imperfection.kind="permanent"'])
    return twin, fourier_resample(noise, grid_shape(twin)), mirrored


def run_twin(scene, folder, progress=print) -> str:
    """Run the reduced twin of the FE ``scene`` (:func:`reduced_twin`) to its first loading.eps_p and
    write it (fields included) into ``folder``, the source of an FE warm start
    (``FEModel(from_reduced=folder)``); ``progress(msg)`` gets a line before and after; the folder."""
    import json
    import time
    from pathlib import Path

    from .reduced.model import ReducedModel
    from .results import write_result

    first = float(scene.loading.eps_p[0])
    rs, noise, mirrored = reduced_twin(scene.with_overrides([f"loading.eps_p=[{first!r}]"]))
    t0 = time.perf_counter()
    progress(f"fe: reduced twin ({'mirror-doubled ' if mirrored else ''}{rs.geometry.Lx:g} x {rs.geometry.Ly:g} h, "
             f"grid {noise.shape[1]} x {noise.shape[0]}, scheme {rs.reduced.scheme}) to eps_p {first:g} ...")
    red = ReducedModel(rs, imperfection=noise).run()
    folder = Path(folder)
    summary = json.loads(write_result(red, folder, fields=True, plots=bool(scene.output.plots)).read_text())
    progress(f"fe: reduced twin: {summary['snapshots'][-1]['pattern']} in {time.perf_counter() - t0:.1f} s -> {folder}")
    return str(folder)
