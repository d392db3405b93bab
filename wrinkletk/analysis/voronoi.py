"""Voronoi neighbours of lattice sites: periodic (torus) or bounded domains.

Method (docs/physics.md, "Pattern analysis"): the Voronoi cells of the sites
are the duals of their Delaunay triangulation (``scipy.spatial.Delaunay``, Qhull), so the
number of sides of cell i is the number of Delaunay edges at i, and the Voronoi ridge
dual to an edge joins the circumcentres of its two triangles.

- Periodic: the sites are copied with the 8 shifts of the box and the images within
  ``pad = 3 a`` (``a = sqrt(area / N)``) of the box are triangulated with the originals;
  the stars of the originals are then the torus triangulation.  Every site gets the same
  tiny pseudo-random offset (1e-7 a) as its images, which breaks exact co-circularity
  (square lattices) identically everywhere, so the star of each site agrees with the stars
  of its neighbours and ``sum_i (6 - n_i) = 0`` (Euler, chi = 0 on the torus) holds
  exactly.
- Bounded (roller domains): a plain triangulation; a cell is counted only if it is bounded
  (not on the convex hull) and all its Voronoi vertices lie inside the sampled rectangle,
  i.e. its whole cell is seen: the border cells are excluded.

Edges are returned as directed half-edges from every original site (``src < N``), with
the neighbour's original index, the bond vector and the dual ridge length (used by the
short-ridge filter of square lattices, whose Voronoi vertices are four-fold).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay

_JITTER = 1e-7


@dataclass
class Tessellation:
    n: int
    points: np.ndarray  # (N, 2) sites (wrapped into the box when periodic)
    src: np.ndarray  # (M,) original site of each half-edge
    dst: np.ndarray  # (M,) original index of the neighbour
    vec: np.ndarray  # (M, 2) bond vector src -> neighbour (minimum image when periodic)
    ridge: np.ndarray  # (M,) length of the dual Voronoi ridge (inf on the hull)
    counted: np.ndarray  # (N,) bool: cell counted (all when periodic)
    all_points: np.ndarray  # (P, 2) originals followed by images (for drawing cells)
    index: np.ndarray  # (P,) original index of every point in all_points

    def coordination(self, ridge_tol: float = 0.0) -> np.ndarray:
        """Sides per cell; with ridge_tol > 0, ridges shorter than ridge_tol * median are dropped."""
        keep = self._keep(ridge_tol)
        return np.bincount(self.src[keep], minlength=self.n)

    def _keep(self, ridge_tol: float) -> np.ndarray:
        if ridge_tol <= 0 or self.ridge.size == 0:
            return np.ones(self.src.size, bool)
        finite = np.isfinite(self.ridge)
        med = np.median(self.ridge[finite]) if finite.any() else 0.0
        return self.ridge >= ridge_tol * med

    def edges(self, ridge_tol: float = 0.0):
        """(src, dst, vec) of the half-edges kept by the ridge filter."""
        keep = self._keep(ridge_tol)
        return self.src[keep], self.dst[keep], self.vec[keep]


def _circumcentres(p: np.ndarray, simp: np.ndarray) -> np.ndarray:
    a, b, c = p[simp[:, 0]], p[simp[:, 1]], p[simp[:, 2]]
    b = b - a
    c = c - a
    d = 2 * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0])
    b2 = (b ** 2).sum(1)
    c2 = (c ** 2).sum(1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ux = (c[:, 1] * b2 - b[:, 1] * c2) / d
        uy = (b[:, 0] * c2 - c[:, 0] * b2) / d
    return a + np.column_stack([ux, uy])


def _periodic_images(p: np.ndarray, box, pad: float) -> tuple[np.ndarray, np.ndarray]:
    """The sites followed by their periodic images within ``pad`` of the box, and their indices."""
    x0, y0, Lx, Ly = box
    mx, my = int(np.ceil(pad / Lx)), int(np.ceil(pad / Ly))
    allp, idx = [p], [np.arange(len(p))]
    for sx in range(-mx, mx + 1):
        for sy in range(-my, my + 1):
            if sx == 0 and sy == 0:
                continue
            q = p + np.array([sx * Lx, sy * Ly])
            m = ((q[:, 0] > x0 - pad) & (q[:, 0] < x0 + Lx + pad)
                 & (q[:, 1] > y0 - pad) & (q[:, 1] < y0 + Ly + pad))
            allp.append(q[m])
            idx.append(np.nonzero(m)[0])
    return np.concatenate(allp), np.concatenate(idx)


def _pad_is_enough(P, simp, nb, cc, n, box, pad) -> bool:
    """True if every triangle at an original site has its circumcircle inside the padded box.

    Inside that rectangle the padded point set equals the periodic one, so such triangles are
    exactly the Delaunay triangles of the periodic set.
    """
    x0, y0, Lx, Ly = box
    at = (simp < n).any(1)
    if (nb[at] < 0).any():
        return False
    c = cc[at]
    r = np.hypot(*(P[simp[at, 0]] - c).T)
    return bool(np.all((c[:, 0] - r > x0 - pad) & (c[:, 0] + r < x0 + Lx + pad)
                       & (c[:, 1] - r > y0 - pad) & (c[:, 1] + r < y0 + Ly + pad)))


def tessellate(points: np.ndarray, box: tuple[float, float, float, float], periodic: bool
               ) -> Tessellation:
    """Voronoi neighbours of ``points`` (N, 2) in ``box = (x0, y0, Lx, Ly)``; see module doc."""
    x0, y0, Lx, Ly = box
    n = len(points)
    p = np.asarray(points, float).copy()
    a = np.sqrt(Lx * Ly / max(n, 1))
    rng = np.random.default_rng(12345)
    jit = _JITTER * a * rng.uniform(-1, 1, size=(n, 2))
    if periodic:
        p[:, 0] = x0 + (p[:, 0] - x0) % Lx
        p[:, 1] = y0 + (p[:, 1] - y0) % Ly
        pad = 3 * a
        while True:
            P, index = _periodic_images(p + jit, box, pad)
            tri = Delaunay(P)
            simp, nb = tri.simplices, tri.neighbors
            cc = _circumcentres(P, simp)
            if _pad_is_enough(P, simp, nb, cc, n, box, pad) or pad > 4 * max(Lx, Ly):
                break
            pad *= 2  # a sparse region: some circumcircle reaches beyond the images
    else:
        P = p + jit
        index = np.arange(n)
        tri = Delaunay(P)
        simp, nb = tri.simplices, tri.neighbors
        cc = _circumcentres(P, simp)
    # half-edges: in simplex s, the edge opposite local vertex k is shared with nb[s, k]
    s_idx = np.repeat(np.arange(len(simp)), 3)
    k_idx = np.tile(np.arange(3), len(simp))
    other = nb[s_idx, k_idx]
    keep = (other == -1) | (s_idx < other)  # each undirected edge once
    s_idx, k_idx, other = s_idx[keep], k_idx[keep], other[keep]
    v1 = simp[s_idx, (k_idx + 1) % 3]
    v2 = simp[s_idx, (k_idx + 2) % 3]
    ridge = np.full(len(s_idx), np.inf)
    inner = other >= 0
    ridge[inner] = np.hypot(*(cc[s_idx[inner]] - cc[other[inner]]).T)
    # directed half-edges from the originals
    a_ = np.concatenate([v1, v2])
    b_ = np.concatenate([v2, v1])
    r_ = np.concatenate([ridge, ridge])
    m = a_ < n
    a_, b_, r_ = a_[m], b_[m], r_[m]
    vec = P[b_] - P[a_]
    if periodic:
        counted = np.ones(n, bool)
    else:
        counted = np.ones(n, bool)
        counted[np.unique(a_[~np.isfinite(r_)])] = False  # hull sites: unbounded cells
        # Voronoi vertices of cell i = circumcentres of the triangles at i
        inside = ((cc[:, 0] >= x0) & (cc[:, 0] <= x0 + Lx) & (cc[:, 1] >= y0) & (cc[:, 1] <= y0 + Ly))
        bad_simp = ~inside
        counted[np.unique(simp[bad_simp].ravel())] = False
    return Tessellation(n=n, points=p, src=a_, dst=index[b_], vec=vec, ridge=r_, counted=counted,
                        all_points=P, index=index)
