"""Where the p-multigrid's coarse level should switch from the sparse LU to the Krylov (SA-CG) solve.

Benchmark (not a test) behind ``memory.coarse_lu_threshold`` (rollers and periodic).  The trade: the exact LU of the
Hex8 operator costs a factorisation at every rebuild of the hierarchy and cheap, iteration-free
coarse solves; SA-CG costs a cheap set-up and a few inner CG iterations per outer iteration.  For a
hierarchy that serves s solves,

    LU wins  <=>  t_factor + s t_solve(LU)  <  t_setup(SA) + s t_solve(SA-CG),

so the break-even count is s* = (t_factor - t_setup(SA)) / (t_solve(SA-CG) - t_solve(LU)) (infinite
when SA-CG solves are not slower).  The FE runs rebuild after ~4-6 solves (summary.json:
linear_solver setups / rebuilds), so LU pays where s* < ~5.

Matrices: the tangents of the FE model's own meshes (``FEModel(scene).build()``, the mesh defaults)
for L x L boxes at mu 10 and 1000, rollers and periodic, at 0.9 eps_c (the homogeneous state, SPD).
Right-hand side random, zero on the constraints; outer CG to rtol 1e-10 (the Newton tolerance's
linear solve).  The LU is SuperLU's symmetric mode (:func:`wrinkletk.fe.sparse_lu.symmetric_lu`);
the COLAMD factor time (the ordering before) is recorded beside it.  CPU seconds on one thread
(BLAS on one thread).  Writes fe_coarse_threshold.csv / .md / .png into ``--out``.

    NUMBA_NUM_THREADS=1 python validation/fe_coarse_threshold.py [--L 15 22.3613 30 40] [--mu 10 1000]
        [--boundary rollers periodic] [--set KEY=VALUE ...] [--tag T] [--out DIR]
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

from bench_common import scene_tangent, write_table_md
from wrinkletk.fe.linsolve import PMGSolver
from wrinkletk.fe.output import write_csv


def tangent(L: float, mu: float, boundary: str, factor: float = 0.9, overrides=()):
    """(model, tangent with identity constrained rows, constrained mask) at factor x eps_c."""
    return scene_tangent([f"geometry.Lx={L}", f"geometry.Ly={L}", f'fe.boundary="{boundary}"',
                          f"material.mu_ratio={mu}", *overrides], factor)


def run_case(m, A, fixed) -> dict:
    b = np.random.default_rng(1).standard_normal(A.shape[0])
    b[fixed] = 0.0
    row = {}
    for name, opts in [("lu", dict(coarse_direct_below=10**9)), ("sacg", dict(coarse_direct_below=0))]:
        s = PMGSolver(m.mesh, m.node_map, rtol=1e-10, maxiter=500, **opts)
        c0 = time.process_time()
        s.setup(A)
        c1 = time.process_time()
        s.solve(b)
        c2 = time.process_time()
        row |= {f"{name}_setup_s": round(c1 - c0, 3), f"{name}_solve_s": round(c2 - c1, 3),
                f"{name}_its": s.info["iterations"]}
        if name == "lu":
            Ac = s.pmg.Ac.tocsc()
            row["coarse_dof"] = Ac.shape[0]
            t0 = time.process_time()
            lu = spla.splu(Ac)
            row["colamd_factor_s"] = round(time.process_time() - t0, 3)
            row["colamd_fill"] = round((lu.L.nnz + lu.U.nnz) / Ac.nnz, 1)
            del lu
        else:
            row["inner_per_outer"] = round(s.pmg.coarse_iterations / max(s.info["iterations"], 1), 1)
    gain = row["sacg_solve_s"] - row["lu_solve_s"]
    row["break_even_solves"] = round((row["lu_setup_s"] - row["sacg_setup_s"]) / gain, 1) if gain > 0 else float("inf")
    row["load"] = round(os.getloadavg()[0], 2)
    return row


def plot(rows, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for (bnd, mu), mk in zip(sorted({(r["boundary"], r["mu"]) for r in rows}), "osD^v<>"):
        rr = sorted((r for r in rows if (r["boundary"], r["mu"]) == (bnd, mu)), key=lambda r: r["coarse_dof"])
        y = [min(r["break_even_solves"], 1e3) for r in rr]
        ax.loglog([r["coarse_dof"] for r in rr], y, marker=mk, label=f"{bnd}, mu {mu:g}")
    ax.axhline(5, color="0.5", ls="--", lw=1)
    ax.text(ax.get_xlim()[0], 5.5, "solves per hierarchy in the FE runs (~5)", fontsize=7, color="0.4")
    ax.set_xlabel("coarse (Hex8) DOF")
    ax.set_ylabel("break-even solves per hierarchy")
    ax.set_title("LU pays above the line, SA-CG below", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--L", type=float, nargs="+", default=[15.0, 22.3613, 30.0, 40.0])
    ap.add_argument("--mu", type=float, nargs="+", default=[10.0, 1000.0])
    ap.add_argument("--boundary", nargs="+", default=["rollers", "periodic"], choices=["rollers", "periodic"])
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="scene override for every case (e.g. fe.elements_per_wavelength=6)")
    ap.add_argument("--tag", default="")
    ap.add_argument("--out", default="validation/report/fe")
    a = ap.parse_args(argv)
    stem = "fe_coarse_threshold" + (f"_{a.tag}" if a.tag else "")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    with threadpool_limits(1, "blas"):
        for L in a.L:
            for mu in a.mu:
                for bnd in a.boundary:
                    m, A, fixed = tangent(L, mu, bnd, overrides=a.overrides)
                    r = {"L": L, "mu": mu, "boundary": bnd, "unknowns": A.shape[0]} | run_case(m, A, fixed)
                    rows.append(r)
                    print(r, flush=True)
                    write_csv(out / f"{stem}.csv", rows)
    cmd = "NUMBA_NUM_THREADS=1 python validation/fe_coarse_threshold.py " + " ".join(sys.argv[1:] if argv is None else argv)
    write_table_md(out / f"{stem}.md", "p-multigrid coarse level: sparse LU (symmetric mode) against SA-CG", cmd,
                   "The script's docstring gives the trade and the break-even count.  CPU seconds of one thread; "
                   "load average per row (a shared 2-core machine: upper bounds).", rows)
    plot(rows, out / f"{stem}.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
