"""analyze(): one call from a scalar field to wavelength, lattice, defects, order and pattern.

Pipeline (docs/physics.md, "Pattern analysis"; docs/analysis.md):

1. validate the grid; RMS and peak-to-peak amplitude of ``w - <w>``;
2. spectrum -> dominant wavelength lambda (spectrum.py);
3. polarity: sites are the maxima of ``s w`` with ``s = +1`` ("bumps") or ``-1``
   ("dimples"); "auto" takes the sign of the skewness of w (isolated maxima make a long
   upper tail; a hexagonal lattice of dents has negative skewness);
4. ``s w`` smoothed by a Gaussian of sigma = lambda / 8, which removes pixel noise and
   leaves the lattice peaks in place (the fundamental keeps 73%); on periodic grids this is
   done in Fourier space with the spectrum's FFT, and grids finer than ``max_px`` = 8
   pixels per wavelength are resampled spectrally to 8 (what follows costs the same for any
   model resolution; band-limited fields lose nothing);
5. sites = local maxima (peaks.py), Voronoi neighbours (voronoi.py), counts, defect
   clusters (defects.py), psi6/psi4, stripe order, Euler characteristic (order.py);
6. classifier (classify.py).  For squares the counts use the short-ridge filter (ridges
   shorter than 0.1 x median are dropped: a square lattice has four-fold Voronoi vertices
   and its raw counts are arbitrary 4..8); for every other pattern the raw Voronoi counts,
   whose charges sum to zero on a torus, which is checked.

The paper (seed, Fig. 5) takes the local maxima of the von Mises stress as particles:
``analyze(von_mises, x, y, field="von_mises", polarity="bumps")``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field as dc_field
from typing import Any

import numpy as np
from scipy import ndimage as ndi
from scipy.spatial import QhullError

from ..errors import InputError, SolverError
from . import defects as dfx
from .classify import flat_reason, get_classifier
from .field import FIELD_NAMES, Grid, check_grid
from .order import euler_profile, psi, psi_summary, stripe_order
from .peaks import find_sites
from .spectrum import Spectrum, smooth_resample, spectrum, transform
from .voronoi import Tessellation, tessellate

POLARITIES = ("auto", "dimples", "bumps")
RIDGE_TOL = 0.1  # short-ridge filter for square lattices (fraction of the median ridge)
SMOOTH = 1 / 8  # Gaussian smoothing sigma in units of lambda
RADIUS = 0.4  # half-width of the peak window in units of lambda
FLAT_RMS = 0.02  # height RMS (units of h) below which a height field is flat
MAX_PX = 8.0  # working resolution (pixels per wavelength) for periodic fields


@dataclass
class Analysis:
    """The result of :func:`analyze`; :meth:`to_dict` gives the JSON keys of ``wrinkletk analyze --json``
    (docs/architecture.md, "File contracts")."""

    pattern: str
    reason: str
    wavelength: float
    counts: dict[str, int]
    defects: int
    psi6: float  # global |<psi6>| over the counted cells
    psi6_local: float  # <|psi6|>
    psi4: float  # <|psi4|> (short-ridge-filtered neighbours)
    n_cells: int  # counted cells (all sites when periodic; interior cells when bounded)
    n_sites: int
    polarity: str
    field: str
    periodic: bool
    amplitude_rms: float
    amplitude_ptp: float
    euler_sum: int  # sum over counted cells of 6 - n (0 on a torus)
    dislocations: int  # isolated 5-7 pairs
    clusters: list[dfx.Cluster]
    spectrum: Spectrum
    metrics: dict[str, float]
    box: tuple[float, float, float, float]
    sites: np.ndarray = dc_field(repr=False)  # (N, 2) (x, y)
    sides: np.ndarray = dc_field(repr=False)  # (N,) Voronoi sides as counted
    counted: np.ndarray = dc_field(repr=False)  # (N,) bool
    psi6_site: np.ndarray = dc_field(repr=False)  # (N,) complex
    tessellation: Tessellation | None = dc_field(default=None, repr=False)
    grid: Grid | None = dc_field(default=None, repr=False)
    w: np.ndarray | None = dc_field(default=None, repr=False)  # the analysed field (not copied)
    timings: dict[str, float] = dc_field(default_factory=dict, repr=False)  # seconds per stage

    @property
    def defect_sites(self) -> np.ndarray:
        """Positions (K, 2) of the counted cells with a number of sides other than 6."""
        return self.sites[self.counted & (self.sides != 6)]

    def to_dict(self, sites: bool = False) -> dict[str, Any]:
        """JSON-ready dict: the summary keys first (pattern, wavelength, counts, defects, psi6, n_cells,
        polarity, spectrum), then the details (positions if ``sites``)."""

        def num(v):
            return None if v is None or (isinstance(v, float) and math.isnan(v)) else v

        d = {
            "pattern": self.pattern,
            "wavelength": num(self.wavelength),
            "counts": dict(self.counts),
            "defects": self.defects,
            "psi6": num(self.psi6),
            "n_cells": self.n_cells,
            "polarity": self.polarity,
            "spectrum": self.spectrum.peaks,
            "field": self.field,
            "periodic": self.periodic,
            "reason": self.reason,
            "n_sites": self.n_sites,
            "counts_other": int(np.count_nonzero(self.counted & ((self.sides < 4) | (self.sides > 8)))),
            "psi6_local": num(self.psi6_local),
            "psi4": num(self.psi4),
            "euler_sum": self.euler_sum,
            "dislocations": self.dislocations,
            "clusters": dfx.cluster_summary(self.clusters),
            "amplitude_rms": self.amplitude_rms,
            "amplitude_ptp": self.amplitude_ptp,
            "metrics": {k: num(v) for k, v in self.metrics.items()},
        }
        if sites:
            d["sites"] = [{"x": float(p[0]), "y": float(p[1]), "sides": int(s), "counted": bool(c)}
                          for p, s, c in zip(self.sites, self.sides, self.counted)]
            d["defect_clusters"] = [c.to_dict() for c in self.clusters]
        return d


class _Clock:
    """Seconds spent per stage: each call books the time since the previous one."""

    def __init__(self):
        self.t: dict[str, float] = {}
        self._last = time.perf_counter()

    def __call__(self, stage: str) -> None:
        now = time.perf_counter()
        self.t[stage] = self.t.get(stage, 0.0) + now - self._last
        self._last = now


def _skewness(f: np.ndarray) -> float:
    """Skewness of a zero-mean field (f*f*f: a float power is several times slower)."""
    f2 = f * f
    var = f2.mean()
    return float((f2 * f).mean() / var ** 1.5) if var > 0 else 0.0


def analyze(w, x=None, y=None, periodic: bool = True, polarity: str = "auto",
            field: str = "height", wavelength: float | None = None,
            threshold: float = 0.5, flat_rms: float | None = FLAT_RMS,
            max_px: float | None = MAX_PX, classifier: str = "tree") -> Analysis:
    """Analyse a scalar field ``w`` (ny, nx) on the grid ``x`` (nx,), ``y`` (ny,).

    periodic: the grid is one period of a periodic field (period nx*dx by ny*dy), else a
    bounded (roller) domain whose border cells are not counted.  polarity: "auto",
    "dimples" (sites at minima) or "bumps" (sites at maxima).  field: "height" or
    "von_mises" (a label; the flat test on the RMS amplitude applies to heights only).
    wavelength: override the spectral estimate (units of x).  threshold: sites must exceed
    the mean by this many standard deviations.  flat_rms: RMS height at or below which a
    height field is "flat" (None: never flat by amplitude).  max_px: periodic fields finer
    than this many pixels per wavelength are analysed on a spectrally resampled grid of
    max_px per wavelength (None: always the full grid); bounded fields keep their grid.
    classifier: the registered :class:`.classify.Classifier` that labels the metrics ("tree").
    """
    if polarity not in POLARITIES:
        raise InputError(f"polarity: {polarity!r} is not allowed; allowed: {', '.join(POLARITIES)}")
    if field not in FIELD_NAMES:
        raise InputError(f"field: {field!r} is not allowed; allowed: {', '.join(FIELD_NAMES)}")
    labeller = get_classifier(classifier)
    w, grid = check_grid(w, x, y, periodic)
    box = (grid.x0, grid.y0, grid.Lx, grid.Ly)
    f = w - w.mean()
    rms, ptp = float(np.sqrt((f ** 2).mean())), float(f.max() - f.min())
    clock = _Clock()
    F = transform(w, grid)
    spec = spectrum(w, grid, F)
    clock("spectrum")
    lam = spec.wavelength if wavelength is None else float(wavelength)
    if wavelength is not None and not (math.isfinite(lam) and lam > 0):
        raise InputError(f"wavelength: {wavelength!r} is not allowed; expected a positive number")
    skew = _skewness(f)
    pol = polarity if polarity != "auto" else ("bumps" if skew >= 0 else "dimples")
    metrics: dict[str, float] = {"amplitude_rms": rms, "contrast": spec.contrast, "skewness": skew,
                                 "peak_fraction": spec.peak_fraction, **spec.harmonics}
    res = dict(w=w, grid=grid, box=box, spectrum=spec, polarity=pol, field=field,
               periodic=grid.periodic, amplitude_rms=rms, amplitude_ptp=ptp)
    flat_tol = flat_rms if field == "height" else None
    why = flat_reason(metrics, flat_tol)
    if why is not None:
        return _flat_analysis(why, metrics, res)
    fs, wgrid = _working_field(F, f, grid, lam, 1.0 if pol == "bumps" else -1.0, max_px)
    del F
    pts, _ = find_sites(fs, wgrid, RADIUS * lam, threshold)
    clock("peaks")
    n = len(pts)
    tess, raw, flt, counted, p6, p4, src, dst = _cells(pts, box, grid.periodic)
    clock("voronoi")
    nc = int(counted.sum())
    psi6_g, psi6_l = psi_summary(p6[counted])
    _, psi4_l = psi_summary(p4[counted])
    metrics.update({"psi6_local": psi6_l, "psi6_global": psi6_g, "psi4_local": psi4_l,
                    "f6": float((raw[counted] == 6).mean()) if nc else float("nan"),
                    "f4": float((flt[counted] == 4).mean()) if nc else float("nan")})
    metrics.update(stripe_order(fs, wgrid, lam))
    metrics.update(euler_profile(fs, wgrid, lam))
    metrics["working_grid"] = f"{wgrid.nx}x{wgrid.ny}"
    clock("order")
    pattern, reason = labeller.classify(metrics, flat_tol)
    sides = flt if pattern == "squares" else raw
    cl = dfx.clusters(sides, counted, src, dst, tess.points if tess else pts, box, grid.periodic) \
        if tess is not None else []
    counts = dfx.counts(sides, counted)
    clock("defects")
    res["timings"] = clock.t
    return Analysis(pattern=pattern, reason=reason, wavelength=lam, counts=counts,
                    defects=int(np.count_nonzero(counted & (sides != 6))), psi6=psi6_g,
                    psi6_local=psi6_l, psi4=psi4_l, n_cells=nc, n_sites=n,
                    euler_sum=dfx.euler_sum(sides, counted),
                    dislocations=sum(1 for c in cl if c.size == 2 and c.charge == 0),
                    clusters=cl, metrics=metrics, sites=tess.points if tess else pts, sides=sides,
                    counted=counted, psi6_site=p6, tessellation=tess, **res)


def _flat_analysis(why: str, metrics: dict, res: dict) -> Analysis:
    """The Analysis of a field that is flat by amplitude or spectrum: no sites, no cells."""
    empty = np.zeros(0, int)
    return Analysis(pattern="flat", reason=why, wavelength=float("nan"),
                    counts=dfx.counts(empty, empty.astype(bool)), defects=0, psi6=float("nan"),
                    psi6_local=float("nan"), psi4=float("nan"), n_cells=0, n_sites=0,
                    euler_sum=0, dislocations=0, clusters=[], metrics=metrics,
                    sites=np.zeros((0, 2)), sides=empty, counted=empty.astype(bool),
                    psi6_site=np.zeros(0, complex), **res)


def _working_field(F, f, grid, lam: float, s: float, max_px):
    """The smoothed field whose maxima are the sites, and its grid: periodic fields are smoothed
    (and, finer than ``max_px`` pixels per wavelength, coarsened) in Fourier space from the
    spectrum's FFT ``F``; bounded fields by a Gaussian filter with reflecting borders.  ``s``: +1
    for bumps, -1 for dimples."""
    if grid.periodic:
        nx, ny = grid.nx, grid.ny
        if max_px is not None and min(lam / grid.dx, lam / grid.dy) > max_px:
            nx = min(nx, 2 * math.ceil(grid.Lx / lam * max_px / 2))
            ny = min(ny, 2 * math.ceil(grid.Ly / lam * max_px / 2))
        return smooth_resample(s * F, grid, SMOOTH * lam, nx, ny)
    fs = ndi.gaussian_filter(s * f, (SMOOTH * lam / grid.dy, SMOOTH * lam / grid.dx), mode="reflect")
    return fs, grid


def _cells(pts: np.ndarray, box, periodic: bool):
    """Voronoi cells of the sites: (tessellation or None, raw and ridge-filtered coordination,
    counted mask, per-site psi6 and psi4, neighbour edges src/dst).  Periodic fields are tessellated
    from one site (the images give every site its neighbours), bounded ones from three; 1-2 sites
    on a degenerate periodic lattice (e.g. one site in a rectangle: a 4-sided cell) give no cells."""
    n = len(pts)
    tess = None
    if n >= (1 if periodic else 3):
        try:
            tess = tessellate(pts, box, periodic)
        except QhullError:  # all sites on a line (bounded domain)
            tess = None
    if tess is not None and periodic and n < 3 and dfx.euler_sum(tess.coordination(0.0), tess.counted):
        tess = None
    if tess is None:
        empty = np.zeros(0, int)
        zero = np.zeros(n, int)
        return None, zero, zero, np.zeros(n, bool), np.zeros(n, complex), np.zeros(n, complex), empty, empty
    raw = tess.coordination(0.0)
    flt = tess.coordination(RIDGE_TOL)
    counted = tess.counted
    src, dst, vec = tess.edges(0.0)
    p6 = psi(6, n, src, vec)
    fsrc, _, fvec = tess.edges(RIDGE_TOL)
    p4 = psi(4, n, fsrc, fvec)
    esum_raw = dfx.euler_sum(raw, counted)
    if periodic and esum_raw != 0:
        raise SolverError(f"Voronoi check failed: sum(6 - n) = {esum_raw} on a periodic domain "
                          f"({n} sites); the periodic triangulation is inconsistent")
    return tess, raw, flt, counted, p6, p4, src, dst


def analyze_file(path, field: str = "height", polarity: str = "auto", **kw) -> Analysis:
    """Load a field npz (:func:`~wrinkletk.analysis.field.load_field`) and analyse one of its fields."""
    from .field import load_field

    fld = load_field(path)
    return analyze(fld.array(field), fld.x, fld.y, periodic=fld.periodic, polarity=polarity,
                   field=field, **kw)
