"""Order parameters: bond orientational order psi_k, stripe (nematic) order, Euler characteristic.

- ``psi_k(i) = (1/n_i) sum_j exp(i k phi_ij)`` over the Voronoi neighbours j of site i, with
  phi_ij the angle of the bond to the x axis (Nelson & Halperin 1979; the freud
  ``order.Hexatic`` definition; docs/physics.md, "Pattern analysis").  Reported: the local mean
  ``<|psi_k|>`` and the global ``|<psi_k>|`` (high local, low global = polycrystal).
- Stripe order from the structure tensor ``J = G_sigma * (grad f grad f^T)`` (Bigun &
  Granlund 1987): ``z = (Jxx - Jyy) + 2 i Jxy`` is ``|grad f|^2 e^{2 i theta}``; the global
  order ``S = |sum z| / sum tr J`` (1 for straight stripes, ~0 for hexagons and squares)
  and the local order ``s(x) = |z_sigma| / tr J_sigma`` with a window sigma = lambda / 2;
  ``stripe_fraction`` is the tr J-weighted fraction of the area with s(x) > 0.6 (stripes,
  herringbones and labyrinths are locally striped; spots are not).
- Euler characteristic chi = V - E + F of the excursion set {z > nu} (z = the field
  standardised, nu = -1, 0, +1), pixels taken as closed unit squares (so diagonal
  neighbours touch: 8-connectivity), counted on the torus for periodic grids; reported per
  lambda^2 (Mecke, Minkowski functionals; Mantz, Jacobs & Mecke, J. Stat. Mech. (2008)
  P12015).  Isolated caps of a hexagonal lattice give chi(+1) lambda^2 / area ~ 0.87 (one
  per site), a labyrinth ~0, straight stripes on a torus exactly 0.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage as ndi

from .field import Grid

STRIPE_LOCAL = 0.6  # local order above which a place counts as striped


def psi(k: int, n: int, src: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """Complex psi_k of each of the n sites from the half-edges (src, bond vectors)."""
    e = np.exp(1j * k * np.arctan2(vec[:, 1], vec[:, 0]))
    num = np.bincount(src, e.real, n) + 1j * np.bincount(src, e.imag, n)
    cnt = np.bincount(src, minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(cnt > 0, num / np.maximum(cnt, 1), 0.0)


def psi_summary(p: np.ndarray) -> tuple[float, float]:
    """(global |<psi>|, local <|psi|>) over the given sites; NaN when empty."""
    if p.size == 0:
        return float("nan"), float("nan")
    return float(abs(p.mean())), float(np.abs(p).mean())


def _gradient(f: np.ndarray, grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """Central differences (wrapped on periodic grids, one-sided at bounded edges)."""
    if not grid.periodic:
        gy, gx = np.gradient(f, grid.dy, grid.dx)
        return gx, gy
    gx = np.empty_like(f)
    gy = np.empty_like(f)
    np.subtract(f[:, 2:], f[:, :-2], out=gx[:, 1:-1])
    gx[:, 0] = f[:, 1] - f[:, -1]
    gx[:, -1] = f[:, 0] - f[:, -2]
    gx *= 1 / (2 * grid.dx)
    np.subtract(f[2:], f[:-2], out=gy[1:-1])
    gy[0] = f[1] - f[-1]
    gy[-1] = f[0] - f[-2]
    gy *= 1 / (2 * grid.dy)
    return gx, gy


def _blocks(n: int, b: int) -> np.ndarray:
    """Block sizes along an axis of n pixels cut into blocks of b (the last one takes the rest)."""
    m = max(1, n // b)
    sizes = np.full(m, b)
    sizes[-1] += n - m * b
    return sizes


def _block_sum(a: np.ndarray, by: int, bx: int) -> np.ndarray:
    """Sums over by x bx blocks; the remainder rows/columns join the last block of their axis."""
    if by == bx == 1:
        return a
    ny, nx = a.shape
    my, mx = max(1, ny // by), max(1, nx // bx)
    cy, cx = my * by, mx * bx
    s = a[:cy, :cx].reshape(my, by, mx, bx).sum(axis=(1, 3))
    if ny > cy:
        s[-1] += a[cy:, :cx].reshape(ny - cy, mx, bx).sum(axis=(0, 2))
    if nx > cx:
        s[:, -1] += a[:cy, cx:].reshape(my, by, nx - cx).sum(axis=(1, 2))
    if ny > cy and nx > cx:
        s[-1, -1] += a[cy:, cx:].sum()
    return s


def stripe_order(f: np.ndarray, grid: Grid, wavelength: float) -> dict[str, float]:
    """Global and local stripe order of ``f`` (see module docstring).

    The gradient products are averaged over blocks of about lambda / 4 before the window
    (sigma = lambda / 2) is applied: the window is four times wider than a block, and fine
    grids cost no more than ~16 pixels per wavelength squared.
    """
    gx, gy = _gradient(f, grid)
    by = max(1, int(wavelength / grid.dy / 4))
    bx = max(1, int(wavelength / grid.dx / 4))
    wgt = np.outer(_blocks(f.shape[0], by), _blocks(f.shape[1], bx)).astype(float)
    jxx = _block_sum(gx * gx, by, bx) / wgt
    jyy = _block_sum(gy * gy, by, bx) / wgt
    jxy = _block_sum(gx * gy, by, bx) / wgt
    del gx, gy
    mode = "wrap" if grid.periodic else "reflect"
    sig = (0.5 * wavelength / (grid.dy * by), 0.5 * wavelength / (grid.dx * bx))
    a = ndi.gaussian_filter(jxx - jyy, sig, mode=mode)
    b = ndi.gaussian_filter(2 * jxy, sig, mode=mode)
    t = ndi.gaussian_filter(jxx + jyy, sig, mode=mode)
    tot = float((t * wgt).sum())
    if tot <= 0:
        return {"S_global": 0.0, "S_local": 0.0, "stripe_fraction": 0.0, "director_deg": 0.0}
    zabs = np.hypot(a, b)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(t > 0, zabs / t, 0.0)
    za, zb = float((a * wgt).sum()), float((b * wgt).sum())
    # director: the stripes run perpendicular to the mean gradient direction
    theta = 0.5 * np.degrees(np.arctan2(zb, za)) + 90.0
    # local directors, weighted by |z|: how much of the striped area has one of two orientations
    hist = np.bincount((((0.5 * np.degrees(np.arctan2(b, a)) + 90.0) % 180.0) // 5).astype(int).ravel(),
                       weights=(zabs * wgt).ravel(), minlength=36)[:36]
    return {"S_global": float(np.hypot(za, zb) / tot),
            "S_local": float((zabs * wgt).sum() / tot),
            "stripe_fraction": float((t * wgt)[s > STRIPE_LOCAL].sum() / tot),
            "director_deg": float(theta % 180.0),
            "two_orientations": two_mode_fraction(hist)}


def two_mode_fraction(hist: np.ndarray, half_width: int = 3) -> float:
    """Fraction of a circular histogram within +-half_width bins of its two strongest modes.

    Greedy: the window of 2 half_width + 1 bins holding most weight, then the best window among
    the remaining bins.  Uniform directors give (2 (2 half_width + 1)) / n_bins (0.39 for 5-deg
    bins and +-15 deg windows); straight stripes or two families of straight arms give ~1.
    """
    h = np.asarray(hist, float).copy()
    tot = h.sum()
    if tot <= 0:
        return 0.0
    k = 2 * half_width + 1
    got = 0.0
    for _ in range(2):
        win = np.convolve(np.r_[h[-half_width:], h, h[:half_width]], np.ones(k), "valid")
        c = int(np.argmax(win))
        got += win[c]
        h[np.arange(c - half_width, c + half_width + 1) % h.size] = 0.0
    return float(got / tot)


def euler_characteristic(mask: np.ndarray, periodic: bool) -> int:
    """chi = V - E + F of the union of closed pixel squares in ``mask`` (torus if periodic)."""
    m = mask.astype(bool)
    if not periodic:
        m = np.pad(m, 1)
    F = np.count_nonzero(m)
    # a grid edge belongs to the set if either adjacent pixel does; a vertex if any of 4 does
    r0 = np.roll(m, 1, 0)
    r1 = np.roll(m, 1, 1)
    E = np.count_nonzero(m | r0) + np.count_nonzero(m | r1)
    V = np.count_nonzero(m | r0 | r1 | np.roll(r0, 1, 1))
    return int(V - E + F)


def euler_profile(f: np.ndarray, grid: Grid, wavelength: float,
                  levels: tuple[float, ...] = (-1.0, 0.0, 1.0)) -> dict[str, float]:
    """chi of {z > nu} per lambda^2 for the standardised field z, keys "chi(-1)", "chi(0)", "chi(+1)"."""
    sd = f.std()
    out = {}
    z = (f - f.mean()) / sd if sd > 0 else None
    for nu in levels:
        key = f"chi({nu:+g})" if nu else "chi(0)"
        out[key] = 0.0 if z is None else float(
            euler_characteristic(z > nu, grid.periodic) * wavelength ** 2 / grid.area)
    return out
