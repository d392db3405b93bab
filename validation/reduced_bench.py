"""Benchmark of the reduced model (issue 3 item 8).  Timings are upper bounds: the 2 cores are shared.

A. The Fig. 3c scene (800 x 800 h, mu_ratio 10, eps_p 0.08, from 1 % h noise to a settled pattern,
   reduced.rtol) at several points per wavelength: grid, steps, wall time, time per step, FFT share
   (number of FFTs x the time of one FFT of that size, measured separately), pattern and defects.
B. Run time vs error on a 16 x 16 wavelength box at mu_ratio 10, eps_p = 1.05 eps_c, over
   resolution and tolerance: error of the relaxed wavelength against theory, energy relative to the
   finest run, run time.  (The onset itself does not depend on the resolution: the linear operator
   is exact for every resolved mode, see validation/reduced_onset.py; its error is that of the box's
   wave-number quantisation, reported as eps_grid/eps_c - 1.)

Writes reduced_bench_fig3c.csv, reduced_bench_error.csv and reduced_bench_error.png in --out.

    .venv/bin/python validation/reduced_bench.py --out validation/report-full/reduced/bench
"""

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

from wrinkletk.reduced.model import ReducedModel
from wrinkletk.results import describe
from wrinkletk.scene import Scene


def fft_time(grid, n=20):
    wh = grid.forward(np.random.default_rng(0).standard_normal((grid.ny, grid.nx)))
    t = time.perf_counter()
    for _ in range(n):
        grid.forward(grid.inverse(wh))
    return (time.perf_counter() - t) / (2 * n)


def timed_run(overrides):
    s = Scene.default().with_overrides(overrides)
    t0 = time.perf_counter()
    m = ReducedModel(s)
    t1 = time.perf_counter()
    n0 = m.grid.n_fft
    r = m.run()
    t2 = time.perf_counter()
    snap = r.snapshots[-1]
    d = describe(snap.w, snap.x, snap.y, True)
    tf = fft_time(m.grid)
    nfft = m.grid.n_fft - n0
    return m, snap, d, {"setup_s": t1 - t0, "relax_s": t2 - t1, "steps": snap.info["steps"],
                        "s_per_step": (t2 - t1) / max(snap.info["steps"], 1), "n_fft": nfft,
                        "fft_share": nfft * tf / (t2 - t1)}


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


def part_b(out, ppws, rtols):
    from wrinkletk.reduced import onset as onset_link
    from wrinkletk.reduced.measure import neutral_eps

    eps_c, k_c, _ = onset_link.onset(10.0, 20.0, math.inf, "expanded")
    lam = 2 * math.pi / k_c
    L = 16 * lam
    rows = []
    for ppw in ppws:
        for rtol in rtols:
            m, snap, d, t = timed_run(["material.mu_ratio=10", f"geometry.Lx={L}", f"geometry.Ly={L}",
                                       f"loading.eps_p=[{1.05 * eps_c}]", f"reduced.points_per_wavelength={ppw}",
                                       f"reduced.rtol={rtol}"])
            rows.append({"ppw": m.wavelength / m.grid.dx, "rtol": rtol, "nx": m.grid.nx, **t,
                         "energy": snap.energy, "wavelength": d["wavelength"], "pattern": d["pattern"],
                         "defects": d["defects"], "wavelength_err": d["wavelength"] / lam - 1})
            print("B " + "  ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                                   for k, v in rows[-1].items()), file=sys.stderr, flush=True)
    Eref = min(r["energy"] for r in rows if r["ppw"] == max(x["ppw"] for x in rows))
    for r in rows:
        r["energy_rel_err"] = r["energy"] / Eref - 1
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
    for rtol in rtols:
        rr = [r for r in rows if r["rtol"] == rtol]
        tt = [r["setup_s"] + r["relax_s"] for r in rr]
        ax[0].plot(tt, [abs(r["wavelength_err"]) for r in rr], "o-", label=f"rtol {rtol:g}")
        ax[1].plot(tt, [abs(r["energy_rel_err"]) + 1e-6 for r in rr], "o-", label=f"rtol {rtol:g}")
        for r, x in zip(rr, tt):
            ax[0].annotate(f"{r['ppw']:.0f}", (x, abs(r["wavelength_err"])), fontsize=7)
    ax[0].set_xlabel("run time (s)"); ax[0].set_ylabel("|wavelength / theory - 1|"); ax[0].legend(fontsize=8)
    ax[1].set_xlabel("run time (s)"); ax[1].set_ylabel("|E / E_finest - 1|"); ax[1].set_yscale("log")
    fig.suptitle("reduced model, mu_ratio 10, 16 x 16 wavelengths, 1.05 eps_c (labels: points per wavelength)",
                 fontsize=9)
    fig.savefig(out / "reduced_bench_error.png", dpi=110, bbox_inches="tight")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="validation/report-full/reduced/bench")
    ap.add_argument("--ppw", default="8,10", help="part A resolutions")
    ap.add_argument("--no-accelerate", action="store_true", help="part A with the plain gradient flow")
    ap.add_argument("--skip-a", action="store_true")
    ap.add_argument("--skip-b", action="store_true")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if not a.skip_a:
        for r in part_a(out, [float(x) for x in a.ppw.split(",")], not a.no_accelerate):
            print(f"Fig. 3c 800x800 h: {r['nx']}x{r['ny']} grid, {r['ppw']:.1f} points/wavelength, {r['steps']} steps, "
                  f"{r['total_s']:.1f} s total ({r['s_per_step'] * 1e3:.1f} ms/step, FFT share "
                  f"{100 * r['fft_share']:.0f} %), {r['pattern']}, {r['defects']} defects")
    if not a.skip_b:
        part_b(out, [6, 8, 12, 16], [1e-3, 1e-4])
        print(f"wrote {out / 'reduced_bench_error.csv'} and {out / 'reduced_bench_error.png'}")


if __name__ == "__main__":
    main()
