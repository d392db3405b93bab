"""Threads in the fine-level kernels of the p-multigrid: BSR product and line solves, serial vs parallel.

The BSR(3) product (``bsr.BSROperator``) and the line solves of the line smoother (``lines.LineBlocks``)
use Numba's parallel kernels from ``bsr.PARALLEL_MATVEC_DOF`` unknowns up (``bsr.threaded``).
This benchmark times both kernels of the default scene's tangent (mu 10, rollers, box side ``--L`` h) with the serial and the parallel kernel (``--threads`` Numba threads), best of
``--repeat`` batches of ``--batch`` calls, and records the load average: the threshold is a
trade-off between an idle machine (threads pay) and an oversubscribed one (a descheduled thread
stalls every parallel region), so run it on an idle machine and once under load.

    python validation/fe_parallel_kernels.py --L 20,40,60 --out validation/report/fe

writes ``fe_parallel_kernels.csv`` / ``.md`` in ``--out`` (``--tag`` appended to the names).
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
from pathlib import Path

import numba
import numpy as np

from bench_common import scene_tangent, write_table_md
from wrinkletk.fe import bsr, lines
from wrinkletk.fe.smoothers import LineBlockJacobi

HERE = Path(__file__).resolve().parent


def best_time(fn, batch: int, repeat: int) -> float:
    """Best over ``repeat`` batches of the mean seconds per call."""
    fn()
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(batch):
            fn()
        best = min(best, (time.perf_counter() - t0) / batch)
    return best


def measure(L: float, threads: int, batch: int, repeat: int) -> dict:
    m, A, _ = scene_tangent([f"geometry.Lx={L}", f"geometry.Ly={L}"])
    op = bsr.BSROperator(A)
    x = np.random.default_rng(0).standard_normal(A.shape[0])
    y = np.empty_like(x)
    relax = LineBlockJacobi(op, LineBlockJacobi.structure(m.mesh, m.node_map))
    blocks = relax.blocks
    load0 = os.getloadavg()[0]
    out = {"L": L, "unknowns": A.shape[0], "blocks": int(op.indices.size)}
    for name, par in (("serial", False), ("parallel", True)):
        numba.set_num_threads(threads if par else 1)
        op.parallel = par
        blocks._solve = lines._line_solve_par if par else lines._line_solve
        out[f"matvec_ms_{name}"] = round(1e3 * best_time(lambda: op.matvec(x, y), batch, repeat), 3)
        out[f"line_solve_ms_{name}"] = round(1e3 * best_time(lambda: blocks.solve(x), batch, repeat), 3)
    out["matvec_speedup"] = round(out["matvec_ms_serial"] / out["matvec_ms_parallel"], 2)
    out["line_solve_speedup"] = round(out["line_solve_ms_serial"] / out["line_solve_ms_parallel"], 2)
    out["threads"] = threads
    out["load_start"], out["load_end"] = round(load0, 2), round(os.getloadavg()[0], 2)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--L", default="20,40,60", help="box sides (h), comma separated")
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--batch", type=int, default=20)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--tag", default="")
    ap.add_argument("--out", default=str(HERE / "report" / "fe"))
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for L in (float(v) for v in a.L.split(",")):
        rows.append(measure(L, a.threads, a.batch, a.repeat))
        print(rows[-1], flush=True)
    name = "fe_parallel_kernels" + (f"_{a.tag}" if a.tag else "")
    with open(out / f"{name}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    write_table_md(out / f"{name}.md", "Serial vs parallel fine-level kernels (BSR product, line solves)",
                   "python validation/fe_parallel_kernels.py " + " ".join(argv if argv is not None else sys.argv[1:]),
                   f"Best of {a.repeat} batches of {a.batch} calls, ms per call; {a.threads} Numba threads in the "
                   "parallel kernels; the load average at the start and end of each row.", rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
