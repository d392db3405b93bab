"""Run a design map: the starting grid, the choice of the sequential stretch, bisection rounds.

Every round is one sweep of :func:`wrinkletk.sweep.run_sweep` in ``out/round_NN/`` (process pool
or any executor, e.g. Dask; journal and resume as there): round 0 is the starting grid of every
line (material x protocol x candidate stretch) and seed, each later round the midpoints of the
brackets still wider than the tolerance (:mod:`.bisect`).  Identical scenes within a round (a
sequential point at or below onset is the one-step point) run once.  The rounds are a
deterministic function of the results, so an interrupted map resumed in the same folder replays
them: finished rounds and points come from their journals, only what is missing runs.
``out/design.json`` (the request and the base scene) is written before anything runs and checked
on resume.  docs/design.md describes the outputs.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..errors import InputError
from . import bisect
from .request import Request, check_request, point_scene, stretch_limit
from .targets import get_target

DEFINITION = "design.json"


@dataclass
class Line:
    """One material and protocol (with its stretch fraction): verdicts and seed rows per x."""

    mu: float
    protocol: str
    fraction: float | None = None
    known: dict = field(default_factory=dict)  # x -> in the window (more than half the seeds hit)
    seeds: dict = field(default_factory=dict)  # x -> [seed row, ...]


def _plain(obj):
    from ..fileio import dumps

    return json.loads(dumps(obj))


def seed_metrics(row: dict, folder: Path) -> dict:
    """The descriptors of one finished seed: the sweep row's plus the Voronoi cell count (cells of 4-8
    sides, from the point's summary.json) and the defects per 100 cells."""
    m = {k: row.get(k) for k in ("pattern", "psi6", "defects", "amplitude_rms", "wavelength")}
    counts = None
    try:
        counts = json.loads((folder / "summary.json").read_text())["snapshots"][-1].get("counts")
    except (OSError, ValueError, KeyError, IndexError):
        pass
    n = sum(counts.values()) if counts else 0
    m["n_cells"] = n
    m["defects_per_100"] = 100.0 * m["defects"] / n if (n and m["defects"] is not None) else None
    return m


def in_window(rows: list[dict]) -> bool:
    """More than half of the seeds that ran hit the target (a failed seed counts neither way)."""
    ok = [r for r in rows if r["status"] == "ok"]
    return bool(ok) and 2 * sum(bool(r["hit"]) for r in ok) > len(ok)


class DesignRun:
    """State of one :func:`run_design` call (lines, rounds, counts of runs)."""

    def __init__(self, req: Request, base, out: Path, sweep_kw: dict, progress, notify):
        self.req, self.base, self.out, self.sweep_kw = req, base, out, sweep_kw
        self.progress, self.say = progress, notify or (lambda text: None)
        self.target = get_target(req.target)
        self.lines: list[Line] = []
        self.rounds, self.ran, self.points = 0, 0, 0
        self.chosen: dict = {}  # mu -> {"fraction", "candidates"}

    def start(self, resume: bool) -> None:
        """Write out/design.json (new map) or check it (resume); InputError if it does not match."""
        from ..fileio import write_json

        want = _plain({"request": self.req.to_dict(), "base": self.base.to_dict()})
        path = self.out / DEFINITION
        if path.is_file():
            try:
                have = json.loads(path.read_text())
            except ValueError:
                have = None
            if not resume:
                raise InputError(f"out = '{self.out}': holds a design map already ({DEFINITION}); resume it or "
                                 "use a new folder")
            if have != want:
                what = "request" if (have or {}).get("request") != want["request"] else "base scene"
                raise InputError(f"out = '{self.out}': its design map has another {what}; give the same "
                                 "request and scene to resume it, or use a new folder")
            return
        if resume:
            raise InputError(f"out = '{self.out}': no {DEFINITION}, so it is not a design map to resume")
        self.out.mkdir(parents=True, exist_ok=True)
        write_json(path, want)

    # ------------------------------------------------------------------ one round
    def evaluate(self, batch: list[tuple[Line, float]]) -> None:
        """Run the seeds of every (line, x) of ``batch`` as one sweep (round folder), record them."""
        from ..sweep import Point, point_names, run_sweep

        points, index, members = [], {}, []
        for line, x in batch:
            for seed in range(self.req.seeds):
                scene, stretch = point_scene(self.base, line.mu, line.protocol, line.fraction, x, seed,
                                             self.req.wavelengths)
                key = json.dumps(_plain(scene.to_dict()), sort_keys=True)
                if key not in index:
                    index[key] = len(points)
                    points.append(Point({"mu_ratio": line.mu, "protocol": scene.loading.protocol,
                                         "eps_over_c": x, "stretch_y": stretch, "seed": seed}, scene))
                members.append((line, x, seed, index[key], stretch, scene))
        folder = self.out / f"round_{self.rounds:02d}"
        resume = (folder / "sweep.json").is_file()
        self.say(f"round {self.rounds}: {len(batch)} points x {self.req.seeds} seeds = {len(points)} runs"
                 + (" (resumed)" if resume else ""))
        r = self.rounds

        def done(i, row):
            self.ran += 1
            if self.progress is not None:
                self.progress(r, i, row)

        rows = run_sweep(points, folder, progress=done, resume=resume, notify=self.say, **self.sweep_kw)
        names = point_names(len(points))
        for line, x, seed, i, stretch, scene in members:
            srow = {"kind": "seed", "mu_ratio": line.mu, "eps_c": scene.loading.eps_p[-1] / x,
                    "protocol": line.protocol, "stretch_fraction": line.fraction, "stretch_y": stretch,
                    "eps_over_c": x, "eps_p": scene.loading.eps_p[-1], "seed": seed}
            srow.update(seed_metrics(rows[i], folder / names[i]))
            srow["status"] = rows[i]["status"]
            srow["hit"] = self.target.hit(srow) if srow["status"] == "ok" else None
            srow.update({"round": r, "run": f"{folder.name}/{names[i]}", "runtime_s": rows[i].get("runtime_s")})
            line.seeds.setdefault(x, []).append(srow)
        for line, x in batch:
            line.known[x] = in_window(line.seeds[x])
        self.points += len(points)
        self.rounds += 1

    # ------------------------------------------------------------------ the map
    def choose_stretch(self) -> list[Line]:
        """Per material, the candidate stretch whose line hits the target most often on the starting grid
        (ties: fewer defects per 100 cells on average, then the smaller fraction); returns the lines to
        refine (one-step and the chosen sequential one of every material)."""
        keep = [ln for ln in self.lines if ln.protocol == "monotonic"]
        for mu in self.req.mu_ratios:
            cands = [ln for ln in self.lines if ln.protocol == "sequential" and ln.mu == mu]
            if not cands:
                continue
            table = []
            for ln in cands:
                rows = [s for xs in ln.seeds.values() for s in xs if s["status"] == "ok"]
                dens = [s["defects_per_100"] for s in rows if s["defects_per_100"] is not None]
                table.append({"fraction": ln.fraction, "hits": sum(bool(s["hit"]) for s in rows),
                              "mean_defects_per_100": sum(dens) / len(dens) if dens else None})
            def score(i):
                d = table[i]["mean_defects_per_100"]
                return (table[i]["hits"], -(math.inf if d is None else d), -cands[i].fraction)

            best = max(range(len(cands)), key=score)
            self.chosen[mu] = {"fraction": cands[best].fraction, "candidates": table}
            keep.append(cands[best])
        return keep

    def run(self) -> None:
        for mu in self.req.mu_ratios:
            for proto in self.req.protocols:
                fracs = self.req.stretch_fractions if proto == "sequential" else (None,)
                self.lines += [Line(float(mu), proto, None if f is None else float(f)) for f in fracs]
        self.evaluate([(ln, float(x)) for ln in self.lines for x in self.req.x_grid])
        refine = self.choose_stretch()
        for _ in range(self.req.max_rounds):
            batch = [(ln, x) for ln in refine for x in bisect.next_points(ln.known, self.req.tol)]
            if not batch:
                break
            self.evaluate(batch)
        self.refined = refine


def run_design(req: Request, base, out: str | Path, workers: int = 0, executor=None, retries: int = 1,
               resume: bool = False, progress: Callable | None = None,
               notify: Callable[[str], None] | None = None) -> dict:
    """Run the map of ``req`` on the base scene ``base`` into ``out``; returns the result dict that
    :func:`wrinkletk.design.outputs.write_outputs` writes (lines, rows, recommendation).

    ``progress(round, i, row)``: after each run that finishes (not for runs taken from a journal);
    ``notify(text)``: one line per round and per retry; ``workers``/``executor``/``retries``: as
    :func:`wrinkletk.sweep.run_sweep` (per round).  Everything is checked before the first run."""
    from .outputs import result_of

    check_request(req, base)
    run = DesignRun(req, base, Path(out).resolve(), {"workers": workers, "executor": executor, "retries": retries},
                    progress, notify)
    run.start(resume)
    run.run()
    return result_of(run)


__all__ = ["DesignRun", "Line", "run_design", "stretch_limit"]
