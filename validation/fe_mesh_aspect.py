"""The substrate's largest element aspect (``fe.max_aspect``) against the p-multigrid's cost.

Benchmark (not a test) behind the default of ``fe.max_aspect``.  A graded substrate with layers up to
``max_aspect`` x the in-plane element size has fewer unknowns, but tall Hex20 elements couple the
in-plane directions strongly, which neither the vertical line relaxation nor the Hex20 -> Hex8 level
(no in-plane coarsening) removes: the outer CG count grows.  Measured per mesh: unknowns, mesh
shape, outer CG iterations to rtol 1e-10 on the tangent at 0.9 eps_c (random right-hand side),
and the CPU seconds of the model's build with one assembly, one solver set-up and that solve (one thread, BLAS on one
thread).  The accuracy side (a finer substrate is at least as accurate) is in
validation/report/fe/fe_mesh_defaults.md.

Scenes (``--cases``): ``cell`` the 2-wavelength periodic cell of the default scene (mu 10),
``cell1000`` the same at mu 1000, ``fig4`` a 40 h x 40 h box on rollers at mu 5 with 6 elements per
wavelength (the mesh of the Fig. 4 benchmarks).  Writes fe_mesh_aspect.csv / .md / .png into ``--out``.

    NUMBA_NUM_THREADS=1 python validation/fe_mesh_aspect.py [--aspects 2 3 4 8] [--cases cell cell1000 fig4]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from bench_common import scene_tangent, write_table_md
from wrinkletk.fe.linsolve import PMGSolver
from wrinkletk.fe.output import write_csv

CELL = ["geometry.Lx=22.3613", "geometry.Ly=22.3613", 'fe.boundary="periodic"']
CASES = {"cell": CELL, "cell1000": CELL + ["material.mu_ratio=1000"],
         "fig4": ["geometry.Lx=40", "geometry.Ly=40", 'fe.boundary="rollers"', "material.mu_ratio=5",
                  "fe.elements_per_wavelength=6"]}


def measure(overrides: list[str]) -> dict:
    c0 = time.process_time()
    m, A, fixed = scene_tangent(overrides)  # one assembly (and the build, not timed apart)
    c1 = time.process_time()
    b = np.random.default_rng(1).standard_normal(A.shape[0])
    b[fixed] = 0.0
    s = PMGSolver.for_mesh(m.mesh, m.node_map, None, maxiter=1000)
    c2 = time.process_time()
    s.setup(A)
    c3 = time.process_time()
    s.solve(b)
    c4 = time.process_time()
    sz = m.size
    return {"unknowns": A.shape[0], "shape": f"{sz['nx']}x{sz['ny']}x{sz['nz']}", "coarse": s.info["coarse"],
            "its": s.info["iterations"], "build_assemble_s": round(c1 - c0, 2), "setup_s": round(c3 - c2, 2),
            "solve_s": round(c4 - c3, 2), "per_iteration_ms": round(1e3 * (c4 - c3) / max(1, s.info["iterations"]), 1),
            "load": round(os.getloadavg()[0], 2)}


def plot(rows, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for case in dict.fromkeys(r["case"] for r in rows):
        rr = [r for r in rows if r["case"] == case]
        axes[0].plot([r["max_aspect"] for r in rr], [r["its"] for r in rr], "o-", label=case)
        axes[1].plot([r["max_aspect"] for r in rr], [r["solve_s"] for r in rr], "o-", label=case)
    axes[0].set_ylabel("outer CG iterations (rtol 1e-10)")
    axes[1].set_ylabel("solve CPU s")
    for ax in axes:
        ax.set_xlabel("fe.max_aspect")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--aspects", type=float, nargs="+", default=[2.0, 3.0, 4.0, 8.0])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--out", default="validation/report/fe")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    with threadpool_limits(1, "blas"):
        for case in a.cases:
            for asp in a.aspects:
                r = {"case": case, "max_aspect": asp} | measure(CASES[case] + [f"fe.max_aspect={asp}"])
                rows.append(r)
                print(r, flush=True)
                write_csv(out / "fe_mesh_aspect.csv", rows)
    cmd = "NUMBA_NUM_THREADS=1 python validation/fe_mesh_aspect.py " + " ".join(sys.argv[1:] if argv is None else argv)
    write_table_md(out / "fe_mesh_aspect.md", "Substrate element aspect against the p-multigrid's cost", cmd,
                   "Script docstring: scenes and what is measured.  CPU seconds of one thread, load average per "
                   "row (a shared 2-core machine: upper bounds).", rows)
    plot(rows, out / "fe_mesh_aspect.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
