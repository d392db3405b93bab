"""Result containers shared by the models, and their writers (DESIGN.md "Field file", summary.json).

- :class:`Snapshot`: one recorded load state (top-surface height w on the grid, load, energy and
  the pattern descriptors of DESIGN.md).
- :class:`Result`: model name, resolved scene, snapshots, run time, files written.
- :func:`write_field`, :func:`write_json`, :func:`save_checkpoint`: atomic writes (a temporary file
  in the same folder, then ``os.replace``), so a crash never leaves a half-written file.
- :func:`describe`: pattern descriptors of a field.  Uses ``wrinkletk.analysis.analyze`` when it
  is available; until then it fills the wavelength and amplitudes itself and leaves
  pattern/counts/defects/psi6 as None (one call to swap).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


def _json_safe(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return "nan" if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, np.generic):
        return _json_safe(obj.item())
    if isinstance(obj, np.ndarray):
        return _json_safe(obj.tolist())
    return obj


def dumps(obj: Any) -> str:
    return json.dumps(_json_safe(obj), indent=2, allow_nan=False)


def atomic_write(path: Path, write) -> None:
    """Call ``write(fh)`` on a temporary file beside ``path``, fsync, rename; remove it on failure."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix="." + path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def require_new_folder(path: str | Path, option: str = "--out") -> Path:
    """Refuse an output folder that exists and is not empty (or is a file): nothing on disk is overwritten."""
    from .errors import InputError

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"{option} = '{path}': is an existing file; give a new folder name")
    if path.is_dir() and any(path.iterdir()):
        raise InputError(f"{option} = '{path}': exists and is not empty; choose a new folder (nothing is overwritten)")
    return path


def write_json(path: str | Path, obj: Any) -> Path:
    atomic_write(Path(path), lambda fh: fh.write((dumps(obj) + "\n").encode()))
    return Path(path)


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


def _analysis_available():
    try:
        from .analysis import analyze  # noqa: F401
        return analyze
    except ImportError:
        return None


def describe(w: np.ndarray, x: np.ndarray, y: np.ndarray, periodic: bool = True) -> dict:
    """Descriptors of a height field: amplitudes, wavelength, pattern, counts, defects, psi6."""
    w = np.asarray(w, dtype=float)
    dev = w - w.mean()
    Lx = float(x[1] - x[0]) * len(x) if len(x) > 1 else 1.0
    Ly = float(y[1] - y[0]) * len(y) if len(y) > 1 else 1.0
    out = {
        "amplitude_rms": float(np.sqrt(np.mean(dev ** 2))),
        "amplitude_ptp": float(w.max() - w.min()),
        "wavelength": spectral_wavelength(w, Lx, Ly),
        "pattern": None, "counts": None, "defects": None, "psi6": None,
    }
    analyze = _analysis_available()
    if analyze is not None:
        try:
            d = analyze(w, x, y, periodic=periodic).to_dict()
        except Exception:  # noqa: BLE001 - analysis problems must not lose a model run
            d = {}
        for key in ("pattern", "wavelength", "counts", "defects", "psi6", "polarity"):
            if key in d and d[key] is not None:
                out[key] = d[key]
    return out


@dataclass
class Snapshot:
    """One recorded load state of a model (fields on the top surface, reference coordinates)."""

    eps_p: float
    stretch_y: float
    x: np.ndarray
    y: np.ndarray
    w: np.ndarray  # (ny, nx)
    energy: float
    periodic: bool = True
    von_mises: np.ndarray | None = None
    info: dict = field(default_factory=dict)  # model-specific (steps, residual, ...)
    descriptors: dict = field(default_factory=dict)
    field_path: str | None = None

    def analyse(self) -> dict:
        self.descriptors = describe(self.w, self.x, self.y, self.periodic)
        return self.descriptors

    def to_dict(self) -> dict:
        d = {"eps_p": self.eps_p, "stretch_y": self.stretch_y, "energy": self.energy}
        d.update(self.descriptors or describe(self.w, self.x, self.y, self.periodic))
        d["field"] = self.field_path
        d.update({k: v for k, v in self.info.items() if k not in d})
        return d


@dataclass
class Result:
    model: str
    scene: dict
    snapshots: list[Snapshot] = field(default_factory=list)
    runtime_s: float = 0.0
    files: list[str] = field(default_factory=list)
    info: dict = field(default_factory=dict)

    def summary(self) -> dict:
        d = {"model": self.model, "scene": self.scene, "runtime_s": self.runtime_s,
             "snapshots": [s.to_dict() for s in self.snapshots], "files": list(self.files)}
        d.update({k: v for k, v in self.info.items() if k not in d})
        return d


def write_field(path: str | Path, snap: Snapshot, meta: dict) -> Path:
    """Field npz per DESIGN.md: x, y, w (ny, nx), periodic, eps_p, [von_mises], meta (JSON; has stretch_y)."""
    meta = {**meta, "stretch_y": snap.stretch_y}  # the npz keys are fixed by DESIGN.md
    arrays = {"x": snap.x, "y": snap.y, "w": snap.w, "periodic": np.bool_(snap.periodic),
              "eps_p": np.float64(snap.eps_p), "meta": np.array(dumps(meta))}
    if snap.von_mises is not None:
        arrays["von_mises"] = snap.von_mises
    atomic_write(Path(path), lambda fh: np.savez_compressed(fh, **arrays))
    return Path(path)


def read_field(path: str | Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        d = {k: z[k] for k in z.files}
    d["meta"] = json.loads(str(d["meta"]))
    d["periodic"] = bool(d["periodic"])
    d["eps_p"] = float(d["eps_p"])
    return d


def save_checkpoint(path: str | Path, **arrays) -> Path:
    """Atomic npz checkpoint of arbitrary arrays (restart data)."""
    atomic_write(Path(path), lambda fh: np.savez(fh, **arrays))
    return Path(path)


def load_checkpoint(path: str | Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def snapshot_stem(i: int, snap: Snapshot) -> str:
    s = f"snap{i:03d}_eps{snap.eps_p:.5f}"
    if snap.stretch_y:
        s += f"_sy{snap.stretch_y:.4f}"
    return s


def write_result(result: Result, out: str | Path, fields: bool = True, plots: bool = True,
                 meta: dict | None = None) -> Path:
    """Write what is asked for into ``out``: field npz and PNG per snapshot, then summary.json.

    Snapshot descriptors are computed once here (:meth:`Snapshot.analyse`).  Returns the path of
    summary.json; ``result.files`` lists every file written.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    meta = dict(meta or {})
    meta.setdefault("model", result.model)
    for i, snap in enumerate(result.snapshots):
        if not snap.descriptors:
            snap.analyse()
        stem = snapshot_stem(i, snap)
        if fields:
            p = write_field(out / f"{stem}.npz", snap, {**meta, "scene": result.scene, **result.info})
            snap.field_path = str(p)
            result.files.append(str(p))
        if plots:
            from .plotting import height_map

            d = snap.descriptors
            title = (f"{result.model}: eps_p = {snap.eps_p:g}"
                     + (f", stretch_y = {snap.stretch_y:g}" if snap.stretch_y else "")
                     + f"  |  rms {d['amplitude_rms']:.3g} h, wavelength {d['wavelength']:.3g} h"
                     + (f", {d['pattern']}" if d.get("pattern") else ""))
            p = height_map(snap.w, snap.x, snap.y, out / f"{stem}.png", title=title)
            result.files.append(str(p))
    summary = out / "summary.json"
    result.files.append(str(summary))
    write_json(summary, result.summary())
    return summary
