"""Linear solvers on Hex20 bilayer tangents: iterations and time per solve (benchmark, not a test).

Matrices: the tangent of the homogeneous confined state at 0.9 x the theory eps_c
(prestressed, still positive definite) on graded Hex20 bilayer boxes (3 film layers, substrate
layers x1.3 downwards up to the in-plane spacing, rollers on sides and bottom), mu_ratio 10
and 100, in-plane spacing dx = 2 h, depth 12 h, n x n columns.  Right-hand side: random, zero
on the constraints; CG to rtol 1e-8 (relative 2-norm).  Solvers (wrinkletk.fe.linsolve):

- direct: SuperLU (COLAMD), set-up = factorisation;
- sa: CG + pyamg SA with 6 rigid-body modes on the Hex20 matrix itself;
- pmg: CG + p-multigrid Hex20 -> Hex8 (Galerkin), SA below, Chebyshev(3)/block Jacobi;
- pmg-lu: the same with a sparse LU of the Hex8 coarse operator (two-level exact coarse).

The error column is ||x - x_direct|| / ||x_direct||.  Times are wall-clock on a 2-core
machine shared with other jobs: upper bounds; the load average is printed with them.

    .venv/bin/python validation/fe_linear_solvers.py [--sizes 6 10 14] [--out validation/report/fe]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from bench_common import write_table_md
from wrinkletk import theory
from wrinkletk.fe import assembly as fa
from wrinkletk.fe import bcs
from wrinkletk.fe import elements as el
from wrinkletk.fe import mesh as fm
from wrinkletk.fe.linsolve import AMGSolver, DirectSolver, PMGSolver
from wrinkletk.fe.output import write_csv
from wrinkletk.fe.states import homogeneous_displacement


def tangent(n: int, mu_ratio: float, dx: float = 2.0, depth: float = 12.0):
    rule = el.element_rule("hex20")
    m = fm.box_mesh(dx * n, dx * n, depth, n, n, element="hex20", film_layers=3, grading=1.3, max_aspect=1.0,
                    noise=0.01, seed=0)
    asm = fa.Assembler(m, rule)
    eps = 0.9 * theory.onset(mu_ratio).eps_c
    asm.set_layers(mu_f=mu_ratio, eps_p=eps)
    l = theory.homogeneous_state(eps, mu_ratio).l
    asm.assemble(homogeneous_displacement(m, l))
    fixed = bcs.roller_dofs(m)
    bcs.apply_dirichlet(asm.indptr, asm.indices, asm.data, bcs.fixed_mask(asm.n_dof, fixed))
    return m, asm.matrix(), fixed


def write_report(rows: list[dict], out: Path, argv) -> None:
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "fe_linear_solvers.csv", rows)
    write_table_md(out / "fe_linear_solvers.md", "Linear solvers on Hex20 bilayer tangents",
                   ".venv/bin/python validation/fe_linear_solvers.py " + " ".join(argv or []),
                   "Homogeneous state at 0.9 eps_c, graded Hex20 bilayer, dx = 2 h, depth 12 h, rollers, CG rtol "
                   "1e-8.  Wall-clock on 2 shared cores (upper bounds); 1-min load average per row.", rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[6, 10, 14])
    ap.add_argument("--mu", type=float, nargs="+", default=[10.0, 100.0])
    ap.add_argument("--direct-max-dof", type=int, default=80_000)
    ap.add_argument("--out", default="validation/report/fe")
    a = ap.parse_args(argv)
    argv = sys.argv[1:] if argv is None else argv
    rows = []
    for mu in a.mu:
        for n in a.sizes:
            m, A, fixed = tangent(n, mu)
            b = np.random.default_rng(1).standard_normal(A.shape[0])
            b[fixed] = 0.0
            x_ref = None
            solvers = []
            if A.shape[0] <= a.direct_max_dof:
                solvers.append(("direct", DirectSolver))
            solvers += [("sa", lambda: AMGSolver(m.X, rtol=1e-8, krylov="cg")),
                        ("pmg", lambda: PMGSolver(m, rtol=1e-8, krylov="cg")),
                        ("pmg-lu", lambda: PMGSolver(m, rtol=1e-8, krylov="cg", coarse_direct_below=10**9))]
            for name, make in solvers:
                s = make()
                t0 = time.perf_counter()
                s.setup(A)
                t1 = time.perf_counter()
                x = s.solve(b)
                t2 = time.perf_counter()
                if name == "direct":
                    x_ref = x
                err = float(np.linalg.norm(x - x_ref) / np.linalg.norm(x_ref)) if x_ref is not None else np.nan
                row = {"mu_ratio": mu, "n": n, "dof": A.shape[0], "solver": name,
                       "iterations": s.info.get("iterations", 1), "setup_s": round(t1 - t0, 3),
                       "solve_s": round(t2 - t1, 3), "s_per_iteration": round((t2 - t1) / max(1, s.info.get("iterations", 1)), 4),
                       "coarse_dof": s.info.get("coarse_dof", ""), "levels": s.info.get("levels", ""),
                       "error_vs_direct": f"{err:.1e}", "load_avg_1min": round(os.getloadavg()[0], 2)}
                rows.append(row)
                print(row, flush=True)
                write_report(rows, Path(a.out), argv)  # after every row: a killed run keeps its table
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
