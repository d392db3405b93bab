"""Why the first increment past the onset fails: lambda_min of the tangent at the increments' predictors.

Benchmark for issue 16 (not a test).  The Fig. 4-like scene of bench_fe_fig4.py (mu 5, rollers, 1 %
noise; ``--L`` h, ``--epw`` elements per wavelength, ``--max-increment`` 0.2) runs with
``fe.well_posed = false`` until its first failed increment, whose checkpoint holds the state u_n it
started from (eps_n = the onset) and the viscous damping c.  At the predictors
u_n + u_hom(eps) - u_hom(eps_n) of increments to the loads ``--to`` (default: the failed attempt's
load and its cut-backs), the lowest eigenvalues of the pencil (K_ff, M*_ff) (scipy ``eigsh``,
shift-invert about -0.3, the free DOFs) against the viscous shift c/dt:

    -lambda_min dt / c > 1:  K + (c/dt) M* indefinite, the implicit-Euler step ill posed
                              (wrinkletk/fe/stabilize.py, equation (3)).

Writes fe_well_posed_<tag>.csv / .md into ``--out``.  The direct eigen-solve limits it to small
boxes (L = 20 h: 31k DOF, about a minute).

    NUMBA_NUM_THREADS=1 python validation/fe_well_posed.py [--L 20] [--epw 6] [--out validation/report/fe]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import scipy.sparse.linalg as sla

from bench_common import write_table_md
from bench_fe_fig4 import parser as bench_parser
from bench_fe_fig4 import scene_for
from wrinkletk.fe.checkpoint import read_checkpoint
from wrinkletk.fe.model import FEModel
from wrinkletk.fe.output import write_csv


class _Stop(Exception):
    pass


def failed_start(scene, out: Path):
    """Run ``scene`` until its first failed increment; (meta, u) of the checkpoint written then."""
    def progress(msg):
        if "failed" in msg and "checkpoint written" in msg:
            raise _Stop

    try:
        FEModel(scene, progress=progress).run(out)
    except _Stop:
        return read_checkpoint(out / "checkpoint.npz")
    raise SystemExit("fe_well_posed: the run had no failed increment (nothing to explain)")


def lowest(model, t: float, u, free, M, k: int = 4) -> np.ndarray:
    """The k lowest eigenvalues of (K_ff, M*_ff) at (t, u)."""
    lp = model.load(t)
    model.asm.set_layers(**lp.layer)
    model.asm.assemble(np.asarray(u).reshape(-1, 3), tangent=True)
    K = model.asm.matrix().tocsr()[free][:, free]
    return np.sort(sla.eigsh(K, k=k, M=M, sigma=-0.3, which="LM", return_eigenvectors=False))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--L", type=float, default=20.0)
    ap.add_argument("--epw", type=float, default=6.0)
    ap.add_argument("--max-increment", type=float, default=0.2)
    ap.add_argument("--to", type=float, nargs="*", default=None,
                    help="end loads of the increments (default: the failed one, its half and its quarter)")
    ap.add_argument("--out", default="validation/report/fe")
    ap.add_argument("--tag", default="")
    a = ap.parse_args(argv)
    bench = bench_parser().parse_args(["--L", str(a.L), "--epw", str(a.epw), "--eps", "0.13",
                                       "--max-increment", str(a.max_increment), "--well-posed", "0"])
    scene = scene_for(bench).with_overrides(["output.plots=false", "output.fields=false"])
    with tempfile.TemporaryDirectory() as tmp:
        meta, u = failed_start(scene, Path(tmp) / "run")
    t0, c = float(meta["t"]), float(meta["stab"]["c"])
    failed = [h for h in meta["history"] if h.get("kind") == "increment" and not h.get("ok")][-1]
    t_fail = float(failed["t_to"])
    targets = a.to or [t_fail, t0 + 0.5 * (t_fail - t0), t0 + 0.25 * (t_fail - t0)]
    model = FEModel(scene, progress=lambda s: None)
    model.build()
    free = np.ones(model.asm.n_dof, bool)
    free[model.fixed] = False
    M = model.asm.bsr(model.asm.mass_data()).tobsr().tocsr()[free][:, free]
    rows = [{"eps_to": t0, "dt": 0.0, "c_over_dt": "", "lambda_min": lowest(model, t0, u, free, M)[0],
             "lambda_4": "", "ratio": "", "note": "the start u_n (at the onset)"}]
    u_hom0 = model.load(t0).u_hom
    for t in targets:
        pred = u + (model.load(t).u_hom - u_hom0)
        lam = lowest(model, t, pred, free, M)
        s = c / (t - t0)
        rows.append({"eps_to": t, "dt": t - t0, "c_over_dt": s, "lambda_min": lam[0], "lambda_4": lam[-1],
                     "ratio": -lam[0] / s, "note": "failed (no convergence)" if t == t_fail else ""})
        print(f"predictor eps {t:.6g}: lambda {lam}, c/dt {s:.4g}, -lambda_min dt / c = {-lam[0] / s:.3g}", flush=True)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    name = f"fe_well_posed{'_' + a.tag if a.tag else ''}"
    write_csv(out / f"{name}.csv", rows)
    write_table_md(out / f"{name}.md", f"lambda_min at the predictors past the onset (L = {a.L} h, epw {a.epw})",
                   "python validation/fe_well_posed.py " + " ".join(sys.argv[1:] if argv is None else argv),
                   f"c = {c:.4g}; ratio = -lambda_min dt / c (> 1: K + (c/dt) M* indefinite, the step ill posed); "
                   f"load average {os.getloadavg()[0]:.2f}", rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
