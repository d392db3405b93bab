"""Benchmark of wrinkletk.analysis.analyze on large hexagonal fields (issue 4, item 7).

Builds periodic three-wave hexagonal fields with about 1e3..1e5 lattice sites (8 and 12
pixels per wavelength, four penta-hepta dipoles = eight 5-7 pairs, 10% noise), times
analyze() end to end (best of --repeat) and per stage, checks the counts against the known
answer, prints a table and writes a CSV.

    python validation/bench_analysis.py [--out DIR] [--sites 1000,10000,100000] [--px 8,12] [--repeat 1]
                                        [--cases]

``--cases`` first analyses the synthetic cases of tests/test_analysis_*.py and prints their
counts, psi6 and pattern (analysis_cases.csv).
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


def write_csv(path: Path, rows: list[dict]) -> None:
    with path.open("w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=list(rows[0]))
        wr.writeheader()
        wr.writerows(rows)
    print(f"# wrote {path}")


def synthetic_cases():
    """The synthetic fields of the tests with their known answers (name, (w, x, y), periodic, expected)."""
    a = A
    Lx, Ly = 24 * a, 14 * np.sqrt(3) * a
    d1 = [(0.3 * Lx, 0.4 * Ly, (1, -1, 0)), (0.3 * Lx + 3 * a, 0.4 * Ly + a, (-1, 1, 0))]
    d2 = d1 + [(0.6 * Lx, 0.75 * Ly, (0, 1, -1)), (0.6 * Lx + 3 * a, 0.75 * Ly, (0, -1, 1))]
    yield "hexagons (bumps)", S.hexagons(), True, "hexagons, 672 x 6"
    yield "hexagons (dimples) + noise 0.3", S.hexagons(sign=-1, noise=0.3, seed=3), True, "hexagons, 672 x 6"
    yield "hexagons, 1 PHD dipole", S.hexagons(windings=d1), True, "5:2 7:2"
    yield "hexagons, 1 PHD dipole + noise 0.3", S.hexagons(windings=d1, noise=0.3, seed=5), True, "5:2 7:2"
    yield "hexagons, 2 PHD dipoles + noise 0.3", S.hexagons(windings=d2, noise=0.3, seed=7), True, "5:4 7:4"
    yield "hexagons, bounded crop + noise 0.2", S.hexagons(box=(230.3, 201.7), noise=0.2, seed=1), False, \
        "hexagons, interior all 6"
    yield "hexagons, bounded, 1 PHD", S.hexagons(box=(230.3, 201.7), windings=[(115.0, 100.0, (1, -1, 0))]), \
        False, "5:1 7:1"
    yield "SH hexagon polycrystal", S.swift_hohenberg(n=192, r=0.1, g=1.0, steps=150, seed=2), True, \
        "hexagons, sum(6-n) = 0"
    yield "stripes 30 deg + noise 0.3", S.stripes(noise=0.3, seed=1), True, "stripes"
    yield "squares + noise 0.3", S.squares(noise=0.3, seed=2), True, "squares, 576 x 4"
    yield "herringbone 30 deg + noise 0.3", S.herringbone(noise=0.3, seed=3), True, "herringbone"
    yield "herringbone 45 deg + noise 0.2", S.herringbone(beta_deg=45, n_zigzag=4, noise=0.2, seed=8), True, \
        "herringbone"
    yield "SH labyrinth", S.swift_hohenberg(n=192, r=0.3, g=0.0, steps=150, seed=4), True, "labyrinth"
    w, x, y = S.hexagons()
    X, _ = np.meshgrid(x, y)
    ramp = 0.5 * (1 + np.tanh((X - (x[-1] + x[1]) / 2) / 5))
    yield "hexagons | stripes", (w * (1 - ramp) + 1.5 * np.cos(2 * np.pi * X / LAM) * ramp, x, y), True, "mixed"
    yield "white noise", (np.random.default_rng(1).standard_normal((128, 128)), None, None), True, "flat"


def run_cases(out: Path) -> None:
    rows = []
    print(f"{'case':38} {'expected':26} {'pattern':11} {'lambda':>7} {'sites':>5} {'cells':>5} "
          f"{'n4':>4} {'n5':>4} {'n6':>4} {'n7':>4} {'n8':>4} {'sum':>4} {'psi6':>6} {'psi6loc':>7} {'psi4':>6}")
    for name, (w, x, y), periodic, expected in synthetic_cases():
        a = analyze(w, x, y, periodic=periodic)
        c = a.counts
        r = {"case": name, "expected": expected, "pattern": a.pattern, "wavelength": round(a.wavelength, 4),
             "n_sites": a.n_sites, "n_cells": a.n_cells, **{f"n{k}": v for k, v in c.items()},
             "euler_sum": a.euler_sum, "psi6": round(a.psi6, 4), "psi6_local": round(a.psi6_local, 4),
             "psi4": round(a.psi4, 4), "dislocations": a.dislocations}
        rows.append(r)
        print(f"{name:38} {expected:26} {a.pattern:11} {a.wavelength:7.3f} {a.n_sites:5d} {a.n_cells:5d} "
              f"{c['4']:4d} {c['5']:4d} {c['6']:4d} {c['7']:4d} {c['8']:4d} {a.euler_sum:4d} "
              f"{a.psi6:6.3f} {a.psi6_local:7.3f} {a.psi4:6.3f}")
    write_csv(out / "analysis_cases.csv", rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="wrinkletk-out-bench-analysis", help="output folder for the CSV")
    ap.add_argument("--sites", default="1000,10000,100000", help="comma-separated target site counts")
    ap.add_argument("--px", default="8,12", help="comma-separated pixels per wavelength")
    ap.add_argument("--cases", action="store_true",
                    help="also analyse the synthetic test cases and print/write their counts")
    ap.add_argument("--repeat", type=int, default=1, help="repeats per size (the best time is kept)")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.cases:
        run_cases(out)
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
    write_csv(out / "bench_analysis.csv", rows)
    return 0 if all(r["counts_ok"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
