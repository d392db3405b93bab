"""Analysis picture of a field (like the paper's Fig. 5c), written with matplotlib's Agg canvas.

Three panels: the analysed field as a height map with a colorbar (units of h); the same field in
grey with the Voronoi cell of every counted site outlined and filled by its number of sides
(legend only for the side counts present, 6 left unfilled) and the defect sites marked; the
number of cells per number of sides (integer ticks); a field without cells (flat) gets the
height map only.  The title carries the caller's line (model,
load) and the analysis line (pattern, rms amplitude, wavelength, defects, psi6); see
docs/physics.md, 'Pattern analysis'.  Wide boxes (Lx > 1.6 Ly) stack the maps vertically.
Uses ``matplotlib.figure.Figure`` + ``FigureCanvasAgg`` directly, so no global backend is
switched and nothing is shown on screen.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator
from scipy.spatial import Voronoi

from .core import Analysis
from .defects import SIDES

COLOURS = {4: "#7b3294", 5: "#d7191c", 6: "none", 7: "#2c7bb6", 8: "#1a9641"}
OTHER = "#ff9900"  # fewer than 4 or more than 8 sides
HIST_SIX = "#bbbbbb"  # the 6-sided bar (unfilled on the map)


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


def summary_line(a: Analysis) -> str:
    """Pattern, rms amplitude, wavelength, cells, defects and psi6 of ``a`` in one line."""
    s = f"{a.pattern}  |  rms {a.amplitude_rms:.3g} h"
    if a.pattern != "flat":
        cells = f"{a.n_cells} cell" + ("" if a.n_cells == 1 else "s")
        s += f", \u03bb = {a.wavelength:.3g} h  |  {cells}, {a.defects} defects, \u03c8\u2086 = {a.psi6:.2f}"
    return s


def _extent(a: Analysis) -> tuple[float, float, float, float]:
    g = a.grid
    return (g.x0 - g.dx / 2, g.x0 + (g.nx - 0.5) * g.dx, g.y0 - g.dy / 2, g.y0 + (g.ny - 0.5) * g.dy)


def _frame(ax, a: Analysis) -> None:
    x0, y0, Lx, Ly = a.box
    ax.set_xlim(x0, x0 + Lx)
    ax.set_ylim(y0, y0 + Ly)
    ax.set_aspect("equal")
    ax.set_xlabel("x / h")
    ax.set_ylabel("y / h")


def _height_panel(fig, ax, a: Analysis) -> None:
    """The analysed field, mean removed, symmetric RdBu scale, colorbar in units of h."""
    if a.w is not None and a.grid is not None:
        w = np.asarray(a.w) - np.mean(a.w)
        lim = float(np.max(np.abs(w))) or 1.0
        im = ax.imshow(w, origin="lower", extent=_extent(a), cmap="RdBu_r", vmin=-lim, vmax=lim,
                       interpolation="bilinear")
        label = "w / h" if a.field == "height" else f"{a.field} (polarity {a.polarity})"
        fig.colorbar(im, ax=ax, label=label, shrink=0.9)
    _frame(ax, a)
    ax.set_title(f"field ({a.field}, {'periodic' if a.periodic else 'bounded'})", fontsize=9)


def _voronoi_panel(ax, a: Analysis) -> None:
    """Grey field, Voronoi cells outlined in black and filled by side count, defect sites marked."""
    if a.w is not None and a.grid is not None:
        ax.imshow(a.w, origin="lower", extent=_extent(a), cmap="gray", interpolation="nearest", alpha=0.6)
    polys, idx = cell_polygons(a)
    present = []
    if polys:
        sides = a.sides[idx].astype(int)
        face = [COLOURS.get(int(s), OTHER) for s in sides]
        ax.add_collection(PolyCollection(polys, facecolors=face, edgecolors="k", linewidths=0.9,
                                         alpha=0.75))
        present = sorted(set(sides.tolist()))
    d = a.counted & (a.sides != 6)
    if d.any():
        ax.scatter(a.sites[d, 0], a.sites[d, 1], s=12, c=[COLOURS.get(int(s), OTHER) for s in a.sides[d]],
                   edgecolors="k", linewidths=0.5, zorder=3)
    _frame(ax, a)
    ax.set_title("Voronoi cells by number of sides", fontsize=9)
    if present:
        n = {s: int(np.sum(a.sides[idx] == s)) for s in present}
        ax.legend(handles=[Patch(facecolor="white" if s == 6 else COLOURS.get(s, OTHER), edgecolor="k",
                                 label=f"{s} sides ({n[s]})") for s in present],
                  loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, framealpha=0.9, borderaxespad=0)


def _count_panel(ax, a: Analysis) -> None:
    """Cells per number of sides, integer ticks on both axes."""
    vals = [int(a.counts[str(s)]) for s in SIDES]
    bars = ax.bar(SIDES, vals, color=[HIST_SIX if s == 6 else COLOURS[s] for s in SIDES], edgecolor="k")
    ax.bar_label(bars, fontsize=8)
    ax.set_xticks(SIDES)
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylim(0, max(max(vals), 1) * 1.15)
    ax.set_xlabel("sides of the Voronoi cell")
    ax.set_ylabel("number of cells")
    ax.set_title(f"cell counts ({a.n_cells} counted of {a.n_sites} sites)", fontsize=9)


def analysis_figure(a: Analysis, title: str | None = None) -> Figure:
    """The analysis Figure of ``a`` (see module doc); ``title``: the caller's first title line."""
    x0, y0, Lx, Ly = a.box
    wide = Lx > 1.6 * Ly
    cells = a.n_cells > 0
    if wide:
        mh = min(max(9.0 * Ly / Lx, 1.2), 4.5)
        fig = Figure(figsize=(10.0, (2 * mh + 3.6) if cells else mh + 1.4), layout="constrained")
        axes = fig.subplots(3, 1, height_ratios=[mh, mh, 2.6]) if cells else [fig.subplots()]
    else:
        mw = min(max(4.6 * Lx / Ly, 3.0), 6.0)
        fig = Figure(figsize=((2 * mw + 4.6) if cells else mw + 1.4, 4.8), layout="constrained")
        axes = fig.subplots(1, 3, width_ratios=[mw + 1.0, mw + 1.2, 3.0]) if cells else [fig.subplots()]
    FigureCanvasAgg(fig)
    _height_panel(fig, axes[0], a)
    if cells:
        _voronoi_panel(axes[1], a)
        _count_panel(axes[2], a)
    fig.suptitle((f"{title}\n" if title else "") + summary_line(a), fontsize=10)
    return fig


def plot_analysis(a: Analysis, path: str | Path, title: str | None = None, dpi: int = 120) -> Path:
    """Write the analysis figure of ``a`` (:func:`analysis_figure`) to ``path`` (PNG); return the path."""
    path = Path(path)
    analysis_figure(a, title).savefig(path, dpi=dpi)
    return path
