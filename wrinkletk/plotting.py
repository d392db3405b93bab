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

# Axis labels of sweep keys: physical symbols, lengths in units of the film thickness h
# (docs/physics.md, 'Conventions and units').  Keys may be dotted scene paths (material.mu_ratio).
SYMBOLS = {"mu_ratio": r"stiffness ratio $\mu_f/\mu_s$", "eps_p": r"prestrain $\varepsilon_p$",
           "eps_over_epsc": r"$\varepsilon_p/\varepsilon_c$", "eps_c": r"$\varepsilon_c$",
           "stretch_y": "stretch_y", "K_over_mu": r"$K_s/\mu_s$", "Lx": r"$L_x$ / h", "Ly": r"$L_y$ / h",
           "depth": "substrate depth / h", "wavelength": r"$\lambda$ / h", "amplitude_rms": "rms amplitude / h"}


def axis_label(key: str) -> str:
    """The physical symbol of sweep key ``key`` (the last part of a dotted path), else the key."""
    return SYMBOLS.get(str(key).rsplit(".", 1)[-1], str(key))


def load_line(model: str, eps_p: float, stretch_y: float, eps_c: float | None = None) -> str:
    """The load of a snapshot: model, \u03b5_p (and \u03b5_p/\u03b5_c if ``eps_c``), stretch_y."""
    s = f"{model}: \u03b5_p = {eps_p:.4g}"
    if eps_c:
        s += f" (\u03b5_p/\u03b5_c = {eps_p / eps_c:.3g})"
    return s + f", stretch_y = {stretch_y:.3g}"


def snapshot_title(model: str, eps_p: float, stretch_y: float, descriptors: dict, eps_c: float | None = None) -> str:
    """Two-line picture title: model, \u03b5_p (and \u03b5_p/\u03b5_c if ``eps_c``), stretch_y;
    pattern, rms amplitude and wavelength (in h) from ``descriptors``."""
    load = load_line(model, eps_p, stretch_y, eps_c)
    d = descriptors or {}
    parts = [str(d.get("pattern") or "no pattern analysis")]
    if d.get("amplitude_rms") is not None:
        parts.append(f"rms {d['amplitude_rms']:.3g} h")
    if d.get("wavelength") is not None and d.get("pattern") != "flat":
        parts.append(f"\u03bb = {d['wavelength']:.3g} h")
    return load + "\n" + ", ".join(parts)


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
    fig.colorbar(im, ax=ax, shrink=0.8, label="w / h (mean removed)")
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
    ax.set_xlabel(axis_label(x))
    ax.set_ylabel(axis_label(y))
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title, fontsize=10)
    if seen or curves:
        ax.legend(fontsize=8, title="pattern", loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0)
    return _save(fig, path, dpi)
