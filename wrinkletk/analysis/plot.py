"""Defect map and counts histogram (like the paper's Fig. 5c), written with matplotlib's Agg canvas.

Left: the analysed field (grey) with the Voronoi cell of every counted site coloured by its
number of sides (6 left transparent) and the defect sites marked; right: cells per number
of sides.  Uses ``matplotlib.figure.Figure`` + ``FigureCanvasAgg`` directly, so no global
backend is switched and nothing is shown on screen.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from scipy.spatial import Voronoi

from .core import Analysis
from .defects import SIDES

COLOURS = {4: "#7b3294", 5: "#d7191c", 6: "none", 7: "#2c7bb6", 8: "#1a9641"}
OTHER = "#ff9900"  # fewer than 4 or more than 8 sides


def cell_polygons(a: Analysis) -> tuple[list[np.ndarray], np.ndarray]:
    """Voronoi polygons of the counted cells (periodic cells may stick out of the box) and their indices."""
    t = a.tessellation
    if t is None:
        return [], np.zeros(0, int)
    vor = Voronoi(t.all_points)
    polys, idx = [], []
    for i in np.nonzero(a.counted)[0]:
        reg = vor.regions[vor.point_region[i]]
        if not reg or -1 in reg:
            continue
        polys.append(vor.vertices[reg])
        idx.append(i)
    return polys, np.asarray(idx, int)


def plot_analysis(a: Analysis, path: str | Path, title: str | None = None, dpi: int = 120) -> Path:
    """Write the defect map and the counts histogram of ``a`` to ``path`` (PNG); return the path."""
    path = Path(path)
    fig = Figure(figsize=(12.5, 5.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax, axh = fig.subplots(1, 2, width_ratios=[2.2, 1])
    x0, y0, Lx, Ly = a.box
    if a.w is not None and a.grid is not None:
        g = a.grid
        ext = (g.x0 - g.dx / 2, g.x0 + (g.nx - 0.5) * g.dx, g.y0 - g.dy / 2, g.y0 + (g.ny - 0.5) * g.dy)
        ax.imshow(a.w, origin="lower", extent=ext, cmap="gray", interpolation="nearest")
    polys, idx = cell_polygons(a)
    if polys:
        sides = a.sides[idx]
        face = [COLOURS.get(int(s), OTHER) for s in sides]
        ax.add_collection(PolyCollection(polys, facecolors=face, edgecolors="#ffd34d",
                                         linewidths=0.4, alpha=0.55))
    d = a.counted & (a.sides != 6)
    if d.any():
        ax.scatter(a.sites[d, 0], a.sites[d, 1], s=10,
                   c=[COLOURS.get(int(s), OTHER) for s in a.sides[d]], edgecolors="k", linewidths=0.4)
    ax.set_xlim(x0, x0 + Lx)
    ax.set_ylim(y0, y0 + Ly)
    ax.set_aspect("equal")
    ax.set_xlabel("x / h")
    ax.set_ylabel("y / h")
    ax.set_title(title or (f"{a.pattern}: {a.n_cells} cells, {a.defects} defects, "
                           f"psi6 = {a.psi6:.3f}, lambda = {a.wavelength:.3g} h"))
    ax.legend(handles=[Patch(facecolor=COLOURS[s] if s != 6 else "white", edgecolor="k",
                             label=f"{s}-sided") for s in SIDES], loc="upper right", fontsize=7,
              framealpha=0.8)
    vals = [a.counts[str(s)] for s in SIDES]
    bars = axh.bar([str(s) for s in SIDES], vals,
                   color=[COLOURS[s] if s != 6 else "#bbbbbb" for s in SIDES], edgecolor="k")
    axh.bar_label(bars, fontsize=8)
    axh.set_xlabel("sides of the Voronoi cell")
    axh.set_ylabel("cells")
    axh.set_title(f"counts (polarity {a.polarity}, field {a.field})")
    fig.savefig(path, dpi=dpi)
    return path
