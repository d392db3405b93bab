"""The result of a model run and its one writer (docs/architecture.md, "Data path", "File contracts").

Both models (:mod:`wrinkletk.reduced`, :mod:`wrinkletk.fe`) return a :class:`Result` and write it
with the same functions:

- :class:`Snapshot`: one recorded load state: the top-surface height w on the grid (x, y),
  eps_p, stretch_y, energy, optional von Mises field, model-specific ``info`` (steps, residual,
  static, ...), the pattern descriptors (:func:`describe`) and the files written for it.
- :class:`Result`: model name, resolved scene, snapshots, run time, run statistics (``info``:
  onset, resolution, work counts, ...), files.  :meth:`Result.summary` is the summary.json dict.
- :class:`Layout`: the file names of a model's result folder (a stem per snapshot, the plot,
  whether the summary names files relative to the folder): the only per-model part of writing.
- :func:`write_snapshot` writes one snapshot (field npz, PNG) as soon as it exists (the FE run
  checkpoints after every snapshot); :func:`write_summary` writes summary.json at the end;
  :func:`write_result` does both for a finished run.  Every write is atomic
  (:func:`wrinkletk.fileio.atomic_write`); the field npz is :mod:`wrinkletk.fieldfile`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .fieldfile import read_field, write_field  # noqa: F401  (read_field: the reader of what is written here)
from .fileio import atomic_write, dumps, nan_to_null, write_json  # noqa: F401  (shared by every writer of the library)

DESCRIPTOR_KEYS = ("amplitude_rms", "amplitude_ptp", "wavelength", "pattern", "counts", "defects", "psi6",
                   "polarity")


def require_new_folder(path: str | Path, option: str = "--out") -> Path:
    """Refuse an output folder that exists and is not empty (or is a file): nothing on disk is overwritten."""
    from .errors import InputError

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"{option} = '{path}': is an existing file; give a new folder name")
    if path.is_dir() and any(path.iterdir()):
        raise InputError(f"{option} = '{path}': exists and is not empty; choose a new folder (nothing is overwritten)")
    return path


def spectral_wavelength(w: np.ndarray, Lx: float, Ly: float) -> float:
    """Dominant wavelength: 2 pi / (power-weighted mean |k|) of w - mean(w) (nan if flat)."""
    ny, nx = w.shape
    wh = np.fft.rfft2(w - w.mean())
    P = np.abs(wh) ** 2
    P[:, 1:-1] *= 2.0
    kx = 2 * np.pi * np.fft.rfftfreq(nx, d=Lx / nx)
    ky = 2 * np.pi * np.fft.fftfreq(ny, d=Ly / ny)
    K = np.hypot(*np.meshgrid(kx, ky))
    tot = P.sum()
    if not tot > 0:
        return math.nan
    return float(2 * np.pi / ((P * K).sum() / tot))


def analyse(w: np.ndarray, x: np.ndarray, y: np.ndarray, periodic: bool = True) -> tuple[dict, Any]:
    """(descriptors, Analysis or None) of a height field: amplitudes, wavelength, pattern, counts,
    defects, psi6, polarity (:func:`wrinkletk.analysis.analyze`, polarity "auto").  A failure of
    the analysis leaves pattern/counts/defects/psi6 None and the spectral wavelength: it must not
    lose a model run."""
    from .analysis import analyze

    w = np.asarray(w, dtype=float)
    dev = w - w.mean()
    Lx = float(x[1] - x[0]) * len(x) if len(x) > 1 else 1.0
    Ly = float(y[1] - y[0]) * len(y) if len(y) > 1 else 1.0
    out = {"amplitude_rms": float(np.sqrt(np.mean(dev ** 2))), "amplitude_ptp": float(w.max() - w.min()),
           "wavelength": spectral_wavelength(w, Lx, Ly),
           "pattern": None, "counts": None, "defects": None, "psi6": None}
    try:
        a = analyze(w, x, y, periodic=periodic, polarity="auto", field="height")
        d = a.to_dict()
    except Exception:  # noqa: BLE001 - analysis problems must not lose a model run
        a, d = None, {}
    for key in ("pattern", "wavelength", "counts", "defects", "psi6", "polarity"):
        if key in d and d[key] is not None:
            out[key] = d[key]
    return out, a


def describe(w: np.ndarray, x: np.ndarray, y: np.ndarray, periodic: bool = True) -> dict:
    """The descriptors of :func:`analyse` alone."""
    return analyse(w, x, y, periodic)[0]


@dataclass
class Snapshot:
    """One recorded load state of a model (fields on the top surface, reference coordinates).

    ``t``: the model's pseudo time of the state (kept in checkpoints, not in summary.json);
    ``files``: what :func:`write_snapshot` wrote for it (names as the summary lists them).
    A snapshot read back from a record (:meth:`from_record`, FE resume) has no arrays."""

    eps_p: float
    stretch_y: float
    x: np.ndarray | None
    y: np.ndarray | None
    w: np.ndarray | None  # (ny, nx)
    energy: float
    periodic: bool = True
    von_mises: np.ndarray | None = None
    info: dict = field(default_factory=dict)  # model-specific (steps, residual, static, ...)
    descriptors: dict = field(default_factory=dict)
    field_path: str | None = None
    t: float | None = None
    files: list = field(default_factory=list)
    analysis: Any = field(default=None, repr=False)

    def analyse(self) -> dict:
        self.descriptors, self.analysis = analyse(self.w, self.x, self.y, self.periodic)
        return self.descriptors

    def to_dict(self) -> dict:
        """The summary.json entry: eps_p, stretch_y, energy, the descriptors, field, then info."""
        d = {"eps_p": self.eps_p, "stretch_y": self.stretch_y, "energy": self.energy}
        d.update(self.descriptors or describe(self.w, self.x, self.y, self.periodic))
        d["field"] = self.field_path
        d.update({k: v for k, v in self.info.items() if k not in d})
        return nan_to_null(d)  # an undefined value (residual of a flat end, wavelength of a flat field) is null

    def record(self) -> dict:
        """:meth:`to_dict` with ``t`` and ``files`` (the FE checkpoint's snapshot rows)."""
        return {**self.to_dict(), "t": self.t, "files": list(self.files)}

    @classmethod
    def from_record(cls, rec: dict) -> "Snapshot":
        """The snapshot of a :meth:`record` (no arrays; its files exist on disk)."""
        rest = {k: v for k, v in rec.items() if k not in ("eps_p", "stretch_y", "energy", "field", "t", "files")}
        desc = {k: rest.pop(k) for k in DESCRIPTOR_KEYS if k in rest}
        return cls(eps_p=rec["eps_p"], stretch_y=rec["stretch_y"], x=None, y=None, w=None, energy=rec["energy"],
                   info=rest, descriptors=desc, field_path=rec.get("field"), t=rec.get("t"),
                   files=list(rec.get("files", [])))


@dataclass
class Result:
    """A model run: ``info`` holds the run statistics (summary keys after model, scene, runtime_s,
    snapshots, files); ``files`` the files besides the snapshots' (FE: history.csv) until
    :func:`write_summary` sets it to every file written."""

    model: str
    scene: dict
    snapshots: list[Snapshot] = field(default_factory=list)
    runtime_s: float = 0.0
    files: list[str] = field(default_factory=list)
    info: dict = field(default_factory=dict)

    def summary(self) -> dict:
        """The summary.json dict; a box that is small against the onset wavelength adds ``warnings``
        and loses its pattern labels (:func:`small_box`)."""
        d = {"model": self.model, "scene": self.scene, "runtime_s": self.runtime_s,
             "snapshots": [s.to_dict() for s in self.snapshots], "files": list(self.files)}
        d.update({k: v for k, v in self.info.items() if k not in d})
        g, lam = self.scene.get("geometry", {}), (self.info.get("onset") or {}).get("wavelength")
        if lam and "Lx" in g and "Ly" in g:
            notes, unlabelled = small_box(float(g["Lx"]), float(g["Ly"]), float(lam))
            if notes:
                d["warnings"] = [*d.get("warnings", []), *notes]
            for snap in d["snapshots"] if unlabelled else ():
                if snap.get("pattern") not in (None, "flat"):
                    snap["pattern"], snap["pattern_note"] = None, unlabelled
        return nan_to_null(d)


def _count(x: float) -> str:
    """x to 2 significant digits, rounded down to 3 decimals where that would show 2 (a side of
    1.99998 wavelengths is 'fewer than two', and says so)."""
    text = f"{x:.2g}"
    return f"{math.floor(x * 1000) / 1000:g}" if x < 2.0 <= float(text) else text


SIDE_RTOL = 1e-4  # relative tolerance of "two wavelengths" in small_box (a side of 2 lambda rounded)


def small_box(Lx: float, Ly: float, wavelength: float) -> tuple[list[str], str | None]:
    """(notes, reason): a note for each side shorter than two onset wavelengths, and the reason why
    no pattern label is given when both sides are (the Voronoi cells of fewer than two periods each
    way do not tell a lattice; "flat", an amplitude verdict, stays).  A side of at least
    2 lambda (1 - ``SIDE_RTOL``) counts as two (22.3613 h for the 2 x 11.18069 h of mu 10).
    docs/architecture.md, "File contracts", summary.json ``warnings``."""
    two = 2 * wavelength * (1.0 - SIDE_RTOL)  # a side typed as 2 lambda to 4-5 digits holds two
    both = max(Lx, Ly) < two
    notes = [f"geometry.{name} = {L:g} h holds {_count(L / wavelength)} onset wavelengths ({wavelength:.6g} h): "
             + ("no wrinkle fits along it (a strip: only ridges across it)" if L < wavelength else
                "fewer than two" + ("" if both else "; the pattern label rests on one period"))
             + ("; no pattern label is given (fewer than two along both sides)" if both else "")
             for name, L in (("Lx", Lx), ("Ly", Ly)) if L < two]
    reason = (f"no pattern label: the box ({Lx:g} h x {Ly:g} h) holds fewer than two onset wavelengths "
              f"({wavelength:.4g} h) along both sides" if len(notes) == 2 else None)
    return notes, reason


def snapshot_stem(i: int, snap: Snapshot) -> str:
    """Reduced-model file stem: snap000_eps0.05000[_sy0.0500]."""
    s = f"snap{i:03d}_eps{snap.eps_p:.5f}"
    if snap.stretch_y:
        s += f"_sy{snap.stretch_y:.4f}"
    return s


def plot_height(snap: Snapshot, model: str, path: Path) -> Path:
    """Height map titled with the load and the descriptors (:func:`wrinkletk.plotting.height_map`)."""
    from .plotting import height_map, snapshot_title

    title = snapshot_title(model, snap.eps_p, snap.stretch_y, snap.descriptors, snap.info.get("eps_c"))
    return height_map(snap.w, snap.x, snap.y, path, title=title)


def plot_pattern(snap: Snapshot, model: str, path: Path) -> Path:
    """The analysis figure of the snapshot (:func:`wrinkletk.analysis.plot.plot_analysis`)."""
    from .analysis.plot import plot_analysis
    from .plotting import load_line

    if snap.analysis is None:
        return plot_height(snap, model, path)
    plot_analysis(snap.analysis, path, title=load_line(model, snap.eps_p, snap.stretch_y, snap.info.get("eps_c")))
    return Path(path)


@dataclass(frozen=True)
class Layout:
    """The file names of a model's result folder.

    ``stem(i, snap)``: file stem of snapshot i (``.npz``, ``.png`` appended); ``plot(snap, model,
    path)``: the PNG writer; ``relative``: the summary names files relative to the folder (else
    as ``out / name``)."""

    stem: Callable[[int, Snapshot], str] = snapshot_stem
    plot: Callable[[Snapshot, str, Path], Path] = plot_height
    relative: bool = False

    def ref(self, path: Path) -> str:
        return Path(path).name if self.relative else str(path)


REDUCED_LAYOUT = Layout()


def write_snapshot(out: str | Path, i: int, snap: Snapshot, model: str, meta: dict, layout: Layout = REDUCED_LAYOUT,
                   fields: bool = True, plots: bool = True) -> Snapshot:
    """Analyse snapshot ``i`` (once) and write its field npz (``meta`` + stretch_y as the npz meta)
    and PNG into ``out``; sets ``snap.field_path`` and appends to ``snap.files``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if not snap.descriptors:
        snap.analyse()
    stem = layout.stem(i, snap)
    if fields:
        p = write_field(out / f"{stem}.npz", snap.x, snap.y, snap.w, snap.periodic, snap.eps_p,
                        von_mises=snap.von_mises, meta={**meta, "stretch_y": snap.stretch_y})
        snap.field_path = layout.ref(p)
        snap.files.append(layout.ref(p))
    if plots:
        snap.files.append(layout.ref(layout.plot(snap, model, out / f"{stem}.png")))
    return snap


def write_summary(result: Result, out: str | Path, layout: Layout = REDUCED_LAYOUT,
                  t_start: float | None = None) -> Path:
    """Write summary.json (:meth:`Result.summary`) into ``out``; ``result.files`` becomes every file
    of the run: the snapshots' files (sorted), the model's own (``result.files``), summary.json.
    ``t_start`` (a ``time.perf_counter()`` value): ``result.runtime_s`` becomes the time since then,
    so that it counts the set-up, the analysis and the files written, not only the model's march."""
    if t_start is not None:
        result.runtime_s = time.perf_counter() - t_start
    out = Path(out)
    summary = out / "summary.json"
    snap_files = sorted({f for s in result.snapshots for f in s.files})
    result.files = snap_files + [f for f in result.files if f not in snap_files] + [layout.ref(summary)]
    write_json(summary, result.summary())
    return summary


def write_result(result: Result, out: str | Path, fields: bool = True, plots: bool = True,
                 meta: dict | None = None, layout: Layout = REDUCED_LAYOUT, t_start: float | None = None) -> Path:
    """Write a finished run into ``out``: every snapshot (:func:`write_snapshot`, npz meta = ``meta``,
    model, scene and the run statistics), then summary.json (``t_start``: :func:`write_summary`).
    Returns the path of summary.json."""
    meta = {"model": result.model, **(meta or {})}
    meta = {**meta, "scene": result.scene, **result.info}
    for i, snap in enumerate(result.snapshots):
        write_snapshot(out, i, snap, result.model, meta, layout, fields=fields, plots=plots)
    return write_summary(result, out, layout, t_start)
