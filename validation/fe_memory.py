"""Measured memory of the FE model by component (RSS), for the model in fe/model.py:memory_estimate.

Each case runs in a fresh subprocess: imports + a tiny warm-up assembly (Numba cache), then
FEModel(scene).build() (mesh, assembler pattern, scatter map, solver object), one assembly at
the homogeneous state + the stabilisation mass, the linear-solver set-up (sparse LU, or the
p-multigrid hierarchy with its coarse LU) and one solve.  The resident set size (VmRSS) after
each stage and the peak (VmHWM) are recorded, with the sizes that drive them (DOF, BSR blocks,
nonzeros of the LU factors L + U).

    nice -n 10 python validation/fe_memory.py [--cases direct:10,direct:14,pmg:14,pmg:20] [--out DIR]

writes DIR/fe_memory.csv and DIR/fe_memory.md (default validation/report/fe) and prints the table;
``--from-csv CSV`` rebuilds the table from earlier measurements with the current estimate.
A case "kind:L" is the scene mu_ratio 5, L x L h, rollers, Hex20, 10 elements per wavelength,
depth 1.5 wavelengths, solver kind.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def rss() -> tuple[int, int]:
    """(VmRSS, VmHWM) of this process in bytes."""
    d = {}
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(("VmRSS:", "VmHWM:")):
            k, v = line.split(":")
            d[k] = int(v.split()[0]) * 1024
    return d["VmRSS"], d["VmHWM"]


def scene_for(kind: str, L: float):
    from wrinkletk.scene import Scene

    return Scene.default().with_overrides([f"geometry.Lx={L}", f"geometry.Ly={L}", "material.mu_ratio=5.0",
                                           "fe.depth_wavelengths=1.5", f"fe.solver='{kind}'",
                                           "loading.eps_p=[0.05]", "output.plots=false"])


def run_case(kind: str, L: float) -> dict:
    import numpy as np

    from wrinkletk.fe import assembly as fa
    from wrinkletk.fe import elements as el
    from wrinkletk.fe import mesh as fm
    from wrinkletk.fe.bcs import apply_dirichlet, fixed_mask
    from wrinkletk.fe.model import FEModel

    m0 = fm.box_mesh(2.0, 2.0, 2.0, 1, 1, element="hex20")  # Numba cache load
    a0 = fa.Assembler(m0, el.element_rule("hex20"))
    a0.assemble(np.zeros((m0.n_nodes, 3)))
    a0.mass_data()
    out = {"kind": kind, "L": L}
    out["rss_base"], _ = rss()
    model = FEModel(scene_for(kind, L), progress=lambda s: None)
    est = model.memory
    model.build()
    asm = model.asm
    out["rss_build"], _ = rss()
    u = np.asarray(model.load(0.05).u_hom)
    asm.set_layers(**model.layer(0.05))
    asm.assemble(u, tangent=True)
    M = asm.mass_data()
    out["rss_assembled"], _ = rss()
    A = asm.matrix()
    apply_dirichlet(asm.indptr, asm.indices, asm.data, fixed_mask(asm.n_dof, model.fixed))
    s = model.solver
    s.setup(A)
    out["rss_setup"], _ = rss()
    b = np.random.default_rng(0).standard_normal(asm.n_dof)
    b[model.fixed] = 0.0
    s.solve(b)
    out["rss_solved"], out["peak"] = rss()
    lu = getattr(s, "_lu", None)
    if lu is None and getattr(s, "pmg", None) is not None and s.pmg.ml is None:
        lu = s.pmg._coarse.__self__
        out["coarse_dof"] = int(s.pmg.Ac.shape[0])
        out["coarse_nnz"] = int(s.pmg.Ac.nnz)
    out["lu_nnz"] = int(lu.L.nnz + lu.U.nnz) if lu is not None else 0
    out.update(dof=int(asm.n_dof), nodes=int(model.size["nodes"]), elements=int(model.size["elements"]),
               nnzb=int(asm.indices.size), tangent_bytes=int(asm.data.nbytes), mass_bytes=int(M.nbytes),
               scatter_bytes=int(asm.scat.nbytes), estimate=int(est["total"]),
               estimate_parts={k: int(v) for k, v in est.items() if k != "available"})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="direct:8,direct:12,pmg:12,pmg:16,pmg:20")
    ap.add_argument("--out", default=str(HERE / "report" / "fe"))
    ap.add_argument("--case", help=argparse.SUPPRESS)
    ap.add_argument("--from-csv", help="rebuild the table (with the current estimate) from an earlier fe_memory.csv")
    a = ap.parse_args(argv)
    if a.case:
        kind, L = a.case.split(":")
        print(json.dumps(run_case(kind, float(L))))
        return 0
    rows = []
    if a.from_csv:
        with open(a.from_csv) as fh:
            rows = [{k: (float(v) if k == "L" else (int(v) if v.lstrip("-").isdigit() else v)) for k, v in r.items()
                     if v != ""} for r in csv.DictReader(fh)]
    else:
        for c in a.cases.split(","):
            r = subprocess.run([sys.executable, __file__, "--case", c], capture_output=True, text=True)
            if r.returncode != 0:
                print(f"case {c} failed:\n{r.stderr[-2000:]}", file=sys.stderr)
                continue
            d = json.loads(r.stdout.strip().splitlines()[-1])
            d.pop("estimate_parts")
            rows.append(d)
            print(json.dumps(d), flush=True)
    from wrinkletk.fe.model import FEModel

    for d in rows:  # the estimate of the current model (a measured row may predate a change of the model)
        d["estimate"] = FEModel(scene_for(d["kind"], d["L"]), progress=lambda s: None).memory["total"]
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    keys = list(rows[0].keys()) if rows else []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(out / "fe_memory.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    MB = 1e6
    lines = ["# FE memory: measured resident set size by stage vs memory_estimate", "",
             "Command: `nice -n 10 python validation/fe_memory.py --cases " + a.cases + "`"
             + (f" (table rebuilt with `--from-csv {a.from_csv}`)" if a.from_csv else ""), "",
             "Scene per case kind:L: mu_ratio 5, L x L h, rollers, Hex20 (27 points), 10 el./wavelength, depth 1.5 "
             "wavelengths, fe.solver = kind.  Fresh process per case; RSS (MB) after: imports + Numba warm-up (base), "
             "FEModel.build, one assembly + mass, solver set-up, one solve; peak = VmHWM.  LU nnz = L + U of the "
             "direct factorisation or of the p-multigrid coarse (Hex8) operator.", "",
             "| case | DOF | coarse DOF | LU nnz | base | build | assembled | set-up | peak | estimate | estimate/peak |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for d in rows:
        lines.append(f"| {d['kind']}:{d['L']:g} | {d['dof']} | {d.get('coarse_dof', '-')} | {d['lu_nnz'] / 1e6:.1f}M | "
                     f"{d['rss_base'] / MB:.0f} | {d['rss_build'] / MB:.0f} | {d['rss_assembled'] / MB:.0f} | "
                     f"{d['rss_setup'] / MB:.0f} | {d['peak'] / MB:.0f} | {d['estimate'] / MB:.0f} | "
                     f"{d['estimate'] / d['peak']:.2f} |")
    (out / "fe_memory.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
