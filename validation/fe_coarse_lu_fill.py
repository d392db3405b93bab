"""Fill of the p-multigrid's coarse LU (SuperLU symmetric mode) on the default meshes, for the memory model.

For each box side L (h), side boundary and modulus ratio (``--mu``, default 10 and 1000), the
default scene (the default mesh rules) is built as a run builds it, its tangent at 0.9 eps_c (SPD) is handed to a
p-multigrid solver whose coarse level is always factorised (``coarse_direct_below`` 10^9), and the
coarse factor's nonzeros (SuperLU's count, ``PMultigrid.coarse_nnz_lu``) are recorded next to the
COLAMD law of :func:`wrinkletk.fe.memory.lu_fill` (Hex8, x LU_FILL_PERIODIC on a periodic box), the
bound the memory model used for this factor.  ``--bytes``: the coarse factor is then computed once more
alone (the solver's released first) and its resident bytes per nonzero recorded, kept and at the peak
of the factorisation (VmRSS / VmHWM): the constant ``memory.LU_BYTES_PER_NNZ_COARSE``.  The envelope c n^p of the measured fills (n the
coarse DOF) is fitted per boundary over all rows and printed: the constants of
``memory.LU_FILL_SYM_COARSE``.

    python validation/fe_coarse_lu_fill.py --L 15,22.3613,30,40 --mu 10,1000 --out validation/report/fe

writes ``fe_coarse_lu_fill.csv`` / ``.md`` in ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import gc
import os
import sys
import time
from pathlib import Path

import numpy as np

from bench_common import scene_tangent, write_table_md
from wrinkletk.fe import memory
from wrinkletk.fe.linsolve import PMGSolver
from wrinkletk.fe.sparse_lu import symmetric_lu

HERE = Path(__file__).resolve().parent


def lu_bytes(Ac) -> tuple[float, float]:
    """Resident bytes per nonzero of the symmetric-mode LU of Ac: (kept after, peak during)."""
    from fe_memory import reset_peak, rss

    gc.collect()
    reset_peak()
    r0, _ = rss()
    lu = symmetric_lu(Ac)
    r1, hwm = rss()
    return round((r1 - r0) / lu.nnz, 2), round((hwm - r0) / lu.nnz, 2)


def measure(L: float, boundary: str, mu: float, with_bytes: bool = False) -> dict:
    m, A, _ = scene_tangent([f"geometry.Lx={L}", f"geometry.Ly={L}", f'fe.boundary="{boundary}"',
                             f"material.mu_ratio={mu}"])
    s = PMGSolver.for_mesh(m.mesh, m.node_map, None, coarse_direct_below=10**9)
    t0 = time.perf_counter()
    s.setup(A)
    setup = time.perf_counter() - t0
    p = s.pmg
    nc = p.Ac.shape[0]
    law = memory.lu_fill(nc, boundary == "periodic", npe=8)
    kept = peak = ""
    if with_bytes:
        p._lu = None
        kept, peak = lu_bytes(p.Ac)
    return {"L": L, "boundary": boundary, "mu": mu, "unknowns": A.shape[0], "coarse_dof": nc,
            "nnz_Ac": int(p.Ac.nnz), "nnz_LU": p.coarse_nnz_lu, "fill": round(p.coarse_nnz_lu / p.Ac.nnz, 2),
            "colamd_law": int(law), "nnz_over_law": round(p.coarse_nnz_lu / law, 3), "setup_s": round(setup, 2),
            "lu_kept_B_per_nnz": kept, "lu_peak_B_per_nnz": peak, "load": round(os.getloadavg()[0], 2)}


def envelope(rows: list[dict]) -> tuple[float, float]:
    """c, p of the smallest c n^p above every measured fill, p from the least-squares fit of log nnz."""
    n = np.array([r["coarse_dof"] for r in rows], float)
    z = np.array([r["nnz_LU"] for r in rows], float)
    p = float(np.polyfit(np.log(n), np.log(z), 1)[0]) if len(rows) > 1 else 5.0 / 3.0
    c = float(np.max(z / n**p))
    return c, p


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--L", default="15,22.3613,30,40", help="box sides (h), comma separated")
    ap.add_argument("--boundaries", default="rollers,periodic")
    ap.add_argument("--mu", default="10,1000", help="modulus ratios, comma separated")
    ap.add_argument("--out", default=str(HERE / "report" / "fe"))
    ap.add_argument("--bytes", action="store_true", help="also the resident bytes per nonzero of the coarse LU")
    ap.add_argument("--from-csv", default="", help="comma-separated CSVs of earlier runs: table and envelopes from their rows")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = [] if not a.from_csv else [{k: (v if k == "boundary" or v == "" else float(v)) for k, v in r.items()}
                                      for f in a.from_csv.split(",") for r in csv.DictReader(open(f))]
    for mu in ([] if a.from_csv else [float(x) for x in a.mu.split(",")]):
        for b in a.boundaries.split(","):
            for L in (float(x) for x in a.L.split(",")):
                r = measure(L, b, mu, a.bytes)
                print(r, flush=True)
                rows.append(r)
    with open(out / "fe_coarse_lu_fill.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    notes = []
    for b in a.boundaries.split(","):
        c, p = envelope([r for r in rows if r["boundary"] == b])
        notes.append(f"{b}: nnz(L + U) <= {c:.3g} n^{p:.3f} (n coarse DOF)")
        print(notes[-1])
    write_table_md(out / "fe_coarse_lu_fill.md", "Coarse LU fill (symmetric mode) on the default meshes",
                   "python validation/fe_coarse_lu_fill.py " + " ".join(sys.argv[1:] if argv is None else argv),
                   "Envelopes: " + "; ".join(notes) + ".", rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
