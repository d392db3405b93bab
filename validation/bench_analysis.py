"""Benchmark of wrinkletk.analysis.analyze on large hexagonal fields (issue 4, item 7).

Builds periodic three-wave hexagonal fields with about 1e3..1e5 lattice sites (12 pixels per
wavelength, a few penta-hepta dipoles and 10% noise), times analyze() end to end and per
stage, checks the counts against the known answer, prints a table and writes a CSV.

    python validation/bench_analysis.py [--out DIR] [--sites 1000,10000,100000] [--repeat 1]
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import time
from pathlib import Path

import numpy as np
from scipy import ndimage as ndi

from wrinkletk.analysis import analyze, check_grid, synthetic as S
from wrinkletk.analysis.order import euler_profile, stripe_order
from wrinkletk.analysis.peaks import find_sites
from wrinkletk.analysis.spectrum import spectrum
from wrinkletk.analysis.voronoi import tessellate

LAM = 10.0
A = 2 * LAM / np.sqrt(3)


def field(target_sites: int, seed: int = 0):
    """A commensurate hexagonal field with about target_sites sites and 4 dipoles (8 5-7 pairs)."""
    n2 = max(3, int(round(np.sqrt(target_sites / (2 * np.sqrt(3))))))
    n1 = max(3, int(round(target_sites / (2 * n2))))
    Lx, Ly = n1 * A, n2 * np.sqrt(3) * A
    rng = np.random.default_rng(seed)
    wind = []
    for k in range(4):
        x0, y0 = (0.1 + 0.2 * k) * Lx, rng.uniform(0.2, 0.8) * Ly
        wind += [(x0, y0, (1, -1, 0)), (x0 + 3 * A, y0 + A, (-1, 1, 0))]
    w, x, y = S.hexagons(n1, n2, LAM, windings=wind, noise=0.1, seed=seed)
    return w, x, y, 2 * n1 * n2


def stages(w, x, y):
    """Time the stages separately (same calls as analyze)."""
    t = {}
    c = time.perf_counter()
    f, g = check_grid(w, x, y, True)
    s = spectrum(f, g)
    t["spectrum"] = time.perf_counter() - c
    c = time.perf_counter()
    fs = ndi.gaussian_filter(f - f.mean(), (s.wavelength / 8 / g.dy, s.wavelength / 8 / g.dx), mode="wrap")
    pts, _ = find_sites(fs, g, 0.4 * s.wavelength)
    t["smooth+peaks"] = time.perf_counter() - c
    c = time.perf_counter()
    tessellate(pts, (g.x0, g.y0, g.Lx, g.Ly), True)
    t["voronoi"] = time.perf_counter() - c
    c = time.perf_counter()
    stripe_order(fs, g, s.wavelength)
    euler_profile(fs, g, s.wavelength)
    t["stripe+euler"] = time.perf_counter() - c
    return t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="wrinkletk-out-bench-analysis", help="output folder for the CSV")
    ap.add_argument("--sites", default="1000,10000,100000", help="comma-separated target site counts")
    ap.add_argument("--repeat", type=int, default=1, help="repeats per size (the best time is kept)")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    print(f"# analyze() benchmark: {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cpus, numpy {np.__version__}")
    print(f"{'sites':>8} {'grid':>11} {'total_s':>8} {'spectrum':>8} {'peaks':>8} {'voronoi':>8} "
          f"{'order':>8} {'sites/s':>9}  counts check")
    for target in (int(v) for v in args.sites.split(",")):
        w, x, y, n_perfect = field(target)
        best = np.inf
        for _ in range(args.repeat):
            c = time.perf_counter()
            a = analyze(w, x, y)
            best = min(best, time.perf_counter() - c)
        st = stages(w, x, y)
        ok = (a.counts["5"], a.counts["7"], a.euler_sum, a.pattern) == (8, 8, 0, "hexagons")
        row = {"target_sites": target, "n_sites": a.n_sites, "n_perfect": n_perfect,
               "nx": w.shape[1], "ny": w.shape[0], "total_s": round(best, 4),
               **{f"{k}_s": round(v, 4) for k, v in st.items()},
               "sites_per_s": round(a.n_sites / best), "n5": a.counts["5"], "n7": a.counts["7"],
               "euler_sum": a.euler_sum, "psi6": round(a.psi6, 5), "pattern": a.pattern,
               "counts_ok": ok}
        rows.append(row)
        print(f"{a.n_sites:>8} {w.shape[1]:>5}x{w.shape[0]:<5} {best:>8.3f} {st['spectrum']:>8.3f} "
              f"{st['smooth+peaks']:>8.3f} {st['voronoi']:>8.3f} {st['stripe+euler']:>8.3f} "
              f"{a.n_sites / best:>9.0f}  5:{a.counts['5']} 7:{a.counts['7']} sum={a.euler_sum} "
              f"{a.pattern} {'ok' if ok else 'MISMATCH'}")
    path = out / "bench_analysis.csv"
    with path.open("w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=list(rows[0]))
        wr.writeheader()
        wr.writerows(rows)
    print(f"# wrote {path}")
    return 0 if all(r["counts_ok"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
