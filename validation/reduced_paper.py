"""Reduced model vs the paper's figures (Zhang 2021; issue 3 item 7), full size.

Fig. 3: 800 x 800 h, mu_ratio 1000 / 100 / 10 just above onset (paper: labyrinth / mixed hexagons
        and squares / hexagons with 5-7 defects).
Fig. 4: mu_ratio 5, 240 x 240 h, a monotonic eps_p ramp (paper: hexagons at 0.13, segmented
        labyrinth at 0.17); reports the pattern at every eps_p.
Fig. 5: one-step vs sequential loading, same domain and noise (paper: 42 + 41 defects vs one 5-7
        pair); mu_ratio 10, eps_p 0.08, a periodic box commensurate with the hexagonal lattice.  The y-stretch of stage 1 must leave the x-compression above
        onset (in the model the stretch reduces it through the film's Poisson effect):
        stretch_y < (1 + nu)(eps_m - eps_c)/nu, about 1 % at eps_p = 0.08, so 0.008 is used.

Energy per expanded volume (the project default), K/mu = 20, half-space, seed 0, 1 % h noise.
Writes PNGs and reduced_paper.json under --out and prints a table (stderr: progress).

Protocol (issue 6; validation/report/reduced/stopping_rule.md): every load stage is relaxed to
reduced.rtol = 1e-6 (``--rtol``; the screen default 1e-4 stops while the defects still anneal:
Fig. 3c 391 defects at 1e-4, 242 at 1e-6, 238 after 18k coarse steps), capped at reduced.max_steps
(20,000 per stage and grid) as the stated pseudo-time limit; a capped stage says so ('max_steps').

    .venv/bin/python validation/reduced_paper.py --figs 3,4 --out validation/report-full/reduced/reduced_paper
    .venv/bin/python validation/reduced_paper.py --figs 5 --out validation/report-full/reduced/reduced_paper_fig5
"""

import argparse
import json
import math
import sys
import time
from pathlib import Path

from wrinkletk.reduced.model import ReducedModel
from wrinkletk.results import write_json, write_result
from wrinkletk.scene import Scene

KEYS = ("eps_p", "stretch_y", "pattern", "defects", "psi6", "wavelength", "amplitude_rms", "polarity", "steps",
        "stop", "coarse", "residual", "energy", "counts")
PROTOCOL_RTOL = 1e-6  # the paper-comparison stop (stopping_rule.md)


def run(name, overrides, out, ppw, rtol=PROTOCOL_RTOL, max_steps=None):
    proto = [f"reduced.rtol={rtol}"] + ([f"reduced.max_steps={max_steps}"] if max_steps else [])
    s = Scene.default().with_overrides([f"reduced.points_per_wavelength={ppw}", *proto, *overrides])
    t, c = time.perf_counter(), time.process_time()
    m = ReducedModel(s)
    r = m.run()
    write_result(r, out / name, fields=True, plots=True)
    snaps = [{k: d.get(k) for k in KEYS} for d in r.summary()["snapshots"]]
    rec = {"name": name, "overrides": overrides, "grid": [m.grid.nx, m.grid.ny], "eps_c": m.eps_c,
           "wavelength_theory": m.wavelength, "C3": m.C3, "wall_s": time.perf_counter() - t, "cpu_s": time.process_time() - c,
           "rtol": float(s.reduced.rtol), "max_steps": int(s.reduced.max_steps), "snapshots": snaps,
           "pngs": [f for f in r.files if f.endswith(".png")]}
    for sn in snaps:
        print(f"{name:>14}: eps_p {sn['eps_p']:.4g} ({sn['eps_p'] / m.eps_c:.3f} eps_c) sy {sn['stretch_y']:g} "
              f"-> {sn['pattern']}, defects {sn['defects']}, psi6 {sn['psi6'] if sn['psi6'] is None else round(sn['psi6'], 3)}, "
              f"wavelength {sn['wavelength']:.3g} (theory {m.wavelength:.3g}), {sn['polarity']}, "
              f"{sn['steps']} steps" + (f" (+ {sn['coarse']['steps']} coarse)" if sn.get('coarse') else "")
              + f", stop {sn['stop']} at rtol {float(s.reduced.rtol):g}", file=sys.stderr, flush=True)
    return rec


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--figs", default="3,4,5")
    ap.add_argument("--out", default="validation/report-full/reduced/reduced_paper")
    ap.add_argument("--ppw", type=float, default=10.0, help="points per wavelength (default 10)")
    ap.add_argument("--plain", action="store_true", help="Fig. 5 with the plain gradient flow (no momentum)")
    ap.add_argument("--rtol", type=float, default=PROTOCOL_RTOL,
                    help=f"reduced.rtol of every stage (default {PROTOCOL_RTOL:g}: the paper-comparison protocol; "
                         "1e-4 = the screen default)")
    ap.add_argument("--max-steps", type=int, default=None, help="reduced.max_steps (default: the scene default)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    figs = set(a.figs.split(","))
    report = {}
    if "3" in figs:
        for mu, eps in ((1000, 0.004), (100, 0.0173), (10, 0.08)):
            report[f"fig3_mu{mu}"] = run(f"fig3_mu{mu}", [f"material.mu_ratio={mu}", "geometry.Lx=800",
                                                           "geometry.Ly=800", f"loading.eps_p=[{eps}]"], out, a.ppw, a.rtol, a.max_steps)
    if "4" in figs:
        ramp = "[0.125, 0.13, 0.14, 0.15, 0.16, 0.17, 0.18]"
        report["fig4"] = run("fig4", ["material.mu_ratio=5", "geometry.Lx=240", "geometry.Ly=240",
                                      f"loading.eps_p={ramp}"], out, a.ppw, a.rtol, a.max_steps)
    if "5" in figs:
        # a periodic box that holds a perfect hexagonal lattice with one wave vector along x (the
        # stripes of stage 1): Lx = 22 lambda, Ly = 19 (2 lambda / sqrt 3), about 246 x 245 h.  In a
        # non-commensurate periodic box (e.g. 240 x 240 h) some defects are forced by topology in
        # both protocols (both gave 12 there).
        from wrinkletk.reduced import onset as onset_link

        _, k_c, _ = onset_link.onset(10.0, 20.0, float("inf"), "expanded")
        lam = 2 * math.pi / k_c
        common = ["material.mu_ratio=10", f"geometry.Lx={22 * lam}", f"geometry.Ly={19 * 2 * lam / math.sqrt(3)}",
                  "loading.eps_p=[0.08]", f"reduced.accelerate={'false' if a.plain else 'true'}"]
        report["fig5_one_step"] = run("fig5_one_step", common, out, a.ppw, a.rtol, a.max_steps)
        report["fig5_sequential"] = run("fig5_sequential", common + ["loading.protocol='sequential'",
                                                                     "loading.stretch_y=0.008"], out, a.ppw, a.rtol, a.max_steps)
        d1 = report["fig5_one_step"]["snapshots"][-1]["defects"]
        d2 = report["fig5_sequential"]["snapshots"][-1]["defects"]
        report["fig5_defects"] = {"one_step": d1, "sequential": d2,
                                  "sequential_at_most_a_tenth": (d1 is not None and d2 is not None and d2 * 10 <= d1)}
    write_json(out / "reduced_paper.json", report)
    print(json.dumps({k: v for k, v in report.items() if k == "fig5_defects"}))
    print(f"wrote {out / 'reduced_paper.json'}")
    bad = []
    if "fig3_mu10" in report and report["fig3_mu10"]["snapshots"][-1]["pattern"] != "hexagons":
        bad.append("Fig. 3c: mu_ratio 10 near onset is not hexagons")
    if "fig3_mu1000" in report and report["fig3_mu1000"]["snapshots"][-1]["pattern"] == "hexagons":
        bad.append("Fig. 3a: mu_ratio 1000 gives hexagons")
    if "fig5_defects" in report and not report["fig5_defects"]["sequential_at_most_a_tenth"]:
        bad.append("Fig. 5: the sequential run has more than a tenth of the one-step defects")
    for b in bad:
        print("FAILED: " + b)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
