"""Benchmark of the reduced model (issue 3 item 8).  Timings are upper bounds: the 2 cores are shared.

A. The Fig. 3c scene (800 x 800 h, mu_ratio 10, eps_p 0.08, from 1 % h noise to a settled pattern,
   reduced.rtol) at several points per wavelength: grid, steps, wall time, time per step, FFT share
   (number of FFTs x the time of one FFT of that size, measured separately), pattern and defects.
B. Run time vs error on a 16 x 16 wavelength box at mu_ratio 10, eps_p = 1.05 and 1.5 eps_c, over
   resolution and tolerance: error of the relaxed wavelength against theory, energy relative to the
   finest run at the tightest tolerance, run time.  The noise is the same physical field at every
   resolution (model.initial_state), so the differences are those of resolution and tolerance.  (The onset itself does not depend on the resolution: the linear operator
   is exact for every resolved mode, see validation/reduced_onset.py; its error is that of the box's
   wave-number quantisation, reported as eps_grid/eps_c - 1.)

Writes reduced_bench_fig3c.csv, reduced_bench_error.csv, reduced_bench_error.png and the tables in
reduced_bench.md (with the command and the load averages) in --out.

    .venv/bin/python validation/reduced_bench.py --out validation/report-full/reduced/bench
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


def fft_time(model, n=10):
    """Time of one real transform as the energy runs them: its own four batched plans (2|3 inverse,
    3|4 forward, 3 inverse, 2 forward, :meth:`Grid.batch`) executed n times, per transform."""
    g = model.grid
    n0 = g.n_fft
    (ci1, r1, inv1), (rp, f, fwd1), (cd, rd, inv2), (rq, qh, fwd2), _ = model.energy._buffers()
    t = time.perf_counter()
    for _ in range(n):
        inv1(); fwd1(); inv2(); fwd2()  # noqa: E702
    per = (time.perf_counter() - t) / (g.n_fft - n0)
    g.n_fft = n0
    return per


def timed_run(overrides):
    s = Scene.default().with_overrides(overrides)
    t0 = time.perf_counter()
    m = ReducedModel(s)
    t1 = time.perf_counter()
    n0 = m.grid.n_fft
    la0 = os.getloadavg()[0]
    r = m.run()
    t2 = time.perf_counter()
    la1 = os.getloadavg()[0]
    snap = r.snapshots[-1]
    d = describe(snap.w, snap.x, snap.y, True)
    tf = fft_time(m)
    nfft = m.grid.n_fft - n0
    return m, snap, d, {"setup_s": t1 - t0, "relax_s": t2 - t1, "steps": snap.info["steps"],
                        "s_per_step": (t2 - t1) / max(snap.info["steps"], 1), "n_fft": nfft,
                        "fft_share": nfft * tf / (t2 - t1), "ffts_per_step": nfft / max(snap.info["steps"], 1),
                        "load_before": la0, "load_after": la1}


def part_a(out, ppws, accelerate):
    rows = []
    for ppw in ppws:
        m, snap, d, t = timed_run(["material.mu_ratio=10", "geometry.Lx=800", "geometry.Ly=800",
                                   "loading.eps_p=[0.08]", f"reduced.points_per_wavelength={ppw}",
                                   f"reduced.accelerate={'true' if accelerate else 'false'}"])
        row = {"ppw_requested": ppw, "ppw": m.wavelength / m.grid.dx, "nx": m.grid.nx, "ny": m.grid.ny,
               "accelerate": accelerate, **t, "total_s": t["setup_s"] + t["relax_s"], "stop": snap.info["stop"],
               "pattern": d["pattern"], "defects": d["defects"], "psi6": d["psi6"],
               "wavelength": d["wavelength"], "wavelength_theory": m.wavelength}
        rows.append(row)
        print("A " + "  ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()),
              file=sys.stderr, flush=True)
    with open(out / "reduced_bench_fig3c.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return rows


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
                                       f"reduced.rtol={rtol}"])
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


CHOICE = """## Default resolution: reduced.points_per_wavelength = 8

From the tables below (same noise field at every resolution): near onset (1.05 eps_c, rtol 1e-5)
the energy at 8 points per wavelength is within 2.7e-6 of the 24-point run (6 points: 2.8e-4, 10:
4e-9), with the same pattern and wavelength, while the tolerance itself leaves 2.8e-2 (rtol 1e-4 vs
1e-5); on the Fig. 3c scene 8, 10 and 12 points per wavelength give the identical run (775 steps,
391 defects, psi6 0.2125) in 43 / 57 / 96 s (load 5.6-6.1; bench_a_ppw8_10_12.log) and 31 / 50 s in
the run of table A.  Far above onset (1.5 eps_c) 8 points stay 10x inside the default tolerance but
differ at rtol 1e-5 (another metastable state); use 10 there.  Rationale in
wrinkletk/reduced/model.py.
"""


def _section(title, command, header, rows, fmt):
    """A markdown section: title, command, table (fmt(row) -> list of cells)."""
    lines = [f"## {title}", "", f"`{command}`", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(r)) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def write_markdown(out, rows_a, rows_b, command):
    """reduced_bench.md: the tables of this run (a part not run keeps its previous file section)."""
    parts = {}
    for name in ("fig3c", "error"):
        f = out / f"reduced_bench_{name}.md"
        parts[name] = f.read_text() if f.exists() else ""
    if rows_a:
        parts["fig3c"] = _section(
            "A. Fig. 3c scene (800 x 800 h, mu_ratio 10, eps_p 0.08, noise -> settled)", command,
            ["ppw", "grid", "steps", "FFTs/step", "ms/step", "FFT share", "total s", "pattern", "defects",
             "wavelength (theory)", "load avg before/after"], rows_a,
            lambda r: [f"{r['ppw']:.2f}", f"{r['nx']}x{r['ny']}", f"{r['steps']}", f"{r['ffts_per_step']:.1f}",
                       f"{r['s_per_step'] * 1e3:.1f}", f"{100 * r['fft_share']:.0f} %", f"{r['total_s']:.1f}",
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
            "shared with other jobs (load averages in the tables).\n\n" + CHOICE + "\n" + parts["fig3c"] + "\n" + parts["error"])
    (out / "reduced_bench.md").write_text(text)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="validation/report-full/reduced/bench")
    ap.add_argument("--ppw", default="8,10", help="part A resolutions")
    ap.add_argument("--no-accelerate", action="store_true", help="part A with the plain gradient flow")
    ap.add_argument("--ppw-b", default="6,8,10,12,16,24", help="part B resolutions (the finest is the reference)")
    ap.add_argument("--skip-a", action="store_true")
    ap.add_argument("--skip-b", action="store_true")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows_a = rows_b = None
    if not a.skip_a:
        rows_a = part_a(out, [float(x) for x in a.ppw.split(",")], not a.no_accelerate)
        for r in rows_a:
            print(f"Fig. 3c 800x800 h: {r['nx']}x{r['ny']} grid, {r['ppw']:.1f} points/wavelength, {r['steps']} steps, "
                  f"{r['total_s']:.1f} s total ({r['s_per_step'] * 1e3:.1f} ms/step, FFT share "
                  f"{100 * r['fft_share']:.0f} %), {r['pattern']}, {r['defects']} defects")
    if not a.skip_b:
        rows_b = part_b(out, [float(x) for x in a.ppw_b.split(",")], [1e-3, 1e-4, 1e-5])
        print(f"wrote {out / 'reduced_bench_error.csv'} and {out / 'reduced_bench_error.png'}")
    write_markdown(out, rows_a, rows_b, " ".join(sys.argv))


if __name__ == "__main__":
    main()
