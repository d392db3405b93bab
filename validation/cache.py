"""Where the validation scripts keep what they reuse between runs (FE equilibria, FE onset rows).

The caches are not part of any report and git does not see them: they live under
``validation/.cache/`` (ignored by git; ``WRINKLETK_VALIDATION_CACHE`` moves them), one folder
per script (``cross/``, ``paper/``, ``pareto/``, ``stress/``), and every script rebuilds an entry
that is missing or made for other inputs.  Deleting the folder costs one slow run, nothing else.
The CSV row caches start, when missing, from the committed reference report's CSV of the same rows
(:func:`seed`); the FE equilibria (fields, checkpoints) are not committed and are rebuilt.

Key rule: an entry stores the inputs that define its run (the scene as a dict, plus the
settle rule of the FE relaxation, or the parameters of a row) and is reused when those inputs
equal the requested ones, floats compared to a relative ``RTOL`` = 1e-6 (:func:`same_inputs`):
the boxes' sizes are derived from the computed theory wavelength, whose last digits depend on
the machine and the scipy version (a fresh clone differed in the 8th digit), far below anything
the reports print.  Everything else (strings, ints, booleans, list lengths, dict keys) must be
equal.  See validation/README.md, "Caches".
"""

from __future__ import annotations

import json
import math
import os
import shutil
from pathlib import Path

HERE = Path(__file__).resolve().parent
RTOL = 1e-6  # relative tolerance on the floats of a cache key


def root() -> Path:
    """The cache root: $WRINKLETK_VALIDATION_CACHE, else validation/.cache."""
    env = os.environ.get("WRINKLETK_VALIDATION_CACHE")
    return Path(env) if env else HERE / ".cache"


def folder(*parts: str) -> Path:
    """A folder under the cache root (not created: the writer creates it)."""
    return root().joinpath(*parts)


def canonical(obj):
    """``obj`` as JSON would give it back (tuples -> lists, numpy scalars -> floats): the form keys
    are stored and compared in."""
    return json.loads(json.dumps(obj, default=float))


# keys whose default changed after they were added to the schema: a stored scene without the key ran
# with this value, not with today's default
CHANGED_DEFAULTS = {("fe", "modified_newton"): False, ("reduced", "scheme"): "semi_implicit",
                    ("fe", "well_posed"): False}


def scene_key(scene_dict, model: str | None = None) -> dict | None:
    """A scene dict stored with a cache entry, completed with today's defaults for the keys added to
    the schema since it was written (as a resumed FE checkpoint is; a key of CHANGED_DEFAULTS with the
    value it had then), in canonical form; with ``model``, only the sections that model reads
    (wrinkletk.scene.model_inputs: an FE entry outlives a change of a reduced-model key); None if it
    is no longer a valid scene (the entry is then rebuilt)."""
    from wrinkletk.errors import InputError
    from wrinkletk.scene import Scene

    try:
        d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in scene_dict.items()}
        for (section, key), value in CHANGED_DEFAULTS.items():
            if isinstance(d.get(section), dict):
                d[section].setdefault(key, value)
        sc = Scene.from_dict(d, source="cache entry")
        return canonical(sc.inputs(model) if model else sc.to_dict())
    except (InputError, TypeError, AttributeError):
        return None


def same_inputs(a, b, rtol: float = RTOL) -> bool:
    """True when two canonical key objects are equal, floats within ``rtol`` (relative)."""
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        if isinstance(a, int) and isinstance(b, int):
            return a == b
        if not (math.isfinite(a) and math.isfinite(b)):
            return a == b or (math.isnan(a) and math.isnan(b))
        return abs(a - b) <= rtol * max(abs(a), abs(b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_inputs(a[k], b[k], rtol) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same_inputs(x, y, rtol) for x, y in zip(a, b))
    return a == b


def seed(entry: Path, reference: Path) -> Path:
    """``entry`` (a cached CSV of rows keyed inside the file); when it is missing, first a copy of the
    committed reference report's CSV of the same rows (``reference``, if there is one), so that a fresh
    clone starts from the rows the reference report shows instead of recomputing them.  The script still
    computes every row it needs and does not find there."""
    if not entry.is_file() and reference.is_file():
        entry.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(reference, entry)
    return entry
