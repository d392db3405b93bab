"""Strict JSON and atomic file writes shared by every writer of the library.

- :func:`dumps`: JSON with non-finite floats as the strings "nan", "inf", "-inf" (strict JSON,
  ``allow_nan=False``), numpy scalars and arrays as numbers and lists.
- :func:`nan_to_null`: NaN floats (a value that is not defined for the state, e.g. the residual of a
  relaxation that ended flat, the wavelength of a flat field) become None, i.e. JSON null / an empty
  CSV cell (docs/architecture.md, "File contracts"); infinities stay (they are values, e.g. an
  infinite substrate depth).
- :func:`atomic_write`: write to a temporary file in the target folder (mode 0666 less the
  user's umask, as ``open`` would make it), fsync, ``os.replace``;
  a crash never leaves a half-written file (docs/architecture.md, "File contracts").
"""

from __future__ import annotations

import json
import math
import os
import tempfile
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


def nan_to_null(obj: Any) -> Any:
    """``obj`` with every NaN float (Python or numpy scalar) replaced by None, dicts and lists copied."""
    if isinstance(obj, (float, np.floating)) and math.isnan(obj):
        return None
    if isinstance(obj, dict):
        return {k: nan_to_null(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [nan_to_null(v) for v in obj]
    return obj


def dumps(obj: Any) -> str:
    return json.dumps(_json_safe(obj), indent=2, allow_nan=False)


def file_mode() -> int:
    """0666 less the process umask: the mode ``open`` gives a new file (Linux: read from
    /proc/self/status; elsewhere by setting and restoring the umask)."""
    try:
        with open("/proc/self/status") as fh:
            mask = next(int(line.split()[1], 8) for line in fh if line.startswith("Umask:"))
    except (OSError, StopIteration, ValueError, IndexError):
        mask = os.umask(0o022)
        os.umask(mask)
    return 0o666 & ~mask


def atomic_write(path: Path, write) -> None:
    """Call ``write(fh)`` on a temporary file beside ``path``, fsync, rename; remove it on failure."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix="." + path.name + ".", suffix=".tmp")
    try:
        os.fchmod(fd, file_mode())  # mkstemp creates 0600: the mode of a file made by open()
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


def write_json(path: str | Path, obj: Any) -> Path:
    """``dumps(obj)`` and a newline, written atomically."""
    atomic_write(Path(path), lambda fh: fh.write((dumps(obj) + "\n").encode()))
    return Path(path)
