"""Field files (npz): write (atomic, compressed), read and validate; the contract between the models
and the analysis (docs/architecture.md, "File contracts", field npz).

Keys: ``x`` (nx,), ``y`` (ny,) grid coordinates in units of h;
``w`` (ny, nx) top-surface height; ``periodic`` (bool); ``eps_p`` (float); optional
``von_mises`` (ny, nx); optional ``meta`` (JSON string).

Grid convention: the coordinates are uniformly spaced.  On a periodic grid the
period is ``nx*dx`` by ``ny*dy`` (the first point is not repeated at the end).
Any violation is an :class:`~wrinkletk.errors.InputError` whose one-line message
names the key, the value and what is allowed.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .fileio import atomic_write, dumps

REQUIRED_KEYS = ("x", "y", "w", "periodic", "eps_p")
OPTIONAL_KEYS = ("von_mises", "meta")
FIELD_NAMES = ("height", "von_mises")  # "height" is the array w
EXPECTED = ("expected an npz archive of the arrays x, y, w, periodic, eps_p "
            "[, von_mises, meta], as `screen` and `fe` write them (docs/architecture.md, 'File contracts')")


def _not_a_field(path: Path, why: str) -> InputError:
    return InputError(f"FIELD.npz: {str(path)!r} is not a wrinkletk field file ({why}); {EXPECTED}")


@dataclass(frozen=True)
class Grid:
    """A uniform grid: spacings, sizes and (for periodic fields) the periods."""

    x0: float
    y0: float
    dx: float
    dy: float
    nx: int
    ny: int
    periodic: bool

    @property
    def Lx(self) -> float:
        """Box length along x: the period (periodic) or the extent spanned by the samples."""
        return self.nx * self.dx if self.periodic else (self.nx - 1) * self.dx

    @property
    def Ly(self) -> float:
        return self.ny * self.dy if self.periodic else (self.ny - 1) * self.dy

    @property
    def area(self) -> float:
        return self.Lx * self.Ly


@dataclass
class Field:
    """The content of a field npz, validated."""

    x: np.ndarray
    y: np.ndarray
    w: np.ndarray
    periodic: bool
    eps_p: float
    von_mises: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def array(self, name: str = "height") -> np.ndarray:
        """The scalar field called ``name`` ("height" is ``w``; "von_mises")."""
        if name == "height":
            return self.w
        if name == "von_mises":
            if self.von_mises is None:
                raise InputError("field: 'von_mises' is not in this file; allowed here: 'height'")
            return self.von_mises
        raise InputError(f"field: {name!r} is not a field name; allowed: {', '.join(FIELD_NAMES)}")


def _axis(key: str, a: Any) -> np.ndarray:
    a = np.asarray(a)
    if a.ndim != 1:
        raise InputError(f"{key}: shape {a.shape} is not allowed; expected a 1D array of coordinates")
    if a.size < 4:
        raise InputError(f"{key}: {a.size} points; at least 4 grid points are needed")
    if not np.issubdtype(a.dtype, np.number) or np.iscomplexobj(a):
        raise InputError(f"{key}: dtype {a.dtype} is not allowed; expected real numbers")
    a = a.astype(float)
    if not np.all(np.isfinite(a)):
        raise InputError(f"{key}: contains NaN or inf; all coordinates must be finite")
    d = np.diff(a)
    if np.any(d <= 0):
        raise InputError(f"{key}: not strictly increasing; grid coordinates must increase")
    if np.max(np.abs(d - d.mean())) > 1e-6 * d.mean():
        raise InputError(f"{key}: spacing varies from {d.min():g} to {d.max():g}; a uniform grid is required")
    return a


def check_grid(w: Any, x: Any = None, y: Any = None, periodic: bool = True,
               name: str = "w") -> tuple[np.ndarray, Grid]:
    """Validate a scalar field ``w`` (ny, nx) and its coordinates; return (w as float, Grid).

    ``x``/``y`` default to the pixel indices 0..n-1.
    """
    w = np.asarray(w)
    if w.ndim != 2:
        raise InputError(f"{name}: shape {w.shape} is not allowed; expected a 2D array (ny, nx)")
    if not np.issubdtype(w.dtype, np.number) or np.iscomplexobj(w):
        raise InputError(f"{name}: dtype {w.dtype} is not allowed; expected real numbers")
    ny, nx = w.shape
    x = _axis("x", np.arange(nx) if x is None else x)
    y = _axis("y", np.arange(ny) if y is None else y)
    if x.size != nx or y.size != ny:
        raise InputError(f"{name}: shape {w.shape} does not match (len(y), len(x)) = ({y.size}, {x.size})")
    w = np.asarray(w, dtype=float)
    if not np.isfinite(w).all():
        bad = int(np.count_nonzero(~np.isfinite(w)))
        raise InputError(f"{name}: {bad} NaN or inf values; every value must be finite")
    if not isinstance(periodic, (bool, np.bool_)):
        raise InputError(f"periodic: {periodic!r} is not allowed; expected true or false")
    grid = Grid(x0=float(x[0]), y0=float(y[0]), dx=float((x[-1] - x[0]) / (nx - 1)),
                dy=float((y[-1] - y[0]) / (ny - 1)), nx=nx, ny=ny, periodic=bool(periodic))
    return w, grid


def _scalar(key: str, a: np.ndarray, kind: type) -> Any:
    if a.shape != ():
        raise InputError(f"{key}: shape {a.shape} is not allowed; expected a scalar")
    v = a.item()
    if kind is bool:
        if not isinstance(v, (bool, np.bool_)) and v not in (0, 1):
            raise InputError(f"{key}: {v!r} is not allowed; expected a boolean")
        return bool(v)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError(f"{key}: {v!r} is not allowed; expected a number")
    if not np.isfinite(v):
        raise InputError(f"{key}: {v!r} is not allowed; expected a finite number")
    return float(v)


def load_field(path: str | Path) -> Field:
    """Read and validate a field npz (the contract above); raise InputError on any violation."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"FIELD.npz: {str(path)!r} does not exist or is not a file")
    try:
        data = np.load(path, allow_pickle=False)
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        why = ("empty file" if path.stat().st_size == 0 else
               "neither a zip archive nor a numpy array" if isinstance(exc, ValueError) and "pickle" in str(exc)
               else f"{type(exc).__name__}: {exc}")
        raise _not_a_field(path, f"not a readable npz archive: {why}") from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise _not_a_field(path, "it holds a single array, not an npz archive of named arrays")
    with data:
        keys = set(data.files)
        missing = [k for k in REQUIRED_KEYS if k not in keys]
        if missing:
            raise _not_a_field(path, f"missing key {missing[0]!r}; it holds {', '.join(sorted(keys)) or 'no arrays'}")
        unknown = sorted(keys - set(REQUIRED_KEYS) - set(OPTIONAL_KEYS))
        if unknown:
            raise InputError(f"FIELD.npz: unknown key {unknown[0]!r} in {path.name}; allowed: "
                             f"{', '.join(REQUIRED_KEYS + OPTIONAL_KEYS)}")
        try:
            arrays = {k: data[k] for k in keys}
        except ValueError as exc:  # object arrays need pickle
            raise _not_a_field(path, "it holds an object array, which needs pickle; store plain numeric arrays "
                                     "and meta as a string") from None
    periodic = _scalar("periodic", arrays["periodic"], bool)
    eps_p = _scalar("eps_p", arrays["eps_p"], float)
    w, grid = check_grid(arrays["w"], arrays["x"], arrays["y"], periodic, name="w")
    vm = None
    if "von_mises" in arrays:
        vm = np.asarray(arrays["von_mises"])
        if vm.shape != w.shape:
            raise InputError(f"von_mises: shape {vm.shape} does not match w {w.shape}")
        vm, _ = check_grid(vm, arrays["x"], arrays["y"], periodic, name="von_mises")
    meta: dict[str, Any] = {}
    if "meta" in arrays:
        m = arrays["meta"]
        if m.shape != () or m.dtype.kind not in "US":
            raise InputError(f"meta: dtype {m.dtype} shape {m.shape} is not allowed; expected a JSON string")
        text = m.item().decode() if m.dtype.kind == "S" else m.item()
        try:
            meta = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(f"meta: not valid JSON ({exc.msg} at char {exc.pos}); expected a JSON object string") from None
        if not isinstance(meta, dict):
            raise InputError(f"meta: JSON {type(meta).__name__} is not allowed; expected a JSON object")
    return Field(x=np.asarray(arrays["x"], float), y=np.asarray(arrays["y"], float), w=w,
                 periodic=periodic, eps_p=eps_p, von_mises=vm, meta=meta)


def write_field(path: str | Path, x, y, w, periodic: bool, eps_p: float, von_mises=None,
                meta: dict | None = None) -> Path:
    """Write a field npz following the contract: compressed, atomically (a temporary file renamed
    into place).  ``meta`` is stored as a strict JSON string (:func:`wrinkletk.fileio.dumps`)."""
    arrays = dict(x=np.asarray(x, float), y=np.asarray(y, float), w=np.asarray(w, float),
                  periodic=np.bool_(periodic), eps_p=np.float64(eps_p), meta=np.str_(dumps(meta or {})))
    if von_mises is not None:
        arrays["von_mises"] = np.asarray(von_mises, float)
    atomic_write(Path(path), lambda fh: np.savez_compressed(fh, **arrays))
    return Path(path)


save_field = write_field  # the name the analysis package has always exported


def read_field(path: str | Path) -> dict:
    """:func:`load_field` as a dict: x, y, w, periodic, eps_p, meta and von_mises if present."""
    f = load_field(path)
    d = {"x": f.x, "y": f.y, "w": f.w, "periodic": f.periodic, "eps_p": f.eps_p, "meta": f.meta}
    if f.von_mises is not None:
        d["von_mises"] = f.von_mises
    return d
