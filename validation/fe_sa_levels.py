"""The levels of pyamg's SA hierarchy on the p-multigrid's Hex8 coarse operator, against the memory
model's bound of the coarsest level (``wrinkletk.fe.memory.sa_coarsest_dof``).

For each box ``L:boundary`` (the default scene at ``--mu`` and ``--epw``, the tangent at 0.9 eps_c) it
builds ``PMultigrid(coarse_direct_below=0)`` (SA on the Hex8 level at any size) and records the DOF of
every SA level, the fraction kept by each aggregation and the bound.  The bound must be >= the
measured coarsest level (validation/report/fe/fe_at_scale.md, section 13).

    NUMBA_NUM_THREADS=1 python validation/fe_sa_levels.py 20:rollers 30:periodic 40:rollers 60:rollers

writes ``fe_sa_levels.csv`` / ``.md`` in ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from bench_common import scene_tangent, write_table_md
from wrinkletk.fe.bsr import BSROperator
from wrinkletk.fe.memory import sa_coarsest_dof
from wrinkletk.fe.multigrid import PMultigrid

HERE = Path(__file__).resolve().parent


def measure(L: float, boundary: str, mu: float, epw: float) -> dict:
    m, A, _ = scene_tangent([f"geometry.Lx={L}", f"geometry.Ly={L}", f'fe.boundary="{boundary}"',
                             f"fe.elements_per_wavelength={epw}", f"material.mu_ratio={mu}"])
    pm = PMultigrid(m.mesh, m.node_map, coarse_direct_below=0)
    pm.update(BSROperator(A))
    pm.build_coarse()
    sizes = [lv.A.shape[0] for lv in pm.ml.levels]
    return {"L": L, "boundary": boundary, "fine_dof": A.shape[0], "levels": " ".join(map(str, sizes)),
            "fractions": " ".join(f"{b / a:.4f}" for a, b in zip(sizes, sizes[1:])),
            "coarsest": sizes[-1], "bound": round(sa_coarsest_dof(sizes[0])), "holds": sizes[-1] <= sa_coarsest_dof(sizes[0])}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("boxes", nargs="+", help="L:boundary, e.g. 60:rollers 30:periodic")
    ap.add_argument("--mu", type=float, default=5.0)
    ap.add_argument("--epw", type=float, default=6.0)
    ap.add_argument("--out", default=str(HERE / "report" / "fe"))
    a = ap.parse_args(argv)
    rows = []
    for box in a.boxes:
        L, boundary = box.split(":")
        rows.append(measure(float(L), boundary, a.mu, a.epw))
        print(rows[-1], flush=True)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "fe_sa_levels.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    write_table_md(out / "fe_sa_levels.md", "SA levels of the p-MG coarse operator vs the memory model's bound",
                   "python validation/fe_sa_levels.py " + " ".join(sys.argv[1:] if argv is None else argv),
                   f"Default scene at mu {a.mu:g}, epw {a.epw:g}, tangent at 0.9 eps_c; pyamg max_coarse 500.", rows)
    return 0 if all(r["holds"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
