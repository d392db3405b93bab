"""Side-by-side benchmark of the reduced model's steady-state schemes (issue 18 item 3).

Runs the scenes below with every scheme of ``--schemes`` (default: semi_implicit = the stepper before
issue 18, and lbfgs) in ONE invocation, alternating the order per scene so that a drift of the
machine's load hits both, and reports per run: coarse + fine steps, wall and CPU seconds, load
average, wall ms per coarse step against the FFT floor (the FFTs the run did on the coarse grid per step,
line-search trials included, times one transform of the energy's own plans timed separately), and the answer (energy, pattern, defects, psi6, wavelength).

Scenes (Fig. 3c box, 800 x 800 h, mu_ratio 10, K/mu 20, seed 0, 1 % h noise, the screen defaults:
16 points per wavelength, coarse start at 8):

* ``fig3c``: eps_p 0.08, energy per expanded volume (1.045 eps_c), reduced.rtol 1e-4;
* ``above``: 1.1 eps_c with energy_per = reference, rtol 1e-4;
* ``fig3c_1e-6``: the fig3c scene at rtol 1e-6 (the defect-count protocol, stopping_rule.md);
* ``fig5_one_step``, ``fig5_seq`` (rtol 1e-4) and ``fig5_seq_1e-6``: the Fig. 5 box of
  validation/reduced_paper.py (22 x 19 (2/sqrt 3) onset wavelengths, commensurate with a hexagon
  lattice, mu_ratio 10, eps_p 0.08), one-step and sequential (stretch_y 0.008 held, then released).

``--seeds`` adds runs of the ``--seed-scene`` (default fig3c_1e-6) with other noise seeds (all
schemes) for the seed-to-seed spread of the defect count.  ``--box`` shrinks the box (development).  Writes
<name>.csv, <name>_table.md (table, command, load averages) and <name>.png in --out (--name,
default "schemes"); the discussion is in validation/report/reduced/schemes.md.

    python validation/reduced_schemes.py --seeds 1,2 --out validation/report/reduced
    python validation/reduced_schemes.py --box 240 --seeds 1,2,3,4,5 --name schemes_box240 --out validation/report/reduced
"""

import argparse
import csv
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from wrinkletk.reduced import grid as _grid
from wrinkletk.reduced import onset as onset_link
from wrinkletk.reduced.model import ReducedModel
from wrinkletk.results import describe
from wrinkletk.scene import Scene

sys.path.insert(0, str(Path(__file__).resolve().parent))
from reduced_bench import fft_time  # noqa: E402


def fft_floor(energy, reps=5):
    """Time of one transform of the energy's plans: the fastest of ``reps`` timings (the least
    disturbed by the other jobs on the shared cores)."""
    return min(fft_time(energy) for _ in range(reps))


def scenes(box):
    base = ["material.mu_ratio=10", f"geometry.Lx={box}", f"geometry.Ly={box}"]
    eps_ref, _, _ = onset_link.onset(10.0, 20.0, math.inf, "reference")
    _, k_c, _ = onset_link.onset(10.0, 20.0, math.inf, "expanded")
    lam = 2 * math.pi / k_c
    fig5 = ["material.mu_ratio=10", f"geometry.Lx={22 * lam}", f"geometry.Ly={19 * 2 * lam / math.sqrt(3)}",
            "loading.eps_p=[0.08]"]
    seq = ["loading.protocol='sequential'", "loading.stretch_y=0.008"]
    return {
        "fig5_one_step": fig5 + ["reduced.rtol=1e-4"],
        "fig5_seq": fig5 + seq + ["reduced.rtol=1e-4"],
        "fig5_seq_1e-6": fig5 + seq + ["reduced.rtol=1e-6"],
        "fig3c": base + ["loading.eps_p=[0.08]", "reduced.rtol=1e-4"],
        "above": base + ["material.energy_per=reference", f"loading.eps_p=[{1.1 * eps_ref}]", "reduced.rtol=1e-4"],
        "fig3c_1e-6": base + ["loading.eps_p=[0.08]", "reduced.rtol=1e-6"],
    }


def run(name, overrides, scheme, seed, extra=()):
    """One run of scene ``name`` (its ``overrides``, then the scheme, the noise seed and ``extra``
    overrides, e.g. ``["reduced.coarse_ppw=6"]``): the row of the tables (steps, times, load, answer)."""
    s = Scene.default().with_overrides(overrides + [f"reduced.scheme={scheme}", f"imperfection.seed={seed}", *extra])
    la0 = os.getloadavg()[0]
    t0, c0 = time.perf_counter(), time.process_time()
    m = ReducedModel(s)
    grids = [m.grid] + ([m.coarse[0]] if m.coarse else [])
    n0 = [g.n_fft for g in grids]
    r = m.run()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    la1 = os.getloadavg()[0]
    snap = r.snapshots[-1]
    d = describe(snap.w, snap.x, snap.y, True)
    cs = [x.info.get("coarse") or {"steps": 0, "wall_s": 0.0} for x in r.snapshots]  # totals over the stages
    c = {"steps": sum(x["steps"] for x in cs), "wall_s": sum(x["wall_s"] for x in cs)}
    gc, ec = m.coarse if m.coarse else (m.grid, m.energy)
    nfft_c = gc.n_fft - n0[-1]
    floor = fft_floor(ec) * nfft_c / max(c["steps"], 1)
    return {"scene": name, "scheme": scheme, "coarse_ppw": float(s.reduced.coarse_ppw), "seed": seed,
            "eps_p": float(s.loading.eps_p[-1]),
            "eps_over_eps_c": float(s.loading.eps_p[-1]) / m.eps_c, "rtol": float(s.reduced.rtol),
            "grid": f"{m.grid.nx}x{m.grid.ny}", "coarse_grid": f"{gc.nx}x{gc.ny}",
            "coarse_steps": c["steps"], "fine_steps": sum(x.info["steps"] for x in r.snapshots),
            "rejected": sum(x.info["rejected_steps"] for x in r.snapshots),
            "wall_s": wall, "cpu_s": cpu, "coarse_wall_s": c["wall_s"],
            "coarse_ms_per_step": 1e3 * c["wall_s"] / max(c["steps"], 1), "fft_floor_ms_per_step": 1e3 * floor,
            "stop": snap.info["stop"], "energy": snap.energy, "pattern": d["pattern"], "defects": d["defects"],
            "psi6": d["psi6"], "wavelength": d["wavelength"], "load_before": la0, "load_after": la1}


def spread(rows, scheme, scene="fig3c_1e-6"):
    v = [r["defects"] for r in rows if r["scheme"] == scheme and r["scene"] == scene]
    if not v:
        return (0, 0, math.nan, math.nan, 0)
    return (min(v), max(v), float(np.mean(v)), float(np.std(v, ddof=1)) if len(v) > 1 else math.nan, len(v))


def write_md(path, rows, command, schemes, seed_scene="fig3c_1e-6"):
    hdr = ["scene", "scheme", "seed", "eps/eps_c", "rtol", "coarse + fine steps", "wall s", "CPU s",
           "ms/coarse step (FFT floor)", "stop", "energy", "pattern", "defects", "psi6", "wavelength h", "load"]
    lines = ["# Reduced model: steady-state schemes side by side (issue 18 item 3)", "",
             "Command (one invocation, schemes alternating per scene):", "", "```bash", command, "```", "",
             f"Machine: {os.cpu_count()} cores shared with other jobs; NUMBA_NUM_THREADS="
             f"{os.environ.get('NUMBA_NUM_THREADS', 'unset')}, {_grid._THREADS} FFTW threads; "
             "wall and process CPU seconds and the 1-min load average before/after each run are given.", "",
             "| " + " | ".join(hdr) + " |", "|" + "---|" * len(hdr)]
    for r in rows:
        lines.append("| " + " | ".join([
            r["scene"], r["scheme"], str(r["seed"]), f"{r['eps_over_eps_c']:.3f}", f"{r['rtol']:g}",
            f"{r['coarse_steps']} + {r['fine_steps']}", f"{r['wall_s']:.1f}", f"{r['cpu_s']:.1f}",
            f"{r['coarse_ms_per_step']:.1f} ({r['fft_floor_ms_per_step']:.1f})", r["stop"], f"{r['energy']:.7g}",
            r["pattern"], str(r["defects"]), f"{r['psi6']:.3f}", f"{r['wavelength']:.3f}",
            f"{r['load_before']:.1f}/{r['load_after']:.1f}"]) + " |")
    lines += ["", f"Defect count of {seed_scene} over seeds (min, max, mean, sd, runs):", ""]
    for s in schemes:
        lo, hi, mu, sd, n = spread(rows, s, seed_scene)
        lines.append(f"- {s}: {lo}..{hi}, mean {mu:.1f}, sd {sd:.1f} ({n} runs)")
    path.write_text("\n".join(lines) + "\n")


def plot(path, rows, schemes, seed_scene="fig3c_1e-6"):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = [r for r in rows if int(r["seed"]) == 0]
    names = list(dict.fromkeys(r["scene"] for r in first))
    fig, axs = plt.subplots(1, 2, figsize=(10, 3.8))
    w = 0.8 / len(schemes)
    for i, s in enumerate(schemes):
        t = [next((float(r["cpu_s"]) for r in first if r["scene"] == n and r["scheme"] == s), 0.0) for n in names]
        axs[0].bar(np.arange(len(names)) + i * w, t, w, label=s)
        d = [(int(r["seed"]), int(r["defects"])) for r in rows if r["scheme"] == s and r["scene"] == seed_scene]
        axs[1].plot([i + 0.04 * sd for sd, _ in d], [v for _, v in d], "o", label=s)
    axs[0].set_xticks(np.arange(len(names)) + 0.4 - w / 2, names)
    axs[0].set_yscale("log")
    axs[0].set_ylabel("CPU s (seed 0; wall s in the table)")
    axs[0].legend()
    axs[1].set_xticks(range(len(schemes)), schemes)
    axs[1].set_ylabel(f"defects, {seed_scene} (one point per seed)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def replot(out, name, schemes, command, seed_scene="fig3c_1e-6"):
    """Redraw <name>.png and <name>_table.md from <name>.csv (e.g. of an interrupted run)."""
    def num(v):
        try:
            return int(v)
        except ValueError:
            try:
                return float(v)
            except ValueError:
                return v

    with open(out / f"{name}.csv") as fh:
        rows = [{k: (v if k in ("scene", "scheme", "grid", "coarse_grid", "stop", "pattern") else num(v))
                 for k, v in r.items()} for r in csv.DictReader(fh)]
    write_md(out / f"{name}_table.md", rows, command, schemes, seed_scene)
    plot(out / f"{name}.png", rows, schemes, seed_scene)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--schemes", default="semi_implicit,lbfgs")
    ap.add_argument("--scenes", default="fig3c,above,fig3c_1e-6")
    ap.add_argument("--seeds", default="", help="extra noise seeds of the --seed-scene (spread)")
    ap.add_argument("--seed-scene", default="fig3c_1e-6", help="the scene of the --seeds runs")
    ap.add_argument("--box", type=float, default=800.0)
    ap.add_argument("--out", type=Path, default=Path("validation/report/reduced"))
    ap.add_argument("--name", default="schemes", help="file name stem of the outputs")
    ap.add_argument("--replot", default="", help="only redraw <name>.png and <name>_table.md from <name>.csv, "
                                                 "stating this command as the one that produced the CSV")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    schemes = a.schemes.split(",")
    if a.replot:
        return replot(a.out, a.name, schemes, a.replot, a.seed_scene)
    sc = scenes(a.box)
    jobs = [(n, 0) for n in a.scenes.split(",") if n] + [(a.seed_scene, int(x)) for x in a.seeds.split(",") if x]
    rows = []
    for i, (name, seed) in enumerate(jobs):
        for scheme in (schemes if i % 2 == 0 else schemes[::-1]):
            r = run(name, sc[name], scheme, seed)
            rows.append(r)
            print("  ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in r.items()),
                  file=sys.stderr, flush=True)
            with open(a.out / f"{a.name}.csv", "w", newline="") as fh:
                wr = csv.DictWriter(fh, fieldnames=list(rows[0]))
                wr.writeheader()
                wr.writerows(rows)
    write_md(a.out / f"{a.name}_table.md", rows, "python validation/reduced_schemes.py " + " ".join(argv or sys.argv[1:]),
             schemes, a.seed_scene)
    plot(a.out / f"{a.name}.png", rows, schemes, a.seed_scene)


if __name__ == "__main__":
    main()
