"""The p-multigrid's coarse operator P^T (A + sigma M_f) P: scipy's sparse products (the code before
fe/galerkin.py, kept here as the peer) against the fused pass of :class:`wrinkletk.fe.galerkin.GalerkinProduct`,
side by side in one process on the Fig. 4-like boxes of bench_fe_fig4.py.

For each box: the tangent at 1.1 eps_c (the homogeneous state, rollers), then each way ``--repeat`` times
(the fastest kept): wall time, the peak of the traced allocations (tracemalloc: numpy's buffers, which
holds the products' temporaries) and the largest entry of the difference (relative to max |A_c|).  The
shifted case (sigma > 0: past the onset) adds the metric sigma P^T M_f P (three scalar products before).
Writes ``fe_galerkin_<tag>.csv`` / ``.md`` in ``--report``.

    NUMBA_NUM_THREADS=2 python validation/fe_galerkin_bench.py --L 20 60 --tag L20_60
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import scipy.sparse as sp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "validation"))

from bench_fe_fig4 import parser as bench_parser  # noqa: E402
from bench_fe_fig4 import scene_for  # noqa: E402

from wrinkletk.fe.bcs import apply_dirichlet, fixed_mask  # noqa: E402
from wrinkletk.fe.bsr import BSROperator, ShiftedView, shift_parts  # noqa: E402
from wrinkletk.fe.model import FEModel  # noqa: E402


def scipy_galerkin(pmg, A) -> sp.bsr_matrix:
    """The coarse operator as PMultigrid.build_coarse formed it before fe/galerkin.py: BSR products
    R_b (A P_b), the metric as three scalar products P_c^T D_c M D_c P_c, then (A_c + A_c^T) / 2."""
    Pb = pmg.P.tobsr(blocksize=(3, 3))
    Rb = Pb.T.tobsr(blocksize=(3, 3))
    base, sigma, Mf = shift_parts(A)
    Ac = (Rb @ (base.A @ Pb)).tobsr(blocksize=(3, 3))
    if sigma != 0.0:
        nb = Mf.shape[0] // 3
        M = sp.csr_matrix((Mf.m, Mf.indices, Mf.indptr), shape=(nb, nb))
        f = np.ones((nb, 3)) if Mf.f is None else Mf.f.reshape(-1, 3)
        rows, cols, vals = [], [], []
        for c in range(3):
            Pc = pmg.P[c::3, c::3]
            Dc = sp.diags(f[:, c])
            Gc = (Pc.T @ (Dc @ M @ Dc) @ Pc).tocoo()
            rows.append(3 * Gc.row + c)
            cols.append(3 * Gc.col + c)
            vals.append(Gc.data)
        n = pmg.P.shape[1]
        G = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
        Ac = (Ac + sigma * G.tobsr(blocksize=(3, 3))).tobsr(blocksize=(3, 3))
    return (0.5 * (Ac + Ac.T)).tobsr(blocksize=(3, 3))


def measure(fn, repeat: int):
    """(result, fastest wall s, peak traced bytes of the first call)."""
    tracemalloc.start()
    out = fn()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    best = np.inf
    for _ in range(repeat):
        del out
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, best, peak


def case(L: float, epw: float, sigma_rel: float, repeat: int) -> dict:
    # the Fig. 4-like scene of bench_fe_fig4.py with its defaults (the mesh: grading 1.3, aspect 2)
    a = bench_parser().parse_args(["--L", str(L), "--epw", str(epw), "--eps", "0.13", "--max-increment", "0.2"])
    model = FEModel(scene_for(a), progress=lambda s: None)
    model.build()
    asm, s = model.asm, model.solver
    lp = model.load(1.1 * model.onset.eps_c)
    asm.set_layers(**lp.layer)
    asm.assemble(np.asarray(lp.u_hom), tangent=True)
    mask = fixed_mask(asm.n_dof, model.fixed)
    apply_dirichlet(asm.indptr, asm.indices, asm.data, mask)
    A = BSROperator(asm.matrix())
    if sigma_rel:
        Mf = asm.bsr(asm.mass_data()).masked((~mask).astype(float))
        A = ShiftedView(A, sigma_rel * float(np.median(np.abs(asm.matrix().diagonal()))), Mf)
    pmg = s.pmg
    pmg.update(A)
    base, sigma, Mf = shift_parts(A)
    old, t_old, m_old = measure(lambda: scipy_galerkin(pmg, A), repeat)
    new, t_new, m_new = measure(lambda: pmg.galerkin(base.data, sigma, Mf), repeat)
    err = abs(old.tocsr() - new.tocsr()).max() / abs(old).max()
    return {"L_h": L, "dof": asm.n_dof, "fine_blocks": asm.indices.size, "coarse_dof": new.shape[0],
            "coarse_blocks": new.indices.size, "sigma": f"{sigma:.3g}",
            "threads": int(os.environ.get("NUMBA_NUM_THREADS", "0") or 0),
            "scipy_s": round(t_old, 3), "fused_s": round(t_new, 3), "speed-up": round(t_old / t_new, 1),
            "scipy_peak_MiB": round(m_old / 2**20, 1), "fused_peak_MiB": round(m_new / 2**20, 1),
            "fused_Ac_MiB": round((new.data.nbytes + new.indices.nbytes + new.indptr.nbytes) / 2**20, 1),
            "max_rel_diff": f"{err:.1e}"}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--L", type=float, nargs="+", default=[20.0, 60.0])
    ap.add_argument("--epw", type=float, default=6.0)
    ap.add_argument("--sigma", type=float, nargs="+", default=[0.0, 1e-3],
                    help="shifts of the metric, relative to the median diagonal of A (0: not shifted)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--report", default=str(ROOT / "validation" / "report" / "fe"))
    ap.add_argument("--tag", default="L20_60")
    a = ap.parse_args(argv)
    rows = []
    for L in a.L:
        for sg in a.sigma:
            r = case(L, a.epw, sg, a.repeat)
            print(r, flush=True)
            rows.append(r)
    rep = Path(a.report)
    rep.mkdir(parents=True, exist_ok=True)
    with open(rep / f"fe_galerkin_{a.tag}.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    keys = list(rows[0])
    md = [f"# Galerkin coarse operator: scipy's sparse products vs the fused pass ({a.tag})", "",
          "    NUMBA_NUM_THREADS=" + os.environ.get("NUMBA_NUM_THREADS", "")
          + " python validation/fe_galerkin_bench.py " + " ".join(sys.argv[1:]), "",
          f"load average at the end: {os.getloadavg()[0]:.2f}", "",
          "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    md += ["| " + " | ".join(str(r[k]) for k in keys) + " |" for r in rows]
    (rep / f"fe_galerkin_{a.tag}.md").write_text("\n".join(md) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
