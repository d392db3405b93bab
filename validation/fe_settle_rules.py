"""Snapshot settle (fe.relax Psi-tc) rule variants run from the SAME unsettled state (issue 5).

    python validation/fe_settle_rules.py [--L 20] [--epw 6] [--eps 0.13] [--regrow none,2]
                                         [--cross-mu MU --eps 1.05 1.15 --cells 2|4] [--report DIR]

The FE model runs the Fig. 4-like scene of bench_fe_fig4.py (or, with ``--cross-mu``, the periodic
box of cross_models.py at the given eps_p / eps_c factors).  At every snapshot the settle is
intercepted: each variant of ``relax(..., regrow=R)`` (R = ``none``: the shift always shrinks by
10 after a good step, the rule before 16 Dec 2026; R = 2: /2, /4, /8, then /10 after a raise) is
run from a copy of the same state with the same solver, and its steps, cut steps (line-search
alpha < 1), rejected steps, Krylov iterations, CPU time, final energy and the distance to the first
variant's minimum are recorded; the run then goes on from the first variant's result.  Caveat
(measured): round-off-level differences in the state alone move the step totals by ~15 %, so
read the cut-step counts (the cycle the new rule removes) more than the totals.

Output: REPORT/fe_settle_rules_TAG.csv (one row per snapshot and variant, with the shift and
alpha sequences) and .md; prints one JSON line per variant.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--L", type=float, default=20.0)
    ap.add_argument("--epw", type=float, default=6.0)
    ap.add_argument("--eps", type=float, nargs="+", default=[0.13],
                    help="snapshot eps_p (with --cross-mu: factors of eps_c)")
    ap.add_argument("--cross-mu", type=float, help="the cross_models.py box at this mu_ratio instead")
    ap.add_argument("--cells", type=int, default=2, choices=(2, 4))
    ap.add_argument("--regrow", default="none,2",
                    help="comma-separated variants REGROW[:FORCING[:SHRINK[:ETA_MAX]]]: regrow value ('none' = the old rule), "
                         "forcing 'best' (default) or 'choice1' (Eisenstat-Walker choice 1), shrink factor of the "
                         "shift after a good step (default: the settle's, 10), cap of the Krylov tolerance "
                         "(default: relax's, 1e-2)")
    ap.add_argument("--stop-after", type=int, default=0, help="stop after this many snapshots (0: all)")
    ap.add_argument("--report", default=str(HERE / "report" / "fe"))
    ap.add_argument("--tag", default="")
    a = ap.parse_args(argv)

    import bench_fe_fig4 as bench
    from wrinkletk.fe.model import FEModel
    from wrinkletk.fe.relax import relax

    if a.cross_mu:
        import cross_models as cm

        sc = cm.box_scene(a.cross_mu, factors=tuple(a.eps), epw=a.epw, cells=a.cells)[0]
        what = f"cross_models box, mu {a.cross_mu:g}, {a.cells} cells, {a.epw:g} Hex20/wavelength, eps/eps_c {a.eps}"
    else:
        ns = bench.parser().parse_args(["--L", str(a.L), "--epw", str(a.epw), "--max-increment", "0.2",
                                        "--eps", *map(str, a.eps)])
        sc = bench.scene_for(ns)
        what = f"bench_fe_fig4 scene, L {a.L:g} h, {a.epw:g} Hex20/wavelength, eps_p {a.eps}"
    def variant(v):  # "regrow[:forcing[:shrink[:eta_max]]]"
        rg, fc, sh, em = (v.strip().split(":") + ["", "", ""])[:4]
        return ((None if rg.lower() == "none" else float(rg)), (fc or "best"), (float(sh) if sh else None),
                (float(em) if em else None))

    variants = [variant(v) for v in a.regrow.split(",")]
    inner = relax
    rows, calls = [], [0]

    def relax_variants(asm, u0, fixed, solver, M_data, *rest, **kw):
        calls[0] += 1
        results = []
        for rg, fc, sh, em in variants:
            t0 = time.process_time()
            r = inner(asm, np.array(u0, copy=True), fixed, solver, M_data, *rest,
                      **dict(kw, on_state=None, regrow=rg, forcing=fc, **({} if sh is None else {"shrink": sh}),
                             **({} if em is None else {"eta_max": em})))
            cpu = time.process_time() - t0
            results.append(r)
            acc = [h for h in r.history if h.get("ok")]
            row = {"snapshot": calls[0], "regrow": "none" if rg is None else rg, "forcing": fc,
                   "shrink": kw.get("shrink", 10.0) if sh is None else sh, "eta_max": em or "default", "steps": r.steps,
                   "cut_steps": sum(1 for h in acc if h.get("alpha", 1.0) < 1.0),
                   "rejected_steps": r.steps - len(acc), "krylov_iterations": r.krylov_iterations,
                   "converged": r.converged, "cpu_s": round(cpu, 1), "energy": r.energy, "residual": r.residual,
                   "du_max_vs_first": float(np.abs(np.asarray(r.u) - np.asarray(results[0].u)).max()),
                   "shifts": " ".join(f"{h['shift']:.3g}" for h in r.history),
                   "alphas": " ".join(f"{h.get('alpha', 0.0):.3g}" for h in r.history),
                   "krylov_per_step": " ".join(str(h["krylov_iterations"]) for h in r.history),
                   "residuals": " ".join(f"{h.get('residual_after', h['residual']):.3g}" for h in r.history)}
            rows.append(row)
            print(json.dumps(row), flush=True)
        ref = results[0]
        # leave the assembler / solver as after the first variant (the run continues from its minimum)
        inner(asm, np.array(ref.u), fixed, solver, M_data, *rest, **dict(kw, on_state=None, max_steps=1,
                                                                       regrow=variants[0][0]))
        if a.stop_after and calls[0] >= a.stop_after:
            raise StopIteration
        return ref

    model = FEModel(sc, progress=lambda m: print(m, file=sys.stderr, flush=True), relaxer=relax_variants)
    with tempfile.TemporaryDirectory() as tmp:
        try:
            model.run(Path(tmp))
        except StopIteration:
            pass
    if not rows:
        print("no settle was run (no snapshot above the onset?)", file=sys.stderr)
        return 1
    rep = Path(a.report)
    rep.mkdir(parents=True, exist_ok=True)
    stem = "fe_settle_rules" + (f"_{a.tag}" if a.tag else "")
    with open(rep / f"{stem}.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    load = os.getloadavg()
    cmd = "python validation/fe_settle_rules.py " + " ".join(argv if argv is not None else sys.argv[1:])
    lines = ["# Snapshot settle: relaxation-rule variants from the same state", "",
             f"Command: `{cmd}`", "", f"Scene: {what}; {model.asm.n_dof} DOF, solver {model.solver_kind}.  "
             f"Load average at the end {load[0]:.1f} (2 shared cores: steps, cut steps and Krylov iterations are the "
             "measure; the process CPU time also counts the assembly threads spinning on a loaded machine).", "",
             "| snapshot | regrow | forcing | shrink | eta_max | steps | cut (alpha < 1) | rejected | Krylov its | CPU s | converged | max |du| vs first |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['snapshot']} | {r['regrow']} | {r['forcing']} | {r['shrink']} | {r['eta_max']} | {r['steps']} | {r['cut_steps']} | {r['rejected_steps']} | "
                     f"{r['krylov_iterations']} | {r['cpu_s']} | {r['converged']} | {r['du_max_vs_first']:.1e} |")
    lines += ["", "Shift sequences (s of each step):", ""]
    lines += [f"- snapshot {r['snapshot']}, regrow {r['regrow']}, forcing {r['forcing']}, eta_max {r['eta_max']}: {r['shifts']}"
              for r in rows]
    lines += ["", "Krylov iterations of each step:", ""]
    lines += [f"- snapshot {r['snapshot']}, eta_max {r['eta_max']}: {r['krylov_per_step']}" for r in rows]
    (rep / f"{stem}.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {rep / (stem + '.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
