"""BLAS threads in the FE solvers: 1 vs 2 OpenBLAS threads on the same arrays, in one process.

Measures (wall-clock, best of ``--repeat``): a dot product of two float64 vectors of the
tangent's size, one sparse LU (SuperLU symmetric mode) factorisation and solve of a Hex20
bilayer tangent (:func:`fe_linear_solvers.tangent`: mu 5, 0.9 eps_c, rollers), one p-multigrid
CG solve (line smoother, exact coarse LU) to rtol 1e-10, each with the BLAS thread pools
limited by threadpoolctl to 1 and to 2 threads.  The machine's load average is recorded
before and after; run it idle AND under load (the result differs: see the report).  Writes
``fe_blas_threads.csv`` and ``.md`` into ``--out``.  The library's choice
(:data:`wrinkletk.threads.BLAS_THREADS`) comes from this table.

    NUMBA_NUM_THREADS=1 python validation/fe_blas_threads.py [--sizes 10 13] [--repeat 3] [--out validation/report/fe]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse.linalg as spla
from threadpoolctl import threadpool_limits

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fe_linear_solvers import tangent  # noqa: E402

from wrinkletk.fe.linsolve import PMGSolver  # noqa: E402
from wrinkletk.fe.output import atomic_write_text, write_csv  # noqa: E402


def best(fn, repeat):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def measure(n: int, threads: int, repeat: int) -> dict:
    m, A, fixed = tangent(n, 5.0)
    N = A.shape[0]
    rng = np.random.default_rng(0)
    x, y = rng.standard_normal(N), rng.standard_normal(N)
    b = rng.standard_normal(N)
    b[fixed] = 0.0
    C = A.tocsc()
    with threadpool_limits(limits=threads, user_api="blas"):
        dot = best(lambda: [float(x @ y) for _ in range(200)], repeat) / 200
        lu = [None]

        def factor():
            lu[0] = spla.splu(C, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.1, options={"SymmetricMode": True})
        t_fac = best(factor, max(1, repeat // 2))
        t_sol = best(lambda: lu[0].solve(b), repeat)
        s = PMGSolver(m, None, rtol=1e-10, krylov="cg", coarse_direct_below=10**7)
        s.setup(A)
        s.solve(b)  # compile + first factorisation of the coarse level
        t_pmg = best(lambda: s.solve(b), repeat)
    return {"dof": N, "blas_threads": threads, "dot_us": round(dot * 1e6, 2), "lu_factor_s": round(t_fac, 3),
            "lu_solve_s": round(t_sol, 4), "pmg_solve_s": round(t_pmg, 3), "pmg_iterations": s.info["iterations"],
            "load_avg": round(os.getloadavg()[0], 2)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 13])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default="validation/report/fe")
    ap.add_argument("--tag", default="")
    a = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    rows = [measure(n, t, a.repeat) for n in a.sizes for t in (1, 2)]
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    tag = f"_{a.tag}" if a.tag else ""
    write_csv(out / f"fe_blas_threads{tag}.csv", rows)
    keys = list(rows[0])
    md = [f"# BLAS threads in the FE solvers{(' (' + a.tag + ')') if a.tag else ''}", "",
          f"Command: `NUMBA_NUM_THREADS=1 python validation/fe_blas_threads.py {' '.join(sys.argv[1:] if argv is None else argv)}`",
          f"Machine: {os.cpu_count()} cores; load average at start {load0:.2f} (per row: at its end).", "",
          "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    md += ["| " + " | ".join(str(r[k]) for k in keys) + " |" for r in rows]
    atomic_write_text(out / f"fe_blas_threads{tag}.md", "\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
