"""Parameter sweeps: a scene over the product grid of key values, one model run per point.

The library half of ``wrinkletk sweep`` (the CLI only parses, calls :func:`run_sweep`, reports).
Kept free of argv and printing so that another scheduler can reuse it: :func:`run_sweep` takes any
``concurrent.futures``-style executor (``submit`` returning futures); the default is a spawn
``ProcessPoolExecutor``.  A Dask ``distributed.Client(...).get_executor()`` is such an executor.

Failure handling: a point that raises does not stop the sweep.  :func:`run_point` catches the
exception in the worker and returns ``status = "error: <Type>: <message>"`` (one line); a worker
that dies (the future itself raises, e.g. a broken pool) is recorded the same way.  Every row has a
``status`` column ("ok" or the one-line error), and the values of a failed point are left empty.

>>> from wrinkletk.scene import Scene
>>> pts = expand(Scene.default(), [("material.mu_ratio", [10.0, 100.0])])
>>> [p.values for p in pts]
[{'material.mu_ratio': 10.0}, {'material.mu_ratio': 100.0}]
"""

from __future__ import annotations

import csv
import itertools
import json
import multiprocessing
import os
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

ROW_KEYS = ["eps_p", "stretch_y", "energy", "amplitude_rms", "amplitude_ptp", "wavelength", "pattern",
            "defects", "psi6", "stop", "steps"]


@dataclass
class Point:
    """One sweep point: the varied values (key -> value) and its fully resolved scene."""

    values: dict
    scene: object  # wrinkletk.scene.Scene


def format_override(name: str, v) -> str:
    """``--set``-style text of one value (TOML)."""
    if isinstance(v, str):
        return f"{name}='{v}'"
    if isinstance(v, bool):
        return f"{name}={'true' if v else 'false'}"
    if isinstance(v, list):
        return f"{name}=[{', '.join(repr(float(x)) for x in v)}]"
    return f"{name}={v!r}"


def expand(base, vary: list[tuple[str, list]]) -> list[Point]:
    """The product grid of ``vary`` [(key, values), ...] over ``base``; every scene validated first."""
    points = []
    for combo in itertools.product(*[vals for _, vals in vary]):
        overrides = [format_override(name, v) for (name, _), v in zip(vary, combo)]
        points.append(Point(dict(zip([n for n, _ in vary], combo)), base.with_overrides(overrides)))
    return points


def one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"error: {type(exc).__name__}" + (f": {text}" if text else "")


def run_point(scene_dict: dict, out: str | None, model: str = "reduced") -> dict:
    """Run one point (in a worker).  Never raises: returns {"status", "summary"}."""
    try:
        from .scene import Scene

        scene = Scene.from_dict(scene_dict)
        if model != "reduced":
            raise ValueError(f"model {model!r} cannot be swept yet")
        from .reduced.model import run_scene

        _, summary = run_scene(scene, out)
        return {"status": "ok", "summary": summary}
    except Exception as exc:  # noqa: BLE001 - the point fails, the sweep goes on
        return {"status": one_line(exc), "summary": None}


def row_of(point: Point, res: dict, name: str) -> dict:
    row = {k: (json.dumps(v) if isinstance(v, list) else v) for k, v in point.values.items()}
    summary = res.get("summary")
    s = summary["snapshots"][-1] if summary and summary.get("snapshots") else {}
    row.update({k: s.get(k) for k in ROW_KEYS})
    row["runtime_s"] = summary["runtime_s"] if summary else None
    row["point"] = name
    row["status"] = res["status"]
    return row


def run_sweep(points: list[Point], out: str | Path, workers: int = 0, model: str = "reduced",
              executor: Executor | None = None, progress: Callable[[int, dict], None] | None = None) -> list[dict]:
    """Run every point (outputs in out/point_NNN/); returns the rows in point order.

    ``progress(i, row)`` is called as each point finishes (in completion order).  ``executor``: any
    concurrent.futures-style executor; default a spawn process pool of ``workers`` (0: cores).
    """
    out = Path(out)
    names = [f"point_{i:03d}" for i in range(len(points))]
    rows: list[dict | None] = [None] * len(points)
    own = executor is None
    if own:
        n = max(1, min(workers or os.cpu_count() or 1, len(points)))
        # spawn, not fork: the parent may hold FFTW/Numba thread pools, which fork does not copy safely
        executor = ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"))
    try:
        jobs = {executor.submit(run_point, p.scene.to_dict(), str(out / nm), model): i
                for i, (p, nm) in enumerate(zip(points, names))}
        for fut in as_completed(jobs):
            i = jobs[fut]
            try:
                res = fut.result()
            except Exception as exc:  # noqa: BLE001 - the worker itself died
                res = {"status": one_line(exc), "summary": None}
            rows[i] = row_of(points[i], res, names[i])
            if progress is not None:
                progress(i, rows[i])
    finally:
        if own:
            executor.shutdown(wait=True, cancel_futures=True)
    return rows


def write_csv(rows: list[dict], path: str | Path) -> Path:
    path = Path(path)
    fields: list[str] = []
    for r in rows:
        fields += [k for k in r if k not in fields]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    return path


def onset_curve(points: Iterable[Point]) -> dict:
    """The exact onset eps_c(mu_ratio) over the swept ratios, if the other material keys are fixed."""
    import numpy as np

    from . import theory

    scenes = [p.scene for p in points]
    fixed = {(sc.material.K_over_mu, sc.material.energy_per, sc.geometry.depth) for sc in scenes}
    ratios = sorted({sc.material.mu_ratio for sc in scenes})
    if len(fixed) != 1 or len(ratios) < 2:
        return {}
    kom, conv, depth = fixed.pop()
    xs = np.geomspace(ratios[0], ratios[-1], 24)
    return {"exact onset eps_c": (xs, [theory.onset(r, kom, depth, conv).eps_c for r in xs])}


def phase_rows(points: list[Point], rows: list[dict]) -> list[dict]:
    """(mu_ratio, eps_p, pattern) of the points that ran (failed points left out)."""
    prow = []
    for p, r in zip(points, rows):
        if r["status"] != "ok":
            continue
        pat = r["pattern"]
        if pat is None:  # no analysis installed: flat vs wrinkled only
            pat = "flat" if (r["amplitude_rms"] or 0.0) < 1e-3 else "unclassified"
        prow.append({"mu_ratio": p.scene.material.mu_ratio, "eps_p": r["eps_p"], "pattern": pat})
    return prow


def phase_diagram(points: list[Point], rows: list[dict], path: str | Path) -> Path | None:
    """mu_ratio x eps_p coloured by pattern (with the exact onset curve), if either varies."""
    prow = phase_rows(points, rows)
    if len({p["mu_ratio"] for p in prow}) > 1 or len({p["eps_p"] for p in prow}) > 1:
        from .plotting import phase_diagram as _pd

        return Path(_pd(prow, path, title="reduced model sweep", curves=onset_curve(points)))
    return None
