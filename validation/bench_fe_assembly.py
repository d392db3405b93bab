"""Assembly throughput of the FE solver (issue 5, item 3/9): us per element and DOF/s.

Sweeps mesh sizes for every element rule (hex8, hex8fbar, hex20 = C3D20 27-point, hex20r),
timing one energy + residual + tangent pass and one residual-only pass
(wrinkletk.fe.benchmark.assembly_benchmark), and writes ``bench_fe_assembly.csv`` and
``bench_fe_assembly.md`` to --out (default ./wrinkletk-out-bench, git-ignored).  Run:

    .venv/bin/python validation/bench_fe_assembly.py [--out DIR] [--sizes 2000,20000,80000]

On a machine shared with other jobs the figures are upper bounds; the load average is
recorded in the report.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
from pathlib import Path

from wrinkletk.fe.benchmark import assembly_benchmark


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="wrinkletk-out-bench")
    ap.add_argument("--sizes", default="2000,20000,80000", help="approximate element counts (hex8)")
    ap.add_argument("--hex20-factor", type=float, default=0.25,
                    help="hex20 meshes get this fraction of the hex8 element count (similar DOF)")
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for n in [int(s) for s in a.sizes.split(",")]:
        for rule in ("hex8", "hex8fbar", "hex20", "hex20r"):
            ne = n if rule.startswith("hex8") else max(8, int(n * a.hex20_factor))
            d = assembly_benchmark(rule, ne, repeats=a.repeats)
            d["loadavg_1min"] = os.getloadavg()[0]
            rows.append(d)
            print(f"{rule:9s} el={d['elements']:7d} dof={d['dof']:8d} tangent {d['tangent_us_per_element']:7.1f} us/el "
                  f"{d['tangent_dof_per_s']:9.3g} DOF/s  residual {d['residual_us_per_element']:6.1f} us/el "
                  f"(load {d['loadavg_1min']:.1f})", flush=True)
    with open(out / "bench_fe_assembly.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = ["# FE assembly throughput", "",
             f"Command: `{' '.join([os.path.basename(sys.executable), *sys.argv])}`; "
             f"{rows[0]['threads']} Numba threads, {os.cpu_count()} cores; wall-clock minimum of "
             f"{a.repeats} runs; shared machine, so upper bounds (1-min load average per row).", "",
             "| rule | qp | elements | DOF | tangent us/el | elements/s | DOF/s | residual us/el | nnz/row | matrix MiB | load |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for d in rows:
        lines.append(f"| {d['element']} | {d['quadrature_points']} | {d['elements']} | {d['dof']} | "
                     f"{d['tangent_us_per_element']:.1f} | {d['tangent_elements_per_s']:.3g} | "
                     f"{d['tangent_dof_per_s']:.3g} | {d['residual_us_per_element']:.1f} | {d['nnz_per_row']:.1f} | "
                     f"{d['matrix_MiB']:.1f} | {d['loadavg_1min']:.1f} |")
    (out / "bench_fe_assembly.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {out / 'bench_fe_assembly.csv'} and {out / 'bench_fe_assembly.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
