"""Parameter sweeps: a scene over the product grid of key values, one model run per point.

The library half of ``wrinkletk sweep`` (the CLI only parses, calls :func:`run_sweep`, reports).
Kept free of argv and printing.  :func:`run_sweep` takes any ``concurrent.futures``-style executor
(``submit`` returning futures); the default is a spawn ``ProcessPoolExecutor`` of its own;
:func:`dask_executor` gives a ``dask.distributed`` one (an existing scheduler's address, or
``"local"`` for a LocalCluster of worker processes started here).  Dask is optional: only
:func:`dask_executor` imports it.

Models: ``"reduced"`` (:func:`wrinkletk.reduced.model.run_scene`) or ``"fe"``
(:class:`wrinkletk.fe.model.FEModel`, memory checked first); the CSV columns are the same
(:data:`ROW_KEYS` of the last snapshot; FE has no ``stop``/``steps``: left empty).

Failure handling (nothing is lost, nothing is retried blindly):

- a point that raises does not stop the sweep: :func:`run_point` catches the exception in the
  worker and returns ``status = "error: <Type>: <message>"`` (one line).  An ``InputError`` is final
  (the scene is wrong, a rerun cannot help); any other error is retried up to ``retries`` times.
- a worker that dies mid-point (segfault, OOM kill, ``os._exit``): on a Dask cluster the futures
  of the tasks it held raise ``KilledWorker``; the point that had started (its start marker
  ``point_NNN/.started-<token>``, written by the worker when it begins, exists) is charged one
  attempt, the others are resubmitted free.  The own process pool breaks as a whole
  (``BrokenProcessPool`` on every queued future); it is rebuilt and the points are sorted by
  their start markers:
  queued points are resubmitted free; if one point was running it is charged; if several were,
  each is rerun alone ("quarantine") so that the one that kills its worker is identified and only
  it is charged.  After ``retries`` charged failures the row keeps the last error.
- journal: ``out/sweep.json`` (the points and model, written atomically before anything runs),
  ``out/journal.jsonl`` (one JSON line per finished point, appended and fsync'ed as it finishes)
  and ``out/sweep.csv`` (rewritten atomically as points finish, unfinished points with
  status ``pending``).  ``resume=True`` reads the journal of a killed sweep of the same points and
  runs only the points without an ``ok`` row.  A point whose folder already holds a finished
  ``summary.json`` of the same scene (killed between the run and the journal line) is taken from it;
  an FE point with a ``checkpoint.npz`` continues from it (:meth:`FEModel.run` ``resume``).

>>> from wrinkletk.scene import Scene
>>> pts = expand(Scene.default(), [("material.mu_ratio", [10.0, 100.0])])
>>> [p.values for p in pts]
[{'material.mu_ratio': 10.0}, {'material.mu_ratio': 100.0}]
"""

from __future__ import annotations

import contextlib
import csv
import io
import itertools
import json
import multiprocessing
import os
import time
import uuid
from collections import deque
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

ROW_KEYS = ["eps_p", "stretch_y", "energy", "amplitude_rms", "amplitude_ptp", "wavelength", "pattern",
            "defects", "psi6", "stop", "steps"]
MODELS = ("reduced", "fe")
DEFINITION = "sweep.json"
JOURNAL = "journal.jsonl"
CSV_NAME = "sweep.csv"
FREE_RESUBMITS = 3  # a point lost by a dead worker before it started is resubmitted free this often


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
    """The product grid of ``vary`` [(key, values), ...] over ``base``; every scene validated first.
    A key given twice is an InputError (its second list would silently replace the first)."""
    names = [n for n, _ in vary]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        from .errors import InputError

        raise InputError(f"sweep keys given twice: {', '.join(twice)}; give each key once with all its values")
    points = []
    for combo in itertools.product(*[vals for _, vals in vary]):
        overrides = [format_override(name, v) for (name, _), v in zip(vary, combo)]
        points.append(Point(dict(zip([n for n, _ in vary], combo)), base.with_overrides(overrides)))
    return points


def point_names(n: int) -> list[str]:
    return [f"point_{i:03d}" for i in range(n)]


def one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"error: {type(exc).__name__}" + (f": {text}" if text else "")


def _plain(obj):
    """JSON round trip (inf -> "inf"), the form in which scenes are stored and compared."""
    from .results import dumps

    return json.loads(dumps(obj))


def _finished_summary(folder: Path, scene_dict: dict) -> dict | None:
    """summary.json of a finished run of this scene in ``folder`` (written last, atomically), else None."""
    p = folder / "summary.json"
    try:
        s = json.loads(p.read_text())
    except (OSError, ValueError):
        return None
    if s.get("scene") != _plain(scene_dict) or not s.get("snapshots"):
        return None
    return s


def _run_fe(scene, folder: Path | None) -> dict:
    import tempfile

    from .fe.model import FEModel

    model = FEModel(scene, progress=lambda msg: None)
    model.check_memory()
    if folder is None:
        with tempfile.TemporaryDirectory() as d:
            return model.run(Path(d))
    folder.mkdir(parents=True, exist_ok=True)
    resume = (folder / "checkpoint.npz").is_file()
    return model.run(folder, resume=resume)


def run_model(scene, folder: Path | None, model: str = "reduced") -> dict:
    """The default point runner: run ``model`` on ``scene`` (outputs in ``folder``, None: nothing
    written); returns the run's summary dict.  Raises what the model raises."""
    if model == "fe":
        return _run_fe(scene, folder)
    from .reduced.model import run_scene

    _, summary = run_scene(scene, None if folder is None else str(folder))
    return summary


def run_point(scene_dict: dict, out: str | None, model: str = "reduced", token: str | None = None,
              runner: Callable | None = None) -> dict:
    """Run one point (in a worker).  Never raises: returns {"status", "summary", "retry"}.

    ``token`` (one per submission) names the start marker ``out/.started-<token>``, present only while
    the point runs; it tells the parent which points were running when their worker died.  ``retry`` is
    False for an InputError (a wrong scene fails again).  ``runner(scene, folder, model) -> summary``
    runs the model once the marker is written and no finished summary of the same scene is in the
    folder (default :func:`run_model`; see ``point_runner`` of :func:`run_sweep`).
    """
    folder = Path(out) if out is not None else None
    started = folder / f".started-{token}" if (folder is not None and token) else None
    try:
        if folder is not None:
            folder.mkdir(parents=True, exist_ok=True)
            if started is not None:
                started.touch()
        if model not in MODELS:
            raise ValueError(f"model {model!r}: allowed {', '.join(MODELS)}")
        from .scene import Scene

        scene = Scene.from_dict(scene_dict)
        done = _finished_summary(folder, scene_dict) if folder is not None else None
        if done is not None:
            return {"status": "ok", "summary": done, "retry": False}
        summary = (runner or run_model)(scene, folder, model)
        return {"status": "ok", "summary": summary, "retry": False}
    except Exception as exc:  # noqa: BLE001 - the point fails, the sweep goes on
        from .errors import InputError

        return {"status": one_line(exc), "summary": None, "retry": not isinstance(exc, InputError)}
    finally:  # the marker outlives only a run whose worker died (a result lost later is not charged)
        if started is not None:
            with contextlib.suppress(OSError):
                started.unlink()


def row_of(point: Point, res: dict, name: str) -> dict:
    row = {k: (json.dumps(v) if isinstance(v, list) else v) for k, v in point.values.items()}
    summary = res.get("summary")
    s = summary["snapshots"][-1] if summary and summary.get("snapshots") else {}
    row.update({k: s.get(k) for k in ROW_KEYS})
    # reduced model with the coarse-to-fine start: "steps" counts the model grid only
    row["coarse_steps"] = (s.get("coarse") or {}).get("steps") if s else None
    row["runtime_s"] = summary["runtime_s"] if summary else None
    row["point"] = name
    row["status"] = res["status"]
    row["attempts"] = res.get("attempts", 1)
    return row


def pending_row(point: Point, name: str) -> dict:
    return dict(row_of(point, {"status": "pending", "summary": None, "attempts": 0}, name))


# ---------------------------------------------------------------------------- journal
def definition(points: list[Point], model: str) -> dict:
    """What identifies a sweep (for --resume): the model and every point's values and scene."""
    return _plain({"model": model, "points": [{"point": nm, "values": p.values, "scene": p.scene.to_dict()}
                                              for nm, p in zip(point_names(len(points)), points)]})


def check_resume(out: Path, points: list[Point], model: str) -> None:
    """InputError unless ``out`` holds a sweep (out/sweep.json) of exactly these points and model."""
    from .errors import InputError

    dpath = Path(out) / DEFINITION
    try:
        have = json.loads(dpath.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"--resume: no readable {DEFINITION} in '{out}' ({type(exc).__name__}); "
                         "it is not a sweep folder") from None
    want = definition(points, model)
    if have != want:
        why = "model" if have.get("model") != want["model"] else "points (--vary values or scene keys)"
        raise InputError(f"--resume: the {why} differ from the sweep in '{out}'; give the same scene, "
                         "--set, --vary and --model")


def start_journal(out: Path, points: list[Point], model: str, resume: bool) -> dict[str, dict]:
    """Write out/sweep.json (new sweep) or check it and read the finished ``ok`` rows (resume)."""
    from .errors import InputError
    from .results import atomic_write, dumps

    if resume:
        check_resume(out, points, model)
        return {nm: r for nm, r in read_journal(out).items() if r.get("status") == "ok"}
    dpath = out / DEFINITION
    if dpath.exists():
        raise InputError(f"out = '{out}': holds a sweep already ({DEFINITION}); use a new folder or resume")
    out.mkdir(parents=True, exist_ok=True)
    want = definition(points, model)
    atomic_write(dpath, lambda fh: fh.write((dumps(want) + "\n").encode()))
    return {}


def read_journal(out: Path) -> dict[str, dict]:
    """point name -> its last journal row; a torn last line (killed mid-write) is ignored."""
    rows: dict[str, dict] = {}
    try:
        text = (out / JOURNAL).read_text()
    except FileNotFoundError:
        return rows
    for line in text.splitlines():
        try:
            d = json.loads(line)
        except ValueError:
            continue
        if isinstance(d, dict) and "point" in d:
            rows[d["point"]] = d
    return rows


def append_journal(out: Path, row: dict) -> None:
    """One line per finished point, flushed and fsync'ed before the sweep goes on (after a torn last
    line of a killed sweep, a newline first, so that the new line stays whole)."""
    from .results import dumps

    line = json.dumps(json.loads(dumps(row))) + "\n"
    path = out / JOURNAL
    with contextlib.suppress(FileNotFoundError), open(path, "rb") as fh:
        if fh.seek(0, 2) and (fh.seek(-1, 2), fh.read(1))[1] != b"\n":
            line = "\n" + line
    with open(path, "a") as fh:
        fh.write(line)
        fh.flush()
        os.fsync(fh.fileno())


# ---------------------------------------------------------------------------- scheduling
def _charge_or_quarantine(broken: list[tuple[int, str]], started: Callable[[int, str], bool]):
    """Sort the points of a broken pool: (resubmit free, charge, quarantine) lists of indices."""
    running = [i for i, tok in broken if started(i, tok)]
    queued = [i for i, tok in broken if not started(i, tok)]
    if len(running) == 1:
        return queued, running, []
    return queued, [], running


def run_sweep(points: list[Point], out: str | Path, workers: int = 0, model: str = "reduced",
              executor: Executor | None = None, progress: Callable[[int, dict], None] | None = None,
              retries: int = 1, resume: bool = False, notify: Callable[[str], None] | None = None,
              csv_every_s: float = 1.0, point_runner: Callable | None = None) -> list[dict]:
    """Run every point (outputs in out/point_NNN/); returns the rows in point order.

    ``progress(i, row)`` is called as each point finishes (in completion order; not for points
    taken from the journal on resume).  ``notify(text)``: one line on each retry / worker death.
    ``executor``: any concurrent.futures-style executor (e.g. :func:`dask_executor`); default a spawn
    process pool of ``workers`` (0: cores), rebuilt if a worker dies.  ``retries``: charged failures
    allowed per point before its error is final (InputError: never retried).  Column ``attempts``:
    runs started (a run lost in an ambiguous pool break counts, without a charge).
    ``point_runner(scene, folder, model) -> summary``: what a worker runs for one point once its
    start marker is written (default :func:`run_model`); it must be picklable (a module-level
    function, or an instance of a module-level class) to reach process and Dask workers, and may
    add per-point work around :func:`run_model` (logging, limits, fault injection in tests).
    """
    from .errors import InputError

    if model not in MODELS:
        raise InputError(f"model = {model!r}: allowed {', '.join(MODELS)}")
    if retries < 0:
        raise InputError(f"retries = {retries}: must be >= 0")
    run = _SweepRun(points, Path(out).resolve(), model, retries, progress, notify, csv_every_s, point_runner)
    run.start(resume)
    own = executor is None
    if own:
        n_workers = max(1, min(workers or os.cpu_count() or 1, max(1, len(run.todo))))
        run.executor = _spawn_pool(n_workers) if run.todo else None
    else:
        run.executor = executor
    try:
        run.loop(pool_workers=n_workers if own else 0)
    finally:
        if own and run.executor is not None:
            run.executor.shutdown(wait=True, cancel_futures=True)
    run.save_csv(force=True)
    return run.rows


def _spawn_pool(n_workers: int) -> ProcessPoolExecutor:
    # spawn, not fork: the parent may hold FFTW/Numba thread pools, which fork does not copy safely
    return ProcessPoolExecutor(max_workers=n_workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_exit_with_parent, initargs=(os.getpid(),))


def _exit_with_parent(parent: int, every_s: float = 0.5) -> None:
    """Worker initializer: a daemon thread ends the worker (``os._exit``) as soon as the sweep process
    that started it is gone (killed: its pool can no longer collect the worker), so that no worker
    outlives a killed sweep mid-point."""
    import threading

    def watch():
        while os.getppid() == parent:
            time.sleep(every_s)
        os._exit(1)

    threading.Thread(target=watch, name="wrinkletk-parent-watch", daemon=True).start()


def _remove_stale_temporaries(out: Path) -> None:
    """The temporary files of atomic writes (``.NAME.*.tmp``) that a killed sweep left in ``out``."""
    for name in (CSV_NAME, DEFINITION):
        for t in out.glob(f".{name}.*.tmp"):
            with contextlib.suppress(OSError):
                t.unlink()


class _SweepRun:
    """The state of one :func:`run_sweep` call: rows, the queue, attempt counts, pending futures.

    ``todo``: points to submit; ``quarantine``: points to rerun one at a time with nothing else
    running (own pool only: after a pool break with several points running); ``failures``: charged
    failed attempts; ``free``: free resubmissions after a foreign worker's death; ``runs``: runs started.
    """

    def __init__(self, points, out: Path, model, retries, progress, notify, csv_every_s, point_runner):
        self.points, self.out, self.model, self.retries = points, out, model, retries
        self.progress, self.say = progress, notify or (lambda text: None)
        self.csv_every_s, self.point_runner = csv_every_s, point_runner
        self.names = point_names(len(points))
        n = len(points)
        self.failures, self.free, self.runs = [0] * n, [0] * n, [0] * n
        self.quarantine: deque = deque()
        self.pending: dict = {}
        self.executor = None
        self.own = False
        self._last_csv = 0.0

    def start(self, resume: bool) -> None:
        done = start_journal(self.out, self.points, self.model, resume)
        _remove_stale_temporaries(self.out)
        self.rows = [dict(done[nm]) if nm in done else pending_row(p, nm) for p, nm in zip(self.points, self.names)]
        self.todo = deque(i for i, nm in enumerate(self.names) if nm not in done)

    # ------------------------------------------------------------------ bookkeeping
    def marker(self, i: int, tok: str) -> Path:
        return self.out / self.names[i] / f".started-{tok}"

    def save_csv(self, force: bool = False) -> None:
        now = time.monotonic()
        if force or now - self._last_csv >= self.csv_every_s:
            write_csv(self.rows, self.out / CSV_NAME)
            self._last_csv = now

    def record(self, i: int, res: dict, attempts: int) -> None:
        """A point's final row: journal line (fsync'ed), CSV, progress."""
        self.rows[i] = row_of(self.points[i], dict(res, attempts=attempts), self.names[i])
        append_journal(self.out, self.rows[i])
        for m in (self.out / self.names[i]).glob(".started-*"):
            with contextlib.suppress(OSError):
                m.unlink()
        self.save_csv()
        if self.progress is not None:
            self.progress(i, self.rows[i])

    def finish(self, i: int, res: dict) -> None:
        self.runs[i] += 1
        if res["status"] == "ok":
            self.record(i, res, self.runs[i])
            return
        self.failures[i] += 1  # a charged failed attempt: resubmit if allowed, else final
        if res.get("retry", True) and self.failures[i] <= self.retries:
            self.say(f"{self.names[i]} {self.points[i].values}: {res['status']}; retry {self.failures[i]} of "
                     f"{self.retries}")
            # after a death in the own pool: rerun alone, so that a second death is surely its own
            (self.quarantine if res.get("died") and self.own else self.todo).append(i)
        else:
            self.record(i, res, self.runs[i])

    def lost(self, i: int, tok: str, exc: BaseException) -> None:
        """A foreign executor's worker died holding point i: charged if the point had started (its
        marker exists), else resubmitted free (at most FREE_RESUBMITS times: a cluster without a shared
        folder shows no markers)."""
        if self.marker(i, tok).exists() or self.free[i] >= FREE_RESUBMITS:
            self.finish(i, _died(exc))
        else:
            self.free[i] += 1
            self.todo.append(i)

    # ------------------------------------------------------------------ scheduling
    def submit(self, i: int) -> None:
        tok = uuid.uuid4().hex[:12]
        args = (self.points[i].scene.to_dict(), str(self.out / self.names[i]), self.model, tok)
        if self.point_runner is not None:
            args += (self.point_runner,)
        fut = self.executor.submit(run_point, *args)
        self.pending[fut] = (i, tok)

    def loop(self, pool_workers: int) -> None:
        """Submit, wait, sort the results until every point has its final row (``pool_workers`` > 0:
        the executor is the own process pool of that size, rebuilt when it breaks)."""
        self.own = pool_workers > 0
        self.save_csv(force=True)
        while self.todo or self.pending or self.quarantine:
            if self.quarantine:
                if not self.pending:
                    self.submit(self.quarantine.popleft())  # alone: a death is its own
            else:
                while self.todo:
                    self.submit(self.todo.popleft())
            if not self.pending:
                continue
            ready, _ = wait(list(self.pending), return_when=FIRST_COMPLETED)
            broken = self.collect(ready)
            if broken:
                self.rebuild_pool(broken, pool_workers)

    def collect(self, futures) -> list[tuple[int, str, BaseException]]:
        """Take the results of finished futures; returns the points lost in a break of the own pool."""
        broken = []
        for fut in futures:
            i, tok = self.pending.pop(fut)
            try:
                res = fut.result()
            except BrokenProcessPool as exc:
                if self.own:  # rebuilt by the caller; others (a caller's pool) are charged as any dead worker
                    broken.append((i, tok, exc))
                else:
                    self.lost(i, tok, exc)
                continue
            except Exception as exc:  # noqa: BLE001 - the worker died (e.g. dask KilledWorker)
                self.lost(i, tok, exc)
                continue
            self.finish(i, res)
        return broken

    def rebuild_pool(self, broken: list, pool_workers: int) -> None:
        """The own pool is gone: every other pending future fails the same way.  New pool; the lost
        points are resubmitted free (queued), charged (the one that was running) or quarantined."""
        wait(list(self.pending))
        for fut in list(self.pending):
            i, tok = self.pending.pop(fut)
            try:
                res = fut.result()
            except Exception as exc:  # noqa: BLE001
                broken.append((i, tok, exc))
                continue
            self.finish(i, res)
        self.executor.shutdown(wait=True, cancel_futures=True)
        self.executor = _spawn_pool(pool_workers)
        exc_of = {i: e for i, _, e in broken}
        queued, charge, suspects = _charge_or_quarantine([(i, t) for i, t, _ in broken],
                                                         lambda i, t: self.marker(i, t).exists())
        for i in suspects:
            self.runs[i] += 1  # it ran, and is rerun alone without a charge
        self.todo.extendleft(reversed(queued))
        for i in charge:
            self.finish(i, _died(exc_of[i]))
        if suspects:
            self.say(f"a worker died running {', '.join(self.names[i] for i in suspects)}: each rerun alone")
            self.quarantine.extend(suspects)


def _died(exc: BaseException) -> dict:
    why = one_line(exc)[7:]
    why = why if len(why) <= 160 else why[:157] + "..."
    return {"status": f"error: worker died ({why})", "summary": None, "retry": True, "died": True}


@contextlib.contextmanager
def dask_executor(address: str, workers: int = 0, timeout: float = 20.0):
    """A concurrent.futures executor on a dask.distributed cluster (needs ``dask[distributed]``).

    ``address``: a scheduler address (``tcp://host:8786``) or ``"local"``: a LocalCluster of
    ``workers`` single-threaded worker processes (0: cores) started here and closed on exit.  For
    the local cluster the scheduler's own retry on worker death is switched off
    (``allowed-failures = 0``): every task the dead worker held fails with ``KilledWorker`` at once
    and :func:`run_sweep` sorts them by their start markers (the running point is charged one of its
    ``retries``, the queued ones go back free); a remote scheduler applies its own
    ``allowed-failures`` first.
    Futures are ``pure=False`` (a resubmitted point is a new task, not the cached failure).
    ``timeout``: seconds to wait for a remote scheduler before an InputError.
    """
    from .errors import InputError

    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError:
        raise InputError(f"--scheduler {address!r}: dask.distributed is not installed "
                         "(pip install 'dask[distributed]')") from None
    with contextlib.ExitStack() as stack:
        if address == "local":
            stack.enter_context(dask.config.set({"distributed.scheduler.allowed-failures": 0}))
            cluster = stack.enter_context(LocalCluster(n_workers=max(1, workers or os.cpu_count() or 1),
                                                       threads_per_worker=1, processes=True,
                                                       dashboard_address=":0"))  # any free port
            client = stack.enter_context(Client(cluster))
        else:
            try:
                client = stack.enter_context(Client(address, timeout=f"{timeout}s"))
            except (OSError, TimeoutError, ValueError) as exc:
                raise InputError(f"--scheduler {address!r}: cannot connect ({type(exc).__name__}: "
                                 f"{' '.join(str(exc).split())}); give tcp://HOST:PORT of a running "
                                 "dask scheduler, or 'local'") from None
        yield client.get_executor(pure=False)


def write_csv(rows: list[dict], path: str | Path) -> Path:
    """The rows as CSV (union of their keys, first-seen order), written atomically."""
    from .results import atomic_write

    path = Path(path)
    fields: list[str] = []
    for r in rows:
        fields += [k for k in r if k not in fields]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields)
    w.writeheader()
    w.writerows(rows)
    atomic_write(path, lambda fh: fh.write(buf.getvalue().encode()))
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


def phase_diagram(points: list[Point], rows: list[dict], path: str | Path, model: str = "reduced") -> Path | None:
    """mu_ratio x eps_p coloured by pattern (with the exact onset curve), if either varies."""
    prow = phase_rows(points, rows)
    if len({p["mu_ratio"] for p in prow}) > 1 or len({p["eps_p"] for p in prow}) > 1:
        from .plotting import phase_diagram as _pd

        return Path(_pd(prow, path, title=f"{model} model sweep", curves=onset_curve(points)))
    return None
