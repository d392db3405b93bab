"""Coordination counts and topological defects of a Voronoi tessellation.

Method (docs/physics.md, "Pattern analysis"): the topological charge of a cell with n sides
is ``q = 6 - n`` (a 5-cell is a +60 deg disclination, a 7-cell a -60 deg one).  Defect
cells (counted cells with n != 6) joined by a Voronoi neighbour bond form clusters; a
cluster of size 2 and charge 0 (a bound 5-7 pair) is a dislocation (in a hexagonal wrinkle
pattern: a penta-hepta defect), larger neutral clusters are dislocation pairs or grain
boundary segments, charged clusters are disclinations or scars.  On a torus the charges
sum to zero (Euler characteristic 0): :func:`euler_sum` is checked by the caller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

SIDES = (4, 5, 6, 7, 8)


@dataclass
class Cluster:
    size: int
    charge: int
    x: float
    y: float
    sides: list[int]

    def to_dict(self) -> dict:
        return {"size": self.size, "charge": self.charge, "x": self.x, "y": self.y, "sides": self.sides}


def counts(n_sides: np.ndarray, counted: np.ndarray) -> dict[str, int]:
    """Cells per number of sides, keys "4".."8" (cells with fewer or more are not listed here)."""
    c = n_sides[counted]
    return {str(k): int(np.count_nonzero(c == k)) for k in SIDES}


def euler_sum(n_sides: np.ndarray, counted: np.ndarray) -> int:
    """sum over counted cells of (6 - n); exactly 0 on a periodic domain."""
    return int((6 - n_sides[counted]).sum())


def clusters(n_sides: np.ndarray, counted: np.ndarray, src: np.ndarray, dst: np.ndarray,
             points: np.ndarray, box: tuple[float, float, float, float], periodic: bool
             ) -> list[Cluster]:
    """Connected clusters of defect cells (counted, n != 6), largest first."""
    n = n_sides.size
    bad = counted & (n_sides != 6)
    if not bad.any():
        return []
    e = bad[src] & bad[dst]
    g = coo_matrix((np.ones(int(e.sum())), (src[e], dst[e])), shape=(n, n))
    _, comp = connected_components(g, directed=False)
    ids = np.nonzero(bad)[0]
    _, inv = np.unique(comp[ids], return_inverse=True)
    x0, y0, Lx, Ly = box
    order = np.argsort(inv, kind="stable")
    groups = np.split(ids[order], np.cumsum(np.bincount(inv))[:-1])
    out = []
    for mem in groups:
        q = 6 - n_sides[mem]
        xy = points[mem]
        if periodic:  # circular mean of the positions
            tx = 2 * np.pi * (xy[:, 0] - x0) / Lx
            ty = 2 * np.pi * (xy[:, 1] - y0) / Ly
            cx = x0 + (np.arctan2(np.sin(tx).mean(), np.cos(tx).mean()) % (2 * np.pi)) * Lx / (2 * np.pi)
            cy = y0 + (np.arctan2(np.sin(ty).mean(), np.cos(ty).mean()) % (2 * np.pi)) * Ly / (2 * np.pi)
        else:
            cx, cy = xy.mean(0)
        out.append(Cluster(size=int(mem.size), charge=int(q.sum()), x=float(cx), y=float(cy),
                           sides=sorted(int(s) for s in n_sides[mem])))
    out.sort(key=lambda c: (-c.size, c.charge, c.x, c.y))
    return out


def cluster_summary(cl: list[Cluster]) -> dict[str, int]:
    """Histogram of clusters by "size,charge" (e.g. "2,0" = isolated 5-7 dislocations)."""
    out: dict[str, int] = {}
    for c in cl:
        key = f"{c.size},{c.charge:+d}" if c.charge else f"{c.size},0"
        out[key] = out.get(key, 0) + 1
    return dict(sorted(out.items(), key=lambda kv: tuple(int(v) for v in kv[0].split(","))))
