"""Lattice sites: local maxima of a scalar field with periodic wrap, plateaus merged, sub-pixel.

Method (docs/physics.md, "Pattern analysis"), on ``f`` already signed so that
the sites are maxima (``-w`` for dimples):

1. A pixel is a candidate if it equals the maximum of ``f`` over a rectangle of half-width
   ``radius`` (``scipy.ndimage.maximum_filter``; ``mode='wrap'`` on periodic grids,
   ``'nearest'`` on bounded ones) and exceeds ``mean + threshold * std``: the threshold
   drops the low maxima sitting on ridges and saddles.  With ``radius`` about 0.4 lambda
   two true sites (1.15 lambda apart on a hexagonal lattice, lambda on a square one) never
   suppress each other, while noise maxima closer than ``radius`` to a site do.
2. Connected candidates (8-connectivity, across the periodic seam too) are one plateau and
   give one site at their (circular, on periodic grids) centroid.
3. Single-pixel sites are refined per axis by the parabola through the pixel and its two
   neighbours, ``delta = (f[-1] - f[+1]) / (2 (f[-1] - 2 f[0] + f[+1]))``, clipped to
   +-0.5 pixel.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage as ndi
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .field import Grid

_EIGHT = np.ones((3, 3), dtype=bool)


def _label_periodic(mask: np.ndarray, periodic: bool) -> tuple[np.ndarray, int]:
    """8-connected labels; on a periodic grid components touching across the seam are joined."""
    lab, n = ndi.label(mask, structure=_EIGHT)
    if not periodic or n == 0:
        return lab, n
    pairs = []
    # the last column touches the first one at rows i-1, i, i+1; likewise the last row
    for s in (-1, 0, 1):
        pairs.append(np.stack([lab[:, -1], np.roll(lab[:, 0], s)], 1))
        pairs.append(np.stack([lab[-1, :], np.roll(lab[0, :], s)], 1))
    pairs = np.concatenate(pairs)
    pairs = pairs[(pairs[:, 0] > 0) & (pairs[:, 1] > 0)]
    if pairs.size == 0:
        return lab, n
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n + 1, n + 1))
    m, comp = connected_components(g, directed=False)
    # component of the background label 0 is its own; renumber so that it stays 0
    comp = comp - comp[0]
    comp[comp < 0] += m
    return comp[lab], m - 1


def find_sites(f: np.ndarray, grid: Grid, radius: float, threshold: float = 0.5
               ) -> tuple[np.ndarray, np.ndarray]:
    """Sites = local maxima of ``f``: returns (positions (N, 2) as (x, y) in grid units, values).

    ``radius`` is the half-width of the suppression window in the units of the coordinates;
    ``threshold`` is in units of the standard deviation of ``f`` above its mean.
    """
    ny, nx = f.shape
    rx = max(1, int(round(radius / grid.dx)))
    ry = max(1, int(round(radius / grid.dy)))
    mode = "wrap" if grid.periodic else "nearest"
    mx = ndi.maximum_filter(f, size=(2 * ry + 1, 2 * rx + 1), mode=mode)
    sd = f.std()
    mask = (f == mx) & (f > f.mean() + threshold * sd)
    if sd == 0 or not mask.any():
        return np.zeros((0, 2)), np.zeros(0)
    lab, n = _label_periodic(mask, grid.periodic)
    iy, ix = np.nonzero(mask)
    li = lab[iy, ix]
    size = np.bincount(li, minlength=n + 1)
    single = size[li] == 1

    # single pixels: parabolic refinement
    sy, sx = iy[single], ix[single]
    if grid.periodic:
        xm, xp = (sx - 1) % nx, (sx + 1) % nx
        ym, yp = (sy - 1) % ny, (sy + 1) % ny
    else:
        xm, xp = np.maximum(sx - 1, 0), np.minimum(sx + 1, nx - 1)
        ym, yp = np.maximum(sy - 1, 0), np.minimum(sy + 1, ny - 1)
    f0 = f[sy, sx]

    def parabola(fm, fp):
        den = fm - 2 * f0 + fp
        with np.errstate(divide="ignore", invalid="ignore"):
            d = np.where(den < 0, 0.5 * (fm - fp) / den, 0.0)
        return np.clip(d, -0.5, 0.5)

    px = sx + parabola(f[sy, xm], f[sy, xp])
    py = sy + parabola(f[ym, sx], f[yp, sx])
    vals = [f0]

    # plateaus: centroid (circular mean on periodic grids)
    multi = ~single
    if multi.any():
        mi = li[multi]
        uniq, inv = np.unique(mi, return_inverse=True)
        m = uniq.size

        def centroid(idx, nn):
            if grid.periodic:
                t = 2 * np.pi * idx / nn
                c = np.bincount(inv, np.cos(t), m)
                s = np.bincount(inv, np.sin(t), m)
                return (np.arctan2(s, c) % (2 * np.pi)) * nn / (2 * np.pi)
            return np.bincount(inv, idx.astype(float), m) / np.bincount(inv, minlength=m)

        px = np.concatenate([px, centroid(ix[multi], nx)])
        py = np.concatenate([py, centroid(iy[multi], ny)])
        vmax = np.full(m, -np.inf)
        np.maximum.at(vmax, inv, f[iy[multi], ix[multi]])
        vals.append(vmax)
    pos = np.column_stack([grid.x0 + px * grid.dx, grid.y0 + py * grid.dy])
    return pos, np.concatenate(vals)
