"""The sparse LU of the FE tangent on the default meshes: fill, time and peak memory vs DOF
(issue 16, items 2 and 5; the memory model is wrinkletk/fe/memory.py, its report
validation/report/fe/fe_memory.md).

Case ``bc:L[:order]``: the default scene (the mesh keys of wrinkletk/scene.py) with
material.mu_ratio ``--mu`` (default 10), an L x L h box (``L`` in theory wavelengths of that mu),
``fe.boundary`` = ``bc`` (periodic or rollers), the direct solver, ordering ``order`` = sym
(SuperLU's symmetric mode, the FE model's default) or colamd (scipy's default).  Each case runs in
its own process under ``/usr/bin/time -v``: FEModel(scene).build(), the static tangent of the flat
state at 1.1 eps_c (indefinite), then two Newton-like rounds (re-assembly, set-up, solve: the
second factorisation runs while the first factor is alive, as in a Newton run).  Recorded: DOF
(after the periodic identification), the box shape, nnz(L + U), the wall time of each
factorisation + solve, the peak RSS (``Maximum resident set size``), the estimate of
:func:`wrinkletk.fe.memory.memory_estimate` and the fill law :func:`wrinkletk.fe.memory.lu_fill`.

    NUMBA_NUM_THREADS=1 python validation/fe_mesh_direct.py --cases periodic:0.6,rollers:0.6,periodic:1 --csv /tmp/d.csv
    python validation/fe_mesh_direct.py --merge /tmp/d.csv [...]     # markdown table

Times: wall clock on the shared 2-core machine (indicative; `uptime` is recorded with each case).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve()


def case_scene(bc: str, L_lam: float, mu: float):
    from wrinkletk import theory
    from wrinkletk.scene import Scene

    lam = theory.onset(mu).wavelength
    L = round(L_lam * lam, 6)
    return Scene.default().with_overrides([
        f"material.mu_ratio={mu}", f"geometry.Lx={L}", f"geometry.Ly={L}", f"fe.boundary='{bc}'",
        "fe.solver='direct'", "loading.eps_p=[0.05]", "output.plots=false"])


def run_one(case: str, mu: float) -> dict:
    """Two set-up + solve rounds of the case (module docstring) in this process."""
    import numpy as np

    from wrinkletk.fe.bcs import apply_dirichlet, fixed_mask
    from wrinkletk.fe.memory import lu_fill
    from wrinkletk.fe.model import FEModel

    bc, L_lam, *rest = case.split(":")
    order = rest[0] if rest else "sym"
    model = FEModel(case_scene(bc, float(L_lam), mu), progress=lambda s: None)
    model.build()
    s, asm = model.solver, model.asm
    if order == "colamd":
        s.symmetric = False
    lp = model.load(1.1 * model.onset.eps_c)
    mask = fixed_mask(asm.n_dof, model.fixed)
    b = np.random.default_rng(0).standard_normal(asm.n_dof)
    b[model.fixed] = 0.0
    out = {"case": case, "bc": bc, "L_lam": float(L_lam), "order": order, "mu_ratio": mu,
           "dof": int(asm.n_dof), "mesh_dof": 3 * int(model.size["nodes"]),
           "shape": "x".join(str(model.size[k]) for k in ("nx", "ny", "nz"))}
    for r in (1, 2):
        asm.set_layers(**lp.layer)
        asm.assemble(np.asarray(lp.u_hom), tangent=True)
        apply_dirichlet(asm.indptr, asm.indices, asm.data, mask)
        t0 = time.perf_counter()
        s.setup(asm.matrix())
        x = s.solve(b)
        out[f"factor_solve_s{r}"] = round(time.perf_counter() - t0, 2)
    A = asm.matrix()
    out["residual"] = float(np.linalg.norm(A @ x - b) / np.linalg.norm(b))
    out["nnz_LU"] = int(s.info["nnz_LU"])
    sz = model.size
    out["fill_law"] = float(lu_fill(out["mesh_dof"], bc == "periodic", 20, (sz["nx"], sz["ny"], sz["nz"]),
                                    symmetric=order == "sym"))
    out["estimate"] = int(model.memory["total"])
    out["solver_part"] = int(model.memory["solver"])
    return out


def run_case(case: str, mu: float) -> dict:
    """run_one in a fresh process under /usr/bin/time -v; adds its peak RSS and wall time."""
    env = dict(os.environ, NUMBA_NUM_THREADS=os.environ.get("NUMBA_NUM_THREADS", "1"))
    up = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    p = subprocess.run(["/usr/bin/time", "-v", sys.executable, str(HERE), "--one", case, "--mu", str(mu)],
                       capture_output=True, text=True, env=env)
    if p.returncode != 0:
        raise RuntimeError(f"{case}: {p.stderr[-2000:]}")
    d = json.loads(p.stdout.strip().splitlines()[-1])
    d["peak_rss"] = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", p.stderr).group(1)) * 1024
    m = re.search(r"Elapsed \(wall clock\) time.*: (?:(\d+):)?(\d+):([\d.]+)", p.stderr)
    d["wall_s"] = round(int(m.group(1) or 0) * 3600 + int(m.group(2)) * 60 + float(m.group(3)), 1)
    d["uptime"] = up.split("load average:")[-1].strip()
    return d


def write(path: Path, rows: list[dict]) -> None:
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, keys)
        w.writeheader()
        w.writerows(rows)


def recompute(r: dict) -> dict:
    """The fill law and the estimate of a measured row with the current memory model."""
    from wrinkletk.fe.memory import lu_fill, memory_estimate

    nx, ny, nz = (int(v) for v in r["shape"].split("x"))
    sym, per = r["order"] == "sym", r["bc"] == "periodic"
    nodes = int(float(r["mesh_dof"])) // 3
    est = memory_estimate(nodes, nx * ny * nz, 20, "direct", True, periodic=per, shape=(nx, ny, nz), symmetric=sym)
    return dict(r, fill_law=lu_fill(3 * nodes, per, 20, (nx, ny, nz), symmetric=sym), estimate=est["total"])


def table(rows: list[dict]) -> str:
    head = ["case", "shape", "DOF", "mesh DOF", "order", "nnz(L+U)", "fill law", "law/meas.", "B/nnz (peak - 0.2 GB)",
            "factor+solve s (1st, 2nd)", "wall s", "peak RSS GiB", "estimate GiB", "est./peak", "load"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in sorted(map(recompute, rows), key=lambda r: (r["bc"], r["order"], float(r["dof"]))):
        nnz, peak, est = float(r["nnz_LU"]), float(r["peak_rss"]), float(r["estimate"])
        lines.append("| " + " | ".join([
            r["case"], r["shape"], f"{float(r['dof']):,.0f}", f"{float(r['mesh_dof']):,.0f}", r["order"], f"{nnz:.3g}", f"{float(r['fill_law']):.3g}",
            f"{float(r['fill_law']) / nnz:.2f}", f"{(peak - 0.2e9) / nnz:.1f}",
            f"{float(r['factor_solve_s1']):.1f}, {float(r['factor_solve_s2']):.1f}", f"{float(r['wall_s']):.0f}",
            f"{peak / 2**30:.2f}", f"{est / 2**30:.2f}", f"{est / peak:.2f}", r.get("uptime", "")]) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="periodic:0.6,rollers:0.6")
    ap.add_argument("--mu", type=float, default=10.0)
    ap.add_argument("--csv", type=Path, default=Path("/tmp/fe_mesh_direct.csv"))
    ap.add_argument("--one", help=argparse.SUPPRESS)
    ap.add_argument("--merge", nargs="+")
    a = ap.parse_args()
    if a.one:
        print(json.dumps(run_one(a.one, a.mu)))
        return
    if a.merge:
        rows = []
        for p in a.merge:
            with open(p, newline="") as f:
                rows += list(csv.DictReader(f))
        print(table(rows))
        return
    rows = []
    for case in a.cases.split(","):
        rows.append(run_case(case, a.mu))
        r = rows[-1]
        print(f"{case}: dof {r['dof']} nnz {r['nnz_LU']:.3g} law {r['fill_law']:.3g} "
              f"t {r['factor_solve_s1']} / {r['factor_solve_s2']} s peak {r['peak_rss'] / 2**30:.2f} GiB "
              f"est {r['estimate'] / 2**30:.2f} GiB", flush=True)
        write(a.csv, rows)


if __name__ == "__main__":
    main()
