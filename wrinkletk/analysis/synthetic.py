"""Synthetic fields with known answers, for tests, benchmarks and validation.

All return ``(w, x, y)`` on a uniform grid (periodic unless said otherwise); lengths are in
units of h.  Constructions (known answers in docs/analysis.md):

- :func:`hexagons`: ``w = s sum_j cos(k e_j . r + phi_j)``, ``e_j`` at 90 + 120 j deg,
  ``k = 4 pi / (sqrt(3) a)``, in a box of ``n1 a`` by ``n2 sqrt(3) a``: a triangular lattice
  of ``2 n1 n2`` extrema, all six-fold, on the torus.  Phase windings
  ``phi_j = c_j atan2(y - y0, x - x0)`` with ``c = (+1, -1, 0)`` (sum zero keeps the triad
  resonant) insert one penta-hepta defect (a 5-7 pair) at (x0, y0); on a torus they come
  as dipoles ``(+1, -1, 0)`` / ``(-1, +1, 0)``.
- :func:`stripes`, :func:`squares`: plane waves with integer mode numbers in the box.
- :func:`herringbone`: ``cos(k x + k tan(beta) Z(y))`` with a triangle wave Z of slope +-1:
  straight stripe segments at +-beta, zigzagging with period ``Ly / n_zigzag``.
- :func:`swift_hohenberg`: ``u_t = r u - (1 + lap)^2 u + g u^2 - u^3`` (semi-implicit
  spectral steps) from small noise; r = 0.3, g = 0 gives a labyrinth, r = 0.1, g = 1 a
  polycrystal of hexagons.  The critical wavelength is 2 pi * ``scale``.
"""

from __future__ import annotations

import numpy as np
import scipy.fft as sfft


def _grid(Lx: float, Ly: float, dx_target: float) -> tuple[np.ndarray, np.ndarray]:
    nx = int(round(Lx / dx_target))
    ny = int(round(Ly / dx_target))
    return np.arange(nx) * (Lx / nx), np.arange(ny) * (Ly / ny)


def _noise(w: np.ndarray, noise: float, seed: int) -> np.ndarray:
    if noise:
        w = w + noise * np.random.default_rng(seed).standard_normal(w.shape)
    return w


def hexagons(n1: int = 24, n2: int = 14, wavelength: float = 10.0, px: float = 12.0,
             sign: float = 1.0, windings: list[tuple[float, float, tuple[int, int, int]]] = (),
             noise: float = 0.0, seed: int = 0, box: tuple[float, float] | None = None):
    """Three 120-degree plane waves (see module doc); ``px`` pixels per wavelength.

    ``windings``: list of (x0, y0, (c0, c1, c2)); ``box`` = (Lx, Ly) overrides the
    commensurate box (for bounded, non-periodic crops).
    """
    a = 2 * wavelength / np.sqrt(3)
    Lx, Ly = box if box is not None else (n1 * a, n2 * np.sqrt(3) * a)
    x, y = _grid(Lx, Ly, wavelength / px)
    X, Y = np.meshgrid(x, y)
    k = 2 * np.pi / wavelength
    w = np.zeros_like(X)
    for j in range(3):
        t = np.radians(90 + 120 * j)
        ph = k * (np.cos(t) * X + np.sin(t) * Y)
        for x0, y0, c in windings:
            ph = ph + c[j] * np.arctan2(Y - y0, X - x0)
        w += np.cos(ph)
    return _noise(sign * w, noise, seed), x, y


def stripes(L: float = 240.0, wavelength: float = 10.0, angle_deg: float = 30.0, px: float = 12.0,
            noise: float = 0.0, seed: int = 0):
    """Straight stripes of about ``wavelength`` at ``angle_deg`` (wavevector snapped to the box)."""
    x, y = _grid(L, L, wavelength / px)
    t = np.radians(angle_deg)
    m = round(L / wavelength * np.cos(t))
    n = round(L / wavelength * np.sin(t))
    X, Y = np.meshgrid(x, y)
    w = np.cos(2 * np.pi * (m * X + n * Y) / L)
    return _noise(w, noise, seed), x, y


def squares(L: float = 240.0, wavelength: float = 10.0, px: float = 12.0, noise: float = 0.0,
            seed: int = 0):
    """``cos(k x) + cos(k y)``: a square lattice of maxima with spacing ``wavelength``."""
    x, y = _grid(L, L, wavelength / px)
    m = round(L / wavelength)
    X, Y = np.meshgrid(x, y)
    w = np.cos(2 * np.pi * m * X / L) + np.cos(2 * np.pi * m * Y / L)
    return _noise(w, noise, seed), x, y


def herringbone(L: float = 240.0, wavelength: float = 10.0, beta_deg: float = 30.0,
                n_zigzag: int = 6, px: float = 12.0, noise: float = 0.0, seed: int = 0):
    """Zigzag stripes: segments at +-``beta_deg``, ``n_zigzag`` periods along y."""
    x, y = _grid(L, L, wavelength / px)
    m = round(L / wavelength)
    k = 2 * np.pi * m / L
    P = L / n_zigzag
    s = np.mod(y, P)
    Z = np.minimum(s, P - s)  # triangle wave, slope +-1
    X, Y = np.meshgrid(x, Z)
    w = np.cos(k * X + k * np.tan(np.radians(beta_deg)) * Y)
    return _noise(w, noise, seed), x, y


def swift_hohenberg(n: int = 256, r: float = 0.3, g: float = 0.0, steps: int = 200,
                    dt: float = 1.0, px: float = 10.0, scale: float = 1.0, seed: int = 0,
                    noise: float = 0.0):
    """Swift-Hohenberg state on an n x n periodic grid, ``px`` pixels per critical wavelength."""
    dx = 2 * np.pi / px
    ky = 2 * np.pi * sfft.fftfreq(n, dx)
    kx = 2 * np.pi * sfft.rfftfreq(n, dx)
    K2 = ky[:, None] ** 2 + kx[None, :] ** 2
    lin = r - (1 - K2) ** 2
    rng = np.random.default_rng(seed)
    u = 0.01 * rng.standard_normal((n, n))
    den = 1 - dt * lin  # implicit linear part: stable for dt < 1 / r
    for _ in range(steps):
        nl = g * u * u - u ** 3
        uh = sfft.rfft2(u + dt * nl, workers=-1) / den
        u = sfft.irfft2(uh, s=(n, n), workers=-1)
    x = np.arange(n) * dx * scale
    return _noise(u, noise, seed + 1), x, x.copy()
