"""Benchmark of wrinkletk.analysis.analyze on large hexagonal fields (issue 4, item 7).

Builds periodic three-wave hexagonal fields with about 1e3..1e5 lattice sites (8 and 12
pixels per wavelength, four penta-hepta dipoles = eight 5-7 pairs, 10% noise), times
analyze() end to end (best of --repeat) and per stage, checks the counts against the known
answer, prints a table and writes a CSV.

    python validation/bench_analysis.py [--out DIR] [--sites 1000,10000,100000] [--px 8,12] [--repeat 1]
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import time
from pathlib import Path

import numpy as np

from wrinkletk.analysis import analyze, synthetic as S

LAM = 10.0
A = 2 * LAM / np.sqrt(3)


def field(target_sites: int, px: float = 12.0, seed: int = 0):
    """A commensurate hexagonal field with about target_sites sites and 4 dipoles (8 5-7 pairs)."""
    n2 = max(3, int(round(np.sqrt(target_sites / (2 * np.sqrt(3))))))
    n1 = max(3, int(round(target_sites / (2 * n2))))
    Lx, Ly = n1 * A, n2 * np.sqrt(3) * A
    rng = np.random.default_rng(seed)
    wind = []
    for k in range(4):
        x0, y0 = (0.1 + 0.2 * k) * Lx, rng.uniform(0.2, 0.8) * Ly
        wind += [(x0, y0, (1, -1, 0)), (x0 + 3 * A, y0 + A, (-1, 1, 0))]
    w, x, y = S.hexagons(n1, n2, LAM, px=px, windings=wind, noise=0.1, seed=seed)
    return w, x, y, 2 * n1 * n2


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="wrinkletk-out-bench-analysis", help="output folder for the CSV")
    ap.add_argument("--sites", default="1000,10000,100000", help="comma-separated target site counts")
    ap.add_argument("--px", default="8,12", help="comma-separated pixels per wavelength")
    ap.add_argument("--repeat", type=int, default=1, help="repeats per size (the best time is kept)")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    print("# stage seconds from Analysis.timings of the last run; load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cpus (other jobs inflate the times)")
    print(f"# analyze() benchmark: {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cpus, numpy {np.__version__}")
    print(f"{'px/lam':>6} {'sites':>8} {'grid':>11} {'total_s':>8} {'spectrum':>8} {'peaks':>8} {'voronoi':>8} "
          f"{'order':>8} {'defects':>8} {'sites/s':>9}  counts check")
    cases = [(float(p), int(v)) for p in args.px.split(",") for v in args.sites.split(",")]
    for px, target in cases:
        w, x, y, n_perfect = field(target, px)
        best = np.inf
        for _ in range(args.repeat):
            c = time.perf_counter()
            a = analyze(w, x, y)
            best = min(best, time.perf_counter() - c)
        st = a.timings
        ok = (a.counts["5"], a.counts["7"], a.euler_sum, a.pattern) == (8, 8, 0, "hexagons")
        row = {"px_per_wavelength": px, "target_sites": target, "n_sites": a.n_sites, "n_perfect": n_perfect,
               "nx": w.shape[1], "ny": w.shape[0], "total_s": round(best, 4),
               **{f"{k}_s": round(v, 4) for k, v in st.items()},
               "sites_per_s": round(a.n_sites / best), "n5": a.counts["5"], "n7": a.counts["7"],
               "euler_sum": a.euler_sum, "psi6": round(a.psi6, 5), "pattern": a.pattern,
               "counts_ok": ok, "load_avg_1min": round(os.getloadavg()[0], 2)}
        rows.append(row)
        print(f"{px:>6g} {a.n_sites:>8} {w.shape[1]:>5}x{w.shape[0]:<5} {best:>8.3f} {st['spectrum']:>8.3f} "
              f"{st['peaks']:>8.3f} {st['voronoi']:>8.3f} {st['order']:>8.3f} {st['defects']:>8.3f} "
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
