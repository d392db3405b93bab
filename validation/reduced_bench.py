"""Benchmark of the reduced model (issue 3 item 8).  Timings are upper bounds: the 2 cores are shared.

A. The Fig. 3c scene (800 x 800 h, mu_ratio 10, eps_p 0.08, from 1 % h noise to a settled pattern,
   reduced.rtol) at the default resolution (16 points per wavelength, coarse-to-fine start from 8):
   grid, steps and time per step on the coarse and the model grid, setup, total wall time, FFT share
   (number of FFTs x the time of one FFT of that size, measured separately, per grid), pattern and
   defects.  Exit status 1 when the default-resolution run takes longer than --limit (60 s).
B. Run time vs error on a 16 x 16 wavelength box at mu_ratio 10, eps_p = 1.05 and 1.5 eps_c, over
   resolution and tolerance (direct runs, reduced.coarse_ppw = 0): error of the relaxed wavelength
   against theory, energy relative to the finest run at the tightest tolerance, run time.  The noise
   is the same physical field at every resolution (model.initial_state), so the differences are
   those of resolution and tolerance.  (The onset itself does not depend on the resolution: the
   linear operator is exact for every resolved mode, see validation/reduced_onset.py; its error is
   that of the box's wave-number quantisation, reported as eps_grid/eps_c - 1.)
C. (--compare) the coarse-to-fine run vs the direct run on the same 16-point grid: energy, largest
   pointwise difference of w, pattern and defects.

Writes reduced_bench_fig3c.csv, reduced_bench_error.csv, reduced_bench_error.png and the tables in
reduced_bench.md (with the command and the load averages) in --out.

    .venv/bin/python validation/reduced_bench.py --skip-b --out validation/report-full/reduced/bench
    .venv/bin/python validation/reduced_bench.py --skip-a --skip-b --compare --out validation/report-full/reduced/bench
"""

import argparse
import csv
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from wrinkletk.reduced.model import ReducedModel
from wrinkletk.results import describe
from wrinkletk.scene import Scene


def fft_time(energy, n=10):
    """Time of one real transform as the energy runs them: its own four batched plans (2|3 inverse,
    3|4 forward, 3 inverse, 2 forward, :meth:`Grid.batch`) executed n times, per transform."""
    g = energy.grid
    n0 = g.n_fft
    (ci1, r1, inv1), (rp, f, fwd1), (cd, rd, inv2), (rq, qh, fwd2), _ = energy._buffers()
    t = time.perf_counter()
    for _ in range(n):
        inv1(); fwd1(); inv2(); fwd2()  # noqa: E702
    per = (time.perf_counter() - t) / (g.n_fft - n0)
    g.n_fft = n0
    return per


def timed_run(overrides):
    """One run; steps, time per step and FFT count on the model grid and (coarse-to-fine start) on the
    coarse grid separately; FFT share = sum over grids of FFTs x time of one FFT / relaxation time."""
    s = Scene.default().with_overrides(overrides)
    t0 = time.perf_counter()
    c0 = time.process_time()
    m = ReducedModel(s)
    t1 = time.perf_counter()
    grids = [m.grid] + ([m.coarse[0]] if m.coarse else [])
    n0 = [g.n_fft for g in grids]
    la0 = os.getloadavg()[0]
    r = m.run()
    t2 = time.perf_counter()
    cpu = time.process_time() - c0
    la1 = os.getloadavg()[0]
    snap = r.snapshots[-1]
    d = describe(snap.w, snap.x, snap.y, True)
    energies = [m.energy] + ([m.coarse[1]] if m.coarse else [])
    nfft = [g.n_fft - a for g, a in zip(grids, n0)]
    tf = [fft_time(e) for e in energies]
    c = snap.info.get("coarse") or {"steps": 0, "wall_s": 0.0, "grid": [0, 0]}
    fine_s = (t2 - t1) - c["wall_s"]
    steps = snap.info["steps"]
    return m, snap, d, {"setup_s": t1 - t0, "relax_s": t2 - t1, "cpu_s": cpu, "steps": steps,
                        "s_per_step": fine_s / max(steps, 1), "coarse_nx": c["grid"][0], "coarse_steps": c["steps"],
                        "coarse_s": c["wall_s"], "coarse_s_per_step": c["wall_s"] / max(c["steps"], 1),
                        "n_fft": sum(nfft), "fft_share": sum(n * t for n, t in zip(nfft, tf)) / (t2 - t1),
                        "ffts_per_step": nfft[0] / max(steps, 1), "load_before": la0, "load_after": la1}


FIG3C = ["material.mu_ratio=10", "geometry.Lx=800", "geometry.Ly=800", "loading.eps_p=[0.08]"]


def part_a(out, ppws, accelerate, coarse=None, scheme=""):
    """Fig. 3c runs at the resolutions ``ppws``; ``scheme`` "" = the scene default (reduced.accelerate only
    steers the semi-implicit flow: without momentum, part A runs that scheme, see main)."""
    rows = []
    for ppw in ppws:
        m, snap, d, t = timed_run(FIG3C + [f"reduced.points_per_wavelength={ppw}",
                                           f"reduced.accelerate={'true' if accelerate else 'false'}"]
                                  + ([f"reduced.coarse_ppw={coarse}"] if coarse is not None else [])
                                  + ([f"reduced.scheme={scheme}"] if scheme else []))
        row = {"ppw_requested": ppw, "ppw": m.wavelength / m.grid.dx, "nx": m.grid.nx, "ny": m.grid.ny,
               "accelerate": accelerate, **t, "total_s": t["setup_s"] + t["relax_s"], "stop": snap.info["stop"],
               "pattern": d["pattern"], "defects": d["defects"], "psi6": d["psi6"],
               "wavelength": d["wavelength"], "wavelength_theory": m.wavelength, "energy": snap.energy}
        rows.append(row)
        print("A " + "  ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()),
              file=sys.stderr, flush=True)
    with open(out / "reduced_bench_fig3c.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return rows


def part_c(out, ppw):
    """Coarse-to-fine start vs the direct run on the same grid (same noise): same steady state?"""
    res = {}
    for cp in (0.0, None):
        m, snap, d, t = timed_run(FIG3C + [f"reduced.points_per_wavelength={ppw}"]
                                  + ([f"reduced.coarse_ppw={cp}"] if cp is not None else []))
        res["direct" if cp is not None else "coarse_to_fine"] = (m, snap, d, t)
        print(f"C {'direct' if cp is not None else 'coarse-to-fine'}: {t['coarse_steps']} coarse + {t['steps']} "
              f"steps, {t['setup_s'] + t['relax_s']:.1f} s, E {snap.energy:.9g}, {d['pattern']}, {d['defects']} defects",
              file=sys.stderr, flush=True)
    (_, a, da, ta), (_, b, db, tb) = res["direct"], res["coarse_to_fine"]
    amp = float(np.sqrt(np.mean((a.w - a.w.mean()) ** 2)))
    row = {"ppw": ppw, "E_direct": a.energy, "E_c2f": b.energy, "E_rel_diff": b.energy / a.energy - 1,
           "max_abs_w_diff": float(np.abs(a.w - b.w).max()), "rms_w": amp,
           "defects_direct": da["defects"], "defects_c2f": db["defects"], "pattern_direct": da["pattern"],
           "pattern_c2f": db["pattern"], "psi6_direct": da["psi6"], "psi6_c2f": db["psi6"],
           "steps_direct": ta["steps"], "steps_c2f": f"{tb['coarse_steps']} + {tb['steps']}",
           "s_direct": ta["setup_s"] + ta["relax_s"], "s_c2f": tb["setup_s"] + tb["relax_s"],
           "load": ta["load_after"]}
    lines = ["## C. Coarse-to-fine start vs the direct run (Fig. 3c scene, same noise)", "",
             f"`{' '.join(sys.argv)}`", "", "| quantity | value |", "|---|---|"]
    lines += [f"| {k} | {v:.6g} |" if isinstance(v, float) else f"| {k} | {v} |" for k, v in row.items()]
    (out / "reduced_bench_c2f.md").write_text("\n".join(lines) + "\n")
    return row


def part_b(out, ppws, rtols, factors=(1.05, 1.5)):
    from wrinkletk.reduced import onset as onset_link
    from wrinkletk.reduced.measure import neutral_eps

    eps_c, k_c, _ = onset_link.onset(10.0, 20.0, math.inf, "expanded")
    lam = 2 * math.pi / k_c
    L = 16 * lam
    rows = []
    for factor, ppw, rtol in [(f, p, r) for f in factors for p in ppws for r in rtols]:
        if True:
            m, snap, d, t = timed_run(["material.mu_ratio=10", f"geometry.Lx={L}", f"geometry.Ly={L}",
                                       f"loading.eps_p=[{factor * eps_c}]", f"reduced.points_per_wavelength={ppw}",
                                       f"reduced.rtol={rtol}", "reduced.coarse_ppw=0"])
            rows.append({"eps_over_eps_c": factor, "ppw": m.wavelength / m.grid.dx, "rtol": rtol, "nx": m.grid.nx, **t,
                         "energy": snap.energy, "wavelength": d["wavelength"], "pattern": d["pattern"],
                         "defects": d["defects"], "wavelength_err": d["wavelength"] / lam - 1})
            print("B " + "  ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                                   for k, v in rows[-1].items()), file=sys.stderr, flush=True)
    # reference: the finest resolution at the tightest tolerance, per strain
    for f in factors:
        rf = [r for r in rows if r["eps_over_eps_c"] == f]
        ref = min((r for r in rf if r["ppw"] == max(x["ppw"] for x in rf)), key=lambda r: r["rtol"])
        for r in rf:
            r["energy_rel_err"] = r["energy"] / ref["energy"] - 1
    # onset of the box: the smallest neutral strain over its wave numbers (resolution independent)
    from wrinkletk.reduced.energy import Material

    ks = sorted({2 * math.pi * math.hypot(i, j) / L for i in range(0, 20) for j in range(0, 20) if i or j})
    ks = [k for k in ks if 0.8 * k_c < k < 1.25 * k_c]
    eg = min(neutral_eps(Material(10.0, 20.0, math.inf, "expanded"), k) for k in ks)
    for r in rows:
        r["onset_err_box"] = eg / eps_c - 1
    with open(out / "reduced_bench_error.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
    for f, rtol in [(f, r) for f in factors for r in rtols]:
        rr = [r for r in rows if r["rtol"] == rtol and r["eps_over_eps_c"] == f]
        tt = [r["setup_s"] + r["relax_s"] for r in rr]
        ax[0].plot(tt, [abs(r["wavelength_err"]) for r in rr], "o-", label=f"{f:g} eps_c, rtol {rtol:g}")
        ax[1].plot(tt, [abs(r["energy_rel_err"]) + 1e-12 for r in rr], "o-", label=f"{f:g} eps_c, rtol {rtol:g}")
        for r, x in zip(rr, tt):
            ax[0].annotate(f"{r['ppw']:.0f}", (x, abs(r["wavelength_err"])), fontsize=7)
    ax[0].set_xlabel("run time (s)"); ax[0].set_ylabel("|wavelength / theory - 1|"); ax[0].legend(fontsize=8)
    ax[1].set_xlabel("run time (s)"); ax[1].set_ylabel("|E / E_finest - 1|"); ax[1].set_yscale("log")
    fig.suptitle("reduced model, mu_ratio 10, 16 x 16 wavelengths (labels: points per wavelength)",
                 fontsize=9)
    fig.savefig(out / "reduced_bench_error.png", dpi=110, bbox_inches="tight")
    return rows


CHOICE = """## Default resolution: reduced.points_per_wavelength = 16, coarse-to-fine start from 8

The issue asks for >= 16 points per wavelength.  Table B (direct runs, same noise at every
resolution) shows that the energy error at 8 points is already far below the stopping tolerance
(2.7e-6 vs 2.8e-2 at 1.05 eps_c), so the slow part of a run -- growth from noise, coarsening, defect
motion: hundreds of steps -- can run on the 8-point grid and only the last steps on the 16-point
grid (reduced.coarse_ppw, default 6: restrict, relax, prolong spectrally, finish).  Table C compares that
with the direct 16-point run on the Fig. 3c scene (same steady state?), table A gives the run time
(limit 60 s; the script exits 1 when the default-resolution run exceeds it).  A 6-point coarse grid
relaxed to a different metastable state (376 vs 391 defects) in one run; over 10 seeds both 6 and 8
match the one-grid path and 6 costs 0.7x (validation/report/reduced/coarse_ppw.md), so 6 is the default.
"""


def _section(title, command, header, rows, fmt):
    """A markdown section: title, command, table (fmt(row) -> list of cells)."""
    lines = [f"## {title}", "", f"`{command}`", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(r)) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def write_markdown(out, rows_a, rows_b, command):
    """reduced_bench.md: the tables of this run (a part not run keeps its previous file section)."""
    parts = {}
    for name in ("fig3c", "error", "c2f"):
        f = out / f"reduced_bench_{name}.md"
        parts[name] = f.read_text() if f.exists() else ""
    if rows_a:
        parts["fig3c"] = _section(
            "A. Fig. 3c scene (800 x 800 h, mu_ratio 10, eps_p 0.08, noise -> settled)", command,
            ["ppw", "grid", "coarse grid: steps, ms/step", "steps", "FFTs/step", "ms/step", "FFT share", "total s (CPU s)",
             "pattern", "defects", "wavelength (theory)", "load avg before/after"], rows_a,
            lambda r: [f"{r['ppw']:.2f}", f"{r['nx']}x{r['ny']}",
                       (f"{r['coarse_nx']}^2: {r['coarse_steps']}, {r['coarse_s_per_step'] * 1e3:.1f}"
                        if r["coarse_steps"] else "-"),
                       f"{r['steps']}", f"{r['ffts_per_step']:.1f}",
                       f"{r['s_per_step'] * 1e3:.1f}", f"{100 * r['fft_share']:.0f} %",
                       f"{r['total_s']:.1f} ({r['cpu_s']:.1f})",
                       f"{r['pattern']}", f"{r['defects']}", f"{r['wavelength']:.3f} ({r['wavelength_theory']:.3f})",
                       f"{r['load_before']:.1f} / {r['load_after']:.1f}"])
        (out / "reduced_bench_fig3c.md").write_text(parts["fig3c"])
    if rows_b:
        parts["error"] = _section(
            "B. Run time vs error (mu_ratio 10, 16 x 16 wavelengths; reference: finest ppw, tightest rtol)", command,
            ["eps/eps_c", "ppw", "rtol", "grid", "steps", "run s", "wavelength err", "energy err vs finest",
             "pattern", "onset err (box)", "load avg"], rows_b,
            lambda r: [f"{r['eps_over_eps_c']:g}", f"{r['ppw']:.2f}", f"{r['rtol']:g}", f"{r['nx']}", f"{r['steps']}",
                       f"{r['setup_s'] + r['relax_s']:.2f}", f"{r['wavelength_err']:+.4f}",
                       f"{r['energy_rel_err']:+.2e}", f"{r['pattern']}", f"{r['onset_err_box']:+.4f}",
                       f"{r['load_after']:.1f}"])
        (out / "reduced_bench_error.md").write_text(parts["error"])
    text = ("# Reduced model benchmark (validation/reduced_bench.py)\n\nTimings are upper bounds: the 2 cores are "
            "shared with other jobs (load averages in the tables).\n\n" + CHOICE + "\n" + parts["fig3c"] + "\n" + parts["c2f"]
            + "\n" + parts["error"])
    (out / "reduced_bench.md").write_text(text)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="validation/report-full/reduced/bench")
    ap.add_argument("--ppw", default="16", help="part A resolutions (default: the scene default, 16)")
    ap.add_argument("--coarse", type=float, default=None, help="part A reduced.coarse_ppw (default: the scene's)")
    ap.add_argument("--no-accelerate", action="store_true",
                    help="part A with the plain gradient flow (reduced.scheme = semi_implicit without momentum)")
    ap.add_argument("--scheme", default="", help="part A reduced.scheme (default: the scene's)")
    ap.add_argument("--limit", type=float, default=60.0, help="run-time limit of the default-resolution Fig. 3c run (s)")
    ap.add_argument("--ppw-b", default="6,8,10,12,16,24", help="part B resolutions (the finest is the reference)")
    ap.add_argument("--skip-a", action="store_true")
    ap.add_argument("--skip-b", action="store_true")
    ap.add_argument("--compare", action="store_true", help="part C: coarse-to-fine vs direct at the default ppw (slow)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows_a = rows_b = None
    status = 0
    default_ppw = float(Scene.default().reduced.points_per_wavelength)
    print(f"load average {os.getloadavg()} on {os.cpu_count()} cores", file=sys.stderr, flush=True)
    if not a.skip_a:
        scheme = "semi_implicit" if a.no_accelerate else a.scheme
        rows_a = part_a(out, [float(x) for x in a.ppw.split(",")], not a.no_accelerate, a.coarse, scheme)
        for r in rows_a:
            c = (f"coarse start {r['coarse_nx']}^2: {r['coarse_steps']} steps ({r['coarse_s_per_step'] * 1e3:.1f} ms/step), "
                 if r["coarse_steps"] else "")
            print(f"Fig. 3c 800x800 h: {r['nx']}x{r['ny']} grid, {r['ppw']:.1f} points/wavelength, {c}{r['steps']} steps "
                  f"({r['s_per_step'] * 1e3:.1f} ms/step) on the model grid, {r['total_s']:.1f} s total (setup "
                  f"{r['setup_s']:.1f} s; process CPU time {r['cpu_s']:.1f} s), FFT share {100 * r['fft_share']:.0f} %, {r['pattern']}, {r['defects']} defects, "
                  f"load {r['load_before']:.1f}/{r['load_after']:.1f}")
            if r["ppw_requested"] == default_ppw and a.coarse is None and r["total_s"] > a.limit:
                print(f"FAIL: the default-resolution Fig. 3c run took {r['total_s']:.1f} s > {a.limit:g} s")
                status = 1
    if a.compare:
        row = part_c(out, default_ppw)
        print(f"coarse-to-fine vs direct at {default_ppw:g} ppw: energy {row['E_rel_diff']:+.2e}, max |dw| "
              f"{row['max_abs_w_diff']:.2e} h (rms w {row['rms_w']:.3g} h), defects {row['defects_c2f']} vs "
              f"{row['defects_direct']}, {row['s_c2f']:.1f} s vs {row['s_direct']:.1f} s")
    if not a.skip_b:
        rows_b = part_b(out, [float(x) for x in a.ppw_b.split(",")], [1e-3, 1e-4, 1e-5])
        print(f"wrote {out / 'reduced_bench_error.csv'} and {out / 'reduced_bench_error.png'}")
    write_markdown(out, rows_a, rows_b, " ".join(sys.argv))
    return status


if __name__ == "__main__":
    sys.exit(main())
