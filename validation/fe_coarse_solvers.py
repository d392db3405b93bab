"""Coarse level of the p-multigrid: Krylov iterations vs size, modulus ratio, mesh grading and state.

Benchmark for issue 16 item 1 (not a test).  Matrices: Hex20 bilayer tangents of the homogeneous
confined state (:func:`tangent`: n x n columns of dx = 2 h, 3 film layers, depth 12 h, substrate
graded by ``--grading`` with layers up to ``--max-aspect`` x dx thick, rollers, 1 % noise) at
``--eps`` x eps_c of the exact theory: 0.9 (SPD, below the onset) and, with ``--shifted``, 1.1
(indefinite: the default "auto" path, CG then MINRES with the cycle of the shifted operator).
Right-hand side random, zero on the constraints.  Krylov rtol 1e-10, the FE model's Newton
tolerance (``PMGSolver.for_mesh``).

Preconditioners (one cycle of :class:`wrinkletk.fe.multigrid.PMultigrid`, fine smoother
Chebyshev(3) of the relaxation ``--smoothers``: "line" (default) or "node"):

- ``lu``: the Hex8 level solved exactly (sparse LU; skipped above ``--lu-max`` coarse DOF);
- ``sa``: one V-cycle of smoothed aggregation (rigid-body modes) on the Hex8 level, its finest
  smoother the line relaxation (a fixed linear preconditioner);
- ``sa-cg``: CG on the Hex8 level with that SA cycle to rtol 0.1 (the library default above the
  LU threshold; the outer CG flexible).

Recorded: DOF, coarse DOF, outer Krylov iterations and method (" (no convergence)" if the solve
stopped at its iteration limit: the row is kept, the benchmark goes on), inner (coarse CG) iterations per
outer iteration, set-up and solve CPU seconds (one thread; BLAS on one thread), the machine's
load.  Writes fe_coarse_solvers.csv / .md / .png into ``--out``.

    NUMBA_NUM_THREADS=1 python validation/fe_coarse_solvers.py [--sizes 8 13 19 29 41] [--mu 5 100 1000]
        [--coarse lu sa sa-cg] [--smoothers line] [--degrees 3] [--grading 1.3] [--max-aspect 1] [--shifted] [--out DIR]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from bench_common import write_table_md
from wrinkletk import theory
from wrinkletk.errors import SolverError
from wrinkletk.fe import assembly as fa
from wrinkletk.fe import bcs
from wrinkletk.fe import elements as el
from wrinkletk.fe import mesh as fm
from wrinkletk.fe.linsolve import PMGSolver
from wrinkletk.fe.output import write_csv
from wrinkletk.fe.states import homogeneous_displacement

COARSE = {"lu": dict(coarse_direct_below=10**9), "sa": dict(coarse_krylov=False), "sa-cg": {}}


def tangent(n: int, mu_ratio: float, factor: float, grading: float, max_aspect: float, dx: float = 2.0,
            depth: float = 12.0):
    """(mesh, tangent with identity constrained rows, constrained DOFs) of the homogeneous state."""
    m = fm.box_mesh(dx * n, dx * n, depth, n, n, element="hex20", film_layers=3, grading=grading,
                    max_aspect=max_aspect, noise=0.01, seed=0)
    asm = fa.Assembler(m, el.element_rule("hex20"))
    eps = factor * theory.onset(mu_ratio).eps_c
    asm.set_layers(mu_f=mu_ratio, eps_p=eps)
    asm.assemble(homogeneous_displacement(m, theory.homogeneous_state(eps, mu_ratio).l))
    fixed = bcs.roller_dofs(m)
    bcs.apply_dirichlet(asm.indptr, asm.indices, asm.data, bcs.fixed_mask(asm.n_dof, fixed))
    return m, asm.matrix(), fixed


def run_case(m, A, fixed, coarse: str, smoother: str, degree: int = 3) -> dict:
    b = np.random.default_rng(1).standard_normal(A.shape[0])
    b[fixed] = 0.0
    s = PMGSolver(m, None, rtol=1e-10, maxiter=3000, smoother=smoother, degree=degree, **COARSE[coarse])
    c0 = time.process_time()
    s.setup(A)
    c1 = time.process_time()
    converged = True
    try:
        s.solve(b)
    except SolverError:  # a case that does not converge is a result, not the end of the benchmark
        converged = False
    c2 = time.process_time()
    its = s.info["iterations"]
    return {"coarse": coarse, "smoother": smoother, "degree": degree, "coarse_dof": s.info["coarse_dof"],
            "method": s.info["method"] + ("" if converged else " (no convergence)"),
            "iterations": its, "inner_per_outer": round(s.pmg.coarse_iterations / max(its, 1), 1),
            "sigma": round(float(s.sigma), 4), "setup_cpu_s": round(c1 - c0, 2), "solve_cpu_s": round(c2 - c1, 2),
            "load": round(os.getloadavg()[0], 2)}


def plot(rows, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for key in sorted({(r["coarse"], r["smoother"], r["mu"], r["eps"]) for r in rows}):
        rr = sorted((r for r in rows if (r["coarse"], r["smoother"], r["mu"], r["eps"]) == key), key=lambda r: r["dof"])
        ax.plot([r["dof"] for r in rr], [r["iterations"] for r in rr], "o-", label=f"{key[0]} {key[1]} mu {key[2]:g} {key[3]:g} eps_c")
    ax.axhline(30, color="k", lw=0.8, ls="--")
    ax.set_xscale("log")
    ax.set_xlabel("DOF")
    ax.set_ylabel("Krylov iterations (rtol 1e-10)")
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[8, 13, 19, 29])
    ap.add_argument("--mu", type=float, nargs="+", default=[5.0, 100.0, 1000.0])
    ap.add_argument("--coarse", nargs="+", default=["lu", "sa", "sa-cg"], choices=list(COARSE))
    ap.add_argument("--smoothers", nargs="+", default=["line"])
    ap.add_argument("--eps", type=float, nargs="+", default=[0.9])
    ap.add_argument("--grading", type=float, default=1.3)
    ap.add_argument("--max-aspect", type=float, default=1.0)
    ap.add_argument("--lu-max", type=int, default=40_000, help="skip the exact coarse solve above this many coarse DOF")
    ap.add_argument("--out", default="validation/report/fe")
    ap.add_argument("--degrees", type=int, nargs="+", default=[3], help="Chebyshev degrees of the fine smoother")
    ap.add_argument("--tag", default="")
    a = ap.parse_args(argv)
    rows = []
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = "fe_coarse_solvers" + (f"_{a.tag}" if a.tag else "")
    with threadpool_limits(1, "blas"):
        for n in a.sizes:
            for mu in a.mu:
                for eps in a.eps:
                    t0 = time.perf_counter()
                    m, A, fixed = tangent(n, mu, eps, a.grading, a.max_aspect)
                    ta = time.perf_counter() - t0
                    for sm in a.smoothers:
                        for c in a.coarse:
                            if c == "lu" and 3 * int(np.count_nonzero((m.lattice % 2 == 0).all(axis=1))) > a.lu_max:
                                continue
                            for deg in a.degrees:
                                r = {"dof": A.shape[0], "mu": mu, "eps": eps, "grading": a.grading,
                                     "max_aspect": a.max_aspect, "tangent_s": round(ta, 1)} | run_case(m, A, fixed, c, sm, deg)
                                rows.append(r)
                                print(r, flush=True)
                                write_csv(out / f"{stem}.csv", rows)
    cmd = "NUMBA_NUM_THREADS=1 python validation/fe_coarse_solvers.py " + " ".join(sys.argv[1:] if argv is None else argv)
    write_table_md(out / f"{stem}.md", "p-multigrid coarse level: Krylov iterations vs size and modulus ratio", cmd,
                   "Script docstring: matrices, preconditioners.  CPU seconds of one thread on a shared "
                   "2-core machine (load average per row): upper bounds.", rows)
    plot(rows, out / f"{stem}.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
