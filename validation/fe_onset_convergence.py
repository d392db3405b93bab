"""FE onset of wrinkling vs the exact theory: mesh-convergence table (issue 5, item 8).

For each configuration, five periodic plane-strain strips L = lambda_c (1 + s),
s = -10, -5, 0, 5, 10 % (wrinkletk.fe.onset.fe_onset): eps_c^FE(L) = first loss of positive
definiteness of the tangent at the homogeneous state, compared with the exact neutral curve
at the same depth (roller bottom); the minimum over L (quartic fit in log k) gives the FE
eps_c and wavelength.  Also the depth study (theory at depth H vs H = inf).

    .venv/bin/python validation/fe_onset_convergence.py [--out DIR] [--quick]

writes DIR/fe_onset_convergence.csv and .md (default DIR = validation/report/fe).  Exits 1 if a
Hex20 mesh with >= 10 elements per wavelength misses the theory onset or wavelength by >= 1 %.  Timings are
wall clock on a shared 2-core machine (upper bounds).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from wrinkletk import theory
from wrinkletk.fe.onset import fe_onset
from wrinkletk.fe.output import write_csv

FULL = (
    # (rule, film_layers, elements_per_wavelength, depth_wavelengths)
    [("hex20", 3, n, 3.0) for n in (6, 8, 10, 12, 16, 20)]
    + [("hex20", f, 12, 3.0) for f in (2, 4)]
    + [("hex20", 3, 12, d) for d in (1.0, 2.0, 4.0)]
    + [("hex20r", 3, 12, 3.0), ("hex8fbar", 3, 12, 3.0), ("hex8fbar", 3, 24, 3.0), ("hex8fbar", 6, 24, 3.0)]
)
QUICK = [("hex20", 3, n, 3.0) for n in (8, 12)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).parent / "report" / "fe"))
    ap.add_argument("--full", action="store_true", help="the full table (default unless --quick)")
    ap.add_argument("--quick", action="store_true", help="two meshes only")
    ap.add_argument("--mu-ratios", default="10,100")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for mu in [float(v) for v in args.mu_ratios.split(",")]:
        th_inf = theory.onset(mu)
        for rule, fl, epw, dw in (QUICK if args.quick else FULL):
            t0 = time.perf_counter()
            d = fe_onset(mu, elements_per_wavelength=epw, depth_wavelengths=dw, rule=rule, film_layers=fl)
            dt = time.perf_counter() - t0
            mid = d["strips"][len(d["strips"]) // 2]
            row = dict(
                mu_ratio=mu, rule=rule, film_layers=fl, elements_per_wavelength=epw, depth_over_lambda=dw,
                dof=mid["dof"],
                eps_c_fe=d["eps_c_fe"], eps_c_theory=d["eps_c_theory"],
                eps_rel_err=d["eps_c_fe"] / d["eps_c_theory"] - 1,
                wavelength_fe=d["wavelength_fe"], wavelength_theory=d["wavelength_theory"],
                wavelength_rel_err=d["wavelength_fe"] / d["wavelength_theory"] - 1,
                strip_eps_rel_err_max=max(s["eps_c_fe"] / s["eps_c_theory"] - 1 for s in d["strips"]),
                eps_c_theory_inf=th_inf.eps_c, theory_depth_effect=d["eps_c_theory"] / th_inf.eps_c - 1,
                seconds=dt,
            )
            rows.append(row)
            print(f"mu {mu:g} {rule:8s} film {fl} epw {epw:2d} H/lam {dw:g}: eps {row['eps_c_fe']:.6f} "
                  f"({row['eps_rel_err']:+.2e}), lambda {row['wavelength_fe']:.4f} "
                  f"({row['wavelength_rel_err']:+.2e}), {dt:.1f} s", flush=True)
    write_csv(out / "fe_onset_convergence.csv", rows)
    lines = ["# FE onset vs exact theory (periodic plane-strain strips, homogeneous-state tangent)", "",
             "Command: `.venv/bin/python validation/fe_onset_convergence.py`" + (" --quick" if args.quick else ""),
             "", "Theory at the same depth H and roller bottom; 'depth effect' = theory(H)/theory(inf) - 1.",
             "Times: wall clock, shared 2-core machine (upper bounds).", "",
             "| mu_f/mu_s | element | film layers | el./lambda | H/lambda | DOF (one strip) | eps_c FE | eps_c theory "
             "| rel. err. | max strip err. | lambda FE | lambda theory | rel. err. | depth effect | s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['mu_ratio']:g} | {r['rule']} | {r['film_layers']} | {r['elements_per_wavelength']} | "
            f"{r['depth_over_lambda']:g} | {r['dof']} | {r['eps_c_fe']:.6f} | {r['eps_c_theory']:.6f} | "
            f"{r['eps_rel_err']:+.2e} | {r['strip_eps_rel_err_max']:+.2e} | {r['wavelength_fe']:.4f} | "
            f"{r['wavelength_theory']:.4f} | {r['wavelength_rel_err']:+.2e} | {r['theory_depth_effect']:+.1e} | "
            f"{r['seconds']:.1f} |")
    (out / "fe_onset_convergence.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {out / 'fe_onset_convergence.csv'} and .md")
    bad = [r for r in rows if r["rule"] == "hex20" and r["elements_per_wavelength"] >= 10
           and not (abs(r["eps_rel_err"]) < 0.01 and abs(r["wavelength_rel_err"]) < 0.01)]
    for r in bad:
        print(f"FAIL: mu {r['mu_ratio']:g} hex20 epw {r['elements_per_wavelength']}: eps err "
              f"{r['eps_rel_err']:+.2e}, wavelength err {r['wavelength_rel_err']:+.2e} (>= 1 %)")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
