"""Reduced model: how the pattern evolves past the steady-state stop (issue 6, the stopping rule).

The stop rule of :func:`wrinkletk.reduced.stepping.relax` is: relative residual ||G||/||A w|| < rtol
AND relative energy change of the step < rtol (``reduced.rtol``).  This script runs one load stage of a
paper scene on the coarse grid of the coarse-to-fine start (``reduced.coarse_ppw``, where the
model runs all of its slow dynamics: growth, coarsening, defect motion) with the stop rule switched
off (rtol 0) for ``--max-steps`` steps or ``--cpu-cap`` s of process CPU time, and measures the
pattern along the way through the stepper's ``monitor`` hook: pattern label, spectral wavelength,
psi6, Voronoi defect count (``wrinkletk.results.describe`` -> ``wrinkletk.analysis``), energy,
residual, relative energy change, pseudo-time.  The run up to the first step where the rule at
rtol r would have stopped is exactly the model's own run at reduced.rtol = r (same deterministic
steps), so one run gives the state of every rtol: the step where each of ``--rtols`` first passes
is recorded and measured.  At those steps (and at the last one) the model's fine finish is also
done on a copy (prolong to the model grid, relax there at the same rtol, as
:meth:`ReducedModel._relax`) and measured, so the figures tie to ``wrinkletk screen``'s output.

Writes <out>/stopping_<name>.csv (the measured snapshots), <out>/stopping_<name>_trace.csv (energy,
residual, energy change every --trace-every steps) and <out>/stopping_<name>.json; with --plot a PNG
of the observables against steps; ``--combine`` draws one PNG from several earlier runs.  Prints a
line per snapshot (stderr).  Process CPU time is quoted (the machine is shared).  Report:
validation/report/reduced/stopping_rule.md (the commands it was made with are listed there).

    python validation/reduced_stopping.py --scene fig3c --max-steps 20000 --cpu-cap 840 --out validation/report/reduced
    python validation/reduced_stopping.py --combine fig3c,fig3a,fig5_one_step,fig4a,demo,fig3c_L120 --out validation/report/reduced
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from wrinkletk.reduced.grid import resample
from wrinkletk.reduced.model import ReducedModel
from wrinkletk.reduced.stepping import relax
from wrinkletk.results import describe
from wrinkletk.scene import Scene

SCENES = {  # the paper scenes of validation/reduced_paper.py (Fig. 3), at the screen defaults
    "fig3c": ["material.mu_ratio=10", "geometry.Lx=800", "geometry.Ly=800", "loading.eps_p=[0.08]"],
    "fig3a": ["material.mu_ratio=1000", "geometry.Lx=800", "geometry.Ly=800", "loading.eps_p=[0.004]"],
    "fig3b": ["material.mu_ratio=100", "geometry.Lx=800", "geometry.Ly=800", "loading.eps_p=[0.0173]"],
    "fig4a": ["material.mu_ratio=5", "geometry.Lx=240", "geometry.Ly=240", "loading.eps_p=[0.13]"],
}


def _fig5_box():
    """Fig. 5 one-step: the periodic box of validation/reduced_paper.py (22 x 19 hexagonal cells)."""
    from wrinkletk.reduced import onset as onset_link

    _, k_c, _ = onset_link.onset(10.0, 20.0, float("inf"), "expanded")
    lam = 2 * math.pi / k_c
    return ["material.mu_ratio=10", f"geometry.Lx={22 * lam}", f"geometry.Ly={19 * 2 * lam / math.sqrt(3)}",
            "loading.eps_p=[0.08]"]


SCENES["fig5_one_step"] = _fig5_box()


def _demo():
    """The scene of ``wrinkletk demo`` (140 x 140 h, mu 10, eps_p 0.08)."""
    from wrinkletk_cli.cmd_demo import DEMO_OVERRIDES

    return list(DEMO_OVERRIDES)


SCENES["demo"] = _demo()
LOG_STEPS = [100, 200, 300, 500, 700, 1000, 1400, 2000, 2800, 4000, 5000, 6000, 7000, 8500, 10000,
             12000, 14000, 17000, 20000, 24000, 28000, 34000, 40000, 50000]
COLS = ("step", "time", "cpu_s", "energy", "residual", "dE_rel", "passes", "grid", "pattern", "wavelength",
        "psi6", "defects", "n4", "n5", "n6", "n7", "n8", "amplitude_rms", "polarity", "analysis_s")


def measure(w, x, y):
    t = time.process_time()
    d = describe(w, x, y, periodic=True)
    c = d.get("counts") or {}
    return {"pattern": d.get("pattern"), "wavelength": d.get("wavelength"), "psi6": d.get("psi6"),
            "defects": d.get("defects"), **{f"n{k}": c.get(str(k), c.get(k)) for k in (4, 5, 6, 7, 8)},
            "amplitude_rms": d.get("amplitude_rms"), "polarity": d.get("polarity"),
            "analysis_s": time.process_time() - t}


def fmt(v):
    if isinstance(v, float):
        return f"{v:.6g}"
    return "" if v is None else str(v)


class Monitor:
    """The stepper's monitor: energy trace every step, a measured snapshot at the scheduled steps and
    at the first pass of every rtol; stops at the CPU cap."""

    def __init__(self, model, gc, rtols, steps, cpu_cap, trace_every, t0, fine, fine_rtols=(), fine_max=300):
        self.fine_rtols, self.fine_max = list(fine_rtols), int(fine_max)
        self.model, self.gc, self.cpu_cap, self.trace_every, self.t0, self.fine = model, gc, cpu_cap, trace_every, t0, fine
        self.rtols = sorted(rtols, reverse=True)
        self.first = {}  # rtol -> step of its first pass
        self.steps = set(steps)
        self.E_prev = None
        self.rows, self.trace, self.fine_rows = [], [], []
        self.last = None

    def __call__(self, info, wh, E, res):
        dE = math.nan if self.E_prev is None else abs(self.E_prev - E) / max(abs(E), 1e-300)
        self.E_prev = E
        n = info.steps
        cpu = time.process_time() - self.t0
        if n % self.trace_every == 0 or n == 1:
            self.trace.append((n, info.time, E, res, dE, cpu))
        new = [r for r in self.rtols if r not in self.first and res < r and dE <= r]
        for r in new:
            self.first[r] = n
        self.last = (info.steps, info.time, E, res, dE, wh)
        if new or n in self.steps:
            self.snapshot(info.steps, info.time, E, res, dE, wh, new)
        return cpu >= self.cpu_cap

    def snapshot(self, n, t, E, res, dE, wh, new, final=False):
        g = self.gc
        row = {"step": n, "time": t, "cpu_s": time.process_time() - self.t0, "energy": E, "residual": res,
               "dE_rel": dE, "passes": " ".join([f"{r:g}" for r in new] + (["last"] if final else [])),
               "grid": f"{g.nx}x{g.ny}", **measure(g.inverse(wh), g.x, g.y)}
        self.rows.append(row)
        print(f"step {n:6d} t {t:9.4g} cpu {row['cpu_s']:7.1f} s  E {E:.8g} res {res:.2e} dE {dE:.1e}  "
              f"{row['pattern']}, defects {row['defects']}, psi6 {fmt(row['psi6'])}, lambda {fmt(row['wavelength'])}"
              + (f"  [first pass rtol {row['passes']}]" if row["passes"] else ""), file=sys.stderr, flush=True)
        for r in new + (["last"] if final else []):
            if self.fine and (r == "last" or r in self.fine_rtols):
                self.fine_finish(n, wh, r)

    def fine_finish(self, n, wh, r):
        """The model's fine finish on a copy: prolong, relax on the model grid at rtol r (the last
        snapshot: at the tightest rtol asked), measure."""
        m, sc = self.model, self.model.scene.reduced
        rt = min(self.fine_rtols or self.rtols) if r == "last" else r
        c0 = time.process_time()
        whf, fi = relax(m.energy, resample(wh, self.gc, m.grid), rtol=rt, max_steps=self.fine_max,
                        stab=float(sc.stabilizer), accelerate=bool(sc.accelerate))
        g = m.grid
        row = {"coarse_step": n, "rtol": rt, "label": str(r), "fine_steps": fi.steps, "fine_stop": fi.reason,
               "fine_cpu_s": time.process_time() - c0, "energy": fi.energy, "residual": fi.residual,
               "grid": f"{g.nx}x{g.ny}", **measure(g.inverse(whf), g.x, g.y)}
        self.fine_rows.append(row)
        print(f"   fine finish ({row['grid']}, rtol {rt:g}): {fi.steps} steps, {row['fine_cpu_s']:.1f} s -> "
              f"{row['pattern']}, defects {row['defects']}, psi6 {fmt(row['psi6'])}, lambda {fmt(row['wavelength'])}, "
              f"E {fi.energy:.8g}", file=sys.stderr, flush=True)


def fit_power(x, y):
    """Least-squares slope of log y against log x (the exponent of y ~ x^p) and its range."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = (x > 0) & (y > 0)
    if ok.sum() < 3:
        return math.nan
    return float(np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)[0])


def plot(path, name, rows, trace, first, fine_rows):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    st = np.array([r["step"] for r in rows], float)
    fig, ax = plt.subplots(2, 2, figsize=(9, 6.2), sharex=True)
    ax[0, 0].plot(st, [r["defects"] for r in rows], "o-", ms=3)
    ax[0, 0].set_ylabel("defects (Voronoi cells != 6)")
    ax[0, 1].plot(st, [r["psi6"] for r in rows], "o-", ms=3, label="psi6")
    ax[0, 1].set_ylabel("psi6")
    a2 = ax[0, 1].twinx()
    a2.plot(st, [r["wavelength"] for r in rows], "s--", ms=3, color="C1", label="wavelength")
    a2.set_ylabel("wavelength (h)", color="C1")
    tr = np.array(trace, float)
    Emin = min(tr[:, 2].min(), min(r["energy"] for r in rows))
    e0 = abs(Emin)
    ax[1, 0].plot(tr[:, 0], (tr[:, 2] - Emin) / e0 + 1e-7, lw=1)
    ax[1, 0].set_yscale("log")
    ax[1, 0].set_ylabel("(E - E_last)/|E_last| + 1e-7")
    ax[1, 1].plot(tr[:, 0], tr[:, 3], lw=1, label="residual |G|/|Aw|")
    ax[1, 1].plot(tr[:, 0], tr[:, 4], lw=0.5, alpha=0.6, label="|dE|/|E| per step")
    ax[1, 1].set_yscale("log")
    ax[1, 1].legend(fontsize=7)
    for a in ax.flat:
        a.set_xscale("log")
        for r, n in first.items():
            a.axvline(n, color="0.6", lw=0.6, ls=":")
    for r, n in first.items():
        ax[0, 0].annotate(f"rtol {r:g}", (n, ax[0, 0].get_ylim()[1]), rotation=90, va="top", fontsize=6)
    ax[1, 0].set_xlabel("coarse steps")
    ax[1, 1].set_xlabel("coarse steps")
    fig.suptitle(f"{name}: observables past the stop (dotted: first pass of each rtol)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def combine(out, names, path):
    """One figure from the JSON/trace files of several runs: defects relative to the rtol-1e-4 stop,
    wavelength relative to the last state, residual, energy above the last state, against steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(9, 6.2), sharex=True)
    for i, name in enumerate(names):
        d = json.loads((out / f"stopping_{name}.json").read_text())
        rows = d["snapshots"]
        s4 = d["first_pass"].get("0.0001")
        r4 = next((x for x in rows if x["step"] == s4), rows[0])
        st = [x["step"] for x in rows]
        c = f"C{i}"
        if r4["defects"]:
            ax[0, 0].plot(st, [x["defects"] / r4["defects"] for x in rows], "o-", ms=2.5, color=c,
                          label=f"{name} ({r4['defects']} at rtol 1e-4)")
        ax[0, 1].plot(st, [x["wavelength"] / rows[-1]["wavelength"] - 1 for x in rows], "o-", ms=2.5, color=c, label=name)
        with open(out / f"stopping_{name}_trace.csv") as fh:
            tr = np.array([[float(v) for v in r[:5]] for r in list(csv.reader(fh))[1:]])
        Elast = rows[-1]["energy"]
        ax[1, 0].plot(tr[:, 0], np.maximum((tr[:, 2] - Elast) / abs(Elast), 1e-9), lw=1, color=c)
        ax[1, 1].plot(tr[:, 0], tr[:, 3], lw=0.8, color=c)
        for lab, mk in (("0.0001", "v"), ("1e-06", "*")):
            n = d["first_pass"].get(lab)
            if n:
                ax[1, 1].plot([n], [float(lab)], mk, color=c, ms=7)
    ax[0, 0].set_ylabel("defects / defects at the rtol-1e-4 stop")
    ax[0, 0].legend(fontsize=6)
    ax[0, 1].set_ylabel("wavelength / last - 1")
    ax[0, 1].legend(fontsize=6)
    ax[1, 0].set_ylabel("(E - E_last) / |E_last|")
    ax[1, 0].set_yscale("log")
    ax[1, 1].set_ylabel("residual |G|/|Aw| (v: rtol 1e-4 stop, *: 1e-6)")
    ax[1, 1].set_yscale("log")
    for a in ax.flat:
        a.set_xscale("log")
    ax[1, 0].set_xlabel("coarse steps (8 points per wavelength)")
    ax[1, 1].set_xlabel("coarse steps (8 points per wavelength)")
    fig.suptitle("reduced model past the stop rule (validation/reduced_stopping.py)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=72)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="fig3c", choices=sorted(SCENES))
    ap.add_argument("--set", action="append", default=[], help="extra scene override KEY=VALUE")
    ap.add_argument("--name", default=None, help="output name (default: the scene's)")
    ap.add_argument("--max-steps", type=int, default=20000)
    ap.add_argument("--cpu-cap", type=float, default=840.0, help="process CPU seconds (default 840)")
    ap.add_argument("--rtols", default="1e-4,3e-5,1e-5,3e-6,1e-6,3e-7,1e-7")
    ap.add_argument("--every", type=int, default=0, help="also measure every N steps (0: the log schedule only)")
    ap.add_argument("--trace-every", type=int, default=50)
    ap.add_argument("--no-fine", action="store_true", help="skip the fine finishes")
    ap.add_argument("--fine-rtols", default="1e-4,1e-5,1e-6",
                    help="rtols whose first pass gets a fine finish (the last step: at the smallest of them)")
    ap.add_argument("--fine-max", type=int, default=300, help="step cap of a fine finish (its stop is reported)")
    ap.add_argument("--plot", action="store_true")
    ap.add_argument("--out", default="validation/report/reduced")
    ap.add_argument("--combine", default=None, metavar="NAME,NAME,...",
                    help="no run: one PNG (<out>/stopping_rule.png) from the files of earlier runs")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.combine:
        combine(out, a.combine.split(","), out / "stopping_rule.png")
        print(f"wrote {out / 'stopping_rule.png'}")
        return 0
    rtols = [float(v) for v in a.rtols.split(",")]
    scene = Scene.default().with_overrides([*SCENES[a.scene], *a.set])
    eps = float(scene.loading.eps_p[0])
    c0, w0 = time.process_time(), time.perf_counter()
    model = ReducedModel(scene)
    if model.coarse is None:
        raise SystemExit("the scene has no coarse grid (reduced.coarse_ppw); this study runs on it")
    gc, ec = model.coarse
    model.energy.set_load(eps, 0.0, 0.0)
    ec.set_load(eps, 0.0, 0.0)
    setup = time.process_time() - c0
    sched = set(LOG_STEPS) | (set(range(a.every, a.max_steps + 1, a.every)) if a.every else set())
    mon = Monitor(model, gc, rtols, sched, a.cpu_cap, a.trace_every, time.process_time(), not a.no_fine,
                  [float(v) for v in a.fine_rtols.split(",") if v], a.fine_max)
    print(f"{a.scene}: mu {scene.material.mu_ratio:g}, {scene.geometry.Lx:g} x {scene.geometry.Ly:g} h, eps_p {eps:g} "
          f"({eps / model.eps_c:.3f} eps_c), coarse grid {gc.nx}x{gc.ny}, model grid {model.grid.nx}x{model.grid.ny}, "
          f"theory wavelength {model.wavelength:.4g} h; setup {setup:.1f} s CPU; load {os.getloadavg()}",
          file=sys.stderr, flush=True)
    r = scene.reduced
    whc, info = relax(ec, resample(model.w0h, model.grid, gc), rtol=0.0, max_steps=a.max_steps,
                      stab=float(r.stabilizer), accelerate=bool(r.accelerate), monitor=mon)
    n, t, E, res, dE, wh = mon.last
    if not mon.rows or mon.rows[-1]["step"] != n:
        mon.snapshot(n, t, E, res, dE, wh, [], final=True)
    elif mon.fine:
        mon.fine_finish(n, wh, "last")
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    rows = mon.rows
    # trend past the default stop: defects and energy excess vs steps
    s4 = mon.first.get(1e-4, 0)
    tail = [x for x in rows if x["step"] >= max(s4, 1) and x["defects"]]
    p_steps = fit_power([x["step"] for x in tail], [x["defects"] for x in tail])
    p_time = fit_power([x["time"] for x in tail], [x["defects"] for x in tail])
    summary = {"scene": a.scene, "name": a.name or a.scene, "overrides": [*SCENES[a.scene], *a.set], "eps_c": model.eps_c,
               "wavelength_theory": model.wavelength, "coarse_grid": [gc.nx, gc.ny],
               "model_grid": [model.grid.nx, model.grid.ny], "steps": info.steps, "stop": info.reason,
               "rejected": info.rejected, "time": info.time, "cpu_s": cpu, "wall_s": wall, "setup_cpu_s": setup,
               "first_pass": {f"{k:g}": v for k, v in sorted(mon.first.items(), reverse=True)},
               "defects_exponent_vs_steps": p_steps, "defects_exponent_vs_time": p_time,
               "fine": mon.fine_rows, "load_end": os.getloadavg(), "snapshots": rows}
    name = a.name or a.scene
    base = out / f"stopping_{name}"
    with open(f"{base}.csv", "w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(COLS)
        for x in rows:
            wr.writerow([fmt(x.get(c)) for c in COLS])
    with open(f"{base}_trace.csv", "w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(("step", "time", "energy", "residual", "dE_rel", "cpu_s"))
        for x in mon.trace:
            wr.writerow([fmt(v) for v in x])
    Path(f"{base}.json").write_text(json.dumps(summary, indent=1, default=float))
    if a.plot:
        plot(f"{base}.png", name, rows, mon.trace, mon.first, mon.fine_rows)
    print(f"{a.scene}: {info.steps} coarse steps ({info.reason}), {cpu:.1f} s CPU, {wall:.1f} s wall; "
          f"first pass {summary['first_pass']}; defects ~ steps^{p_steps:.3f} (t^{p_time:.3f}) from the rtol-1e-4 "
          f"stop on; load {os.getloadavg()}; wrote {base}.csv/.json" + (" and .png" if a.plot else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
