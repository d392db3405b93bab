"""PETSc GAMG vs PETSc + p-multigrid shell PC vs the library's PMGSolver on the same Hex20 tangents.

Matrices: :func:`fe_linear_solvers.tangent` (homogeneous confined state at 0.9 eps_c, graded
Hex20 bilayer, 3 film layers, dx = 2 h, depth 12 h, rollers), n x n columns, mu_f/mu_s from
``--mu``.  Right-hand side random, zero on the constraints; every solver to rtol 1e-10 (true
relative residual), from zero, one ``setup`` + one ``solve``.  Solvers:

- ``petsc-gamg``: PETScSolver(pc="gamg"), KSP CG + GAMG (wrinkletk's GAMG defaults);
- ``petsc-pmg``: PETScSolver.for_mesh(pc="pmg"): KSP CG + the PMultigrid cycle as a PCPYTHON
  shell, coarse Hex8 level by LU below memory.PMG_COARSE_DIRECT_BELOW coarse DOF, else the fixed
  SA V-cycle (``fixed()``);
- ``lib-pmg``: PMGSolver.for_mesh (the library's flexible CG; LU or CG + SA on the Hex8 level);
- with ``--sa`` the Hex8 level forced to SA at every size: ``petsc-pmg-fixed-sa`` (KSP CG, fixed
  SA V-cycle), ``petsc-pmg-fcg-sa`` (KSPFCG, the variable Krylov coarse solve, ``flexible=True``)
  and ``lib-pmg-sa-cg`` (PMGSolver, flexible CG with the Krylov coarse solve).

Recorded: DOF, iterations, set-up and solve CPU time (time.process_time of this process), error
against the first solver's solution, 1-min load average.  Findings: validation/report/fe/fe_petsc_pmg.md.

    NUMBA_NUM_THREADS=1 python validation/fe_petsc_pmg.py [--sizes 8 14 22] [--mu 5 1000] [--sa]
        [--solvers petsc-gamg petsc-pmg lib-pmg] --out DIR
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_common import write_table_md  # noqa: E402
from fe_linear_solvers import tangent  # noqa: E402  (the Hex20 bilayer tangent of the solver benchmark)

from wrinkletk.fe.linsolve import PMGSolver  # noqa: E402
from wrinkletk.fe.output import write_csv  # noqa: E402
from wrinkletk.fe.petsc_solver import PETScSolver  # noqa: E402

RTOL = 1e-10
SA = {"coarse_direct_below": 0}
SOLVERS = {
    "petsc-gamg": lambda m: PETScSolver(m.X, rtol=RTOL, krylov="cg", maxiter=1500),
    "petsc-pmg": lambda m: PETScSolver.for_mesh(m, None, m.X, pc="pmg", rtol=RTOL, krylov="cg"),
    "lib-pmg": lambda m: PMGSolver.for_mesh(m, None, m.X, rtol=RTOL, krylov="cg"),
    "petsc-pmg-fixed-sa": lambda m: PETScSolver.for_mesh(m, None, m.X, pc="pmg", pmg_options=SA, rtol=RTOL,
                                                         krylov="cg"),
    "petsc-pmg-fcg-sa": lambda m: PETScSolver.for_mesh(m, None, m.X, pc="pmg", pmg_options=SA, rtol=RTOL,
                                                       krylov="cg", flexible=True),
    "lib-pmg-sa-cg": lambda m: PMGSolver.for_mesh(m, None, m.X, rtol=RTOL, krylov="cg", **SA),
}


def run(name: str, m, A, b) -> tuple[dict, np.ndarray]:
    s = SOLVERS[name](m)
    c0 = time.process_time()
    s.setup(A)
    c1 = time.process_time()
    try:
        x, ok = s.solve(b), True
    except Exception as exc:  # a solver that does not converge is a measured row, not a crash
        x, ok = None, False
        print(f"{name}: {exc}", flush=True)
    c2 = time.process_time()
    pmg = getattr(s, "pmg", None)
    row = {"solver": name, "iterations": s.info.get("iterations", ""), "converged": ok,
           "coarse": s.info.get("coarse", ""), "coarse_dof": s.info.get("coarse_dof", ""),
           "inner_coarse_iterations": pmg.coarse_iterations if pmg is not None else "",
           "setup_cpu_s": round(c1 - c0, 2), "solve_cpu_s": round(c2 - c1, 2),
           "cpu_per_iteration_s": round((c2 - c1) / max(1, int(s.info.get("iterations", 1) or 1)), 4)}
    if getattr(s, "ksp", None) is not None:
        s.ksp.destroy()
        s.ksp = None
    return row, x


def write_report(rows: list[dict], out: Path, argv) -> None:
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "fe_petsc_pmg.csv", rows)
    write_table_md(out / "fe_petsc_pmg.md", "PETSc GAMG vs PETSc + p-multigrid shell PC vs library PMGSolver",
                   "NUMBA_NUM_THREADS=1 python validation/fe_petsc_pmg.py " + " ".join(argv or []),
                   "Hex20 bilayer tangent at 0.9 eps_c (validation/fe_linear_solvers.py `tangent`), rollers, CG rtol "
                   "1e-10.  CPU times of the process (2 shared cores); 1-min load average per row.", rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[8, 14, 22])
    ap.add_argument("--mu", type=float, nargs="+", default=[5.0, 1000.0])
    ap.add_argument("--solvers", nargs="+", default=["petsc-gamg", "petsc-pmg", "lib-pmg"], choices=list(SOLVERS))
    ap.add_argument("--sa", action="store_true", help="add the solvers with the Hex8 level forced to SA")
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    argv = sys.argv[1:] if argv is None else argv
    names = list(a.solvers) + (["petsc-pmg-fixed-sa", "petsc-pmg-fcg-sa", "lib-pmg-sa-cg"] if a.sa else [])
    rows = []
    for n in a.sizes:
        for mu in a.mu:
            m, A, fixed = tangent(n, mu)
            b = np.random.default_rng(1).standard_normal(A.shape[0])
            b[fixed] = 0.0
            x_ref = None
            for name in names:
                row, x = run(name, m, A, b)
                if x_ref is None and x is not None:
                    x_ref = x
                err = np.linalg.norm(x - x_ref) / np.linalg.norm(x_ref) if x is not None else np.nan
                row = {"n": n, "dof": A.shape[0], "mu_ratio": mu} | row | {
                    "diff_vs_first": f"{err:.1e}", "load_avg_1min": round(os.getloadavg()[0], 2)}
                rows.append(row)
                print(row, flush=True)
                write_report(rows, Path(a.out), argv)  # after every row: a killed run keeps its table
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
