"""Figures: height maps of snapshots and phase diagrams of sweeps (matplotlib, Agg backend).

Every function writes a PNG atomically (temporary file, then rename) and returns its path.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from .fileio import file_mode

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

PATTERN_COLOURS = {"flat": "#d9d9d9", "unclassified": "#7f7f7f", "stripes": "#1f77b4", "hexagons": "#d62728", "squares": "#2ca02c",
                   "labyrinth": "#9467bd", "herringbone": "#8c564b", "mixed": "#ff7f0e", None: "#ffffff"}


def _save(fig, path: Path, dpi: int) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix="." + path.stem + ".", suffix=".png")
    os.fchmod(fd, file_mode())  # mkstemp makes 0600; the user's umask like every file of the library
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight")
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def height_map(w: np.ndarray, x: np.ndarray, y: np.ndarray, path: str | Path, title: str = "",
               dpi: int = 110) -> Path:
    """Top-surface height w (ny, nx) as an image in units of h (blue: dents, red: bumps)."""
    w = np.asarray(w) - np.mean(w)
    dx = x[1] - x[0] if len(x) > 1 else 1.0
    dy = y[1] - y[0] if len(y) > 1 else 1.0
    extent = [x[0], x[-1] + dx, y[0], y[-1] + dy]
    lim = float(np.max(np.abs(w))) or 1.0
    aspect = (extent[3] - extent[2]) / max(extent[1] - extent[0], 1e-12)
    fig, ax = plt.subplots(figsize=(5.6, 5.6 * min(max(aspect, 0.3), 3.0) + 0.4))
    im = ax.imshow(w, origin="lower", extent=extent, cmap="RdBu_r", vmin=-lim, vmax=lim, interpolation="bilinear")
    ax.set_xlabel("x / h")
    ax.set_ylabel("y / h")
    if title:
        ax.set_title(title, fontsize=9)
    fig.colorbar(im, ax=ax, shrink=0.8, label="w / h")
    return _save(fig, path, dpi)


def phase_diagram(rows: list[dict], path: str | Path, x: str = "mu_ratio", y: str = "eps_p",
                  title: str = "", dpi: int = 110, curves: dict | None = None) -> Path:
    """Scatter of sweep results in (x, y), coloured by ``pattern`` (log x axis when x > 0 spans a decade).

    ``curves``: optional {label: (xs, ys)} drawn as lines (e.g. the exact onset eps_c(mu_ratio)).
    """
    fig, ax = plt.subplots(figsize=(6.0, 4.5))
    for label, (cx, cy) in (curves or {}).items():
        ax.plot(cx, cy, "k--", lw=1.0, label=label)
    seen = set()
    for r in rows:
        p = r.get("pattern")
        label = str(p) if p not in seen else None
        seen.add(p)
        ax.scatter(float(r[x]), float(r[y]), s=90, c=PATTERN_COLOURS.get(p, "#000000"),
                   edgecolors="k", label=label)
    xs = [float(r[x]) for r in rows]
    if xs and min(xs) > 0 and max(xs) / min(xs) >= 10:
        ax.set_xscale("log")
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    if title:
        ax.set_title(title, fontsize=9)
    if seen or curves:
        ax.legend(fontsize=8, title="pattern")
    return _save(fig, path, dpi)
