"""Fig. 3b closer to onset (issue 3 open point 2): mu_ratio 100, 800 x 800 h, eps_p = r eps_c.

The paper sees mixed hexagons and squares for a short range of eps_p near onset at mu_ratio 100; at
1.047 eps_c the reduced model gave a labyrinth with dots.  This script runs the same scene (seed 0,
1 % h noise, energy per expanded volume, C3 'auto', not tuned) at 1.01 ... 1.03 eps_c (and 1.047 for
reference) and reports the pattern, the coordination counts and the polarity of each run.  Also a
run with the cubic term off at the lowest ratio, to show what C3 does there.  ``--kind permanent``:
the noise is a permanent (stress-free) imperfection w0 of the film, as in the paper's ABAQUS model
(wrinkletk.reduced.energy), instead of an initial condition only.

    .venv/bin/python validation/reduced_mu100_onset.py --out validation/report-full/reduced/mu100_onset
    .venv/bin/python validation/reduced_mu100_onset.py --kind permanent --ppw 8 --no-off \
        --out validation/report-full/reduced/mu100_onset_permanent
"""

import argparse
import json
import sys
import time
from pathlib import Path

from wrinkletk.reduced import onset as onset_link
from wrinkletk.reduced.model import ReducedModel
from wrinkletk.results import write_json, write_result
from wrinkletk.scene import Scene

KEYS = ("eps_p", "pattern", "defects", "psi6", "wavelength", "amplitude_rms", "polarity", "counts", "steps", "stop")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="validation/report-full/reduced/mu100_onset")
    ap.add_argument("--ratios", default="1.01,1.02,1.03,1.047")
    ap.add_argument("--ppw", type=float, default=10.0)
    ap.add_argument("--L", type=float, default=800.0)
    ap.add_argument("--no-off", action="store_true", help="skip the cubic-off comparison run")
    ap.add_argument("--seeded", default="", help="seeded runs on a 16 x 16 wavelength box at these eps_p/eps_c")
    ap.add_argument("--ranking", default="", help="ideal-lattice energies at these eps_p/eps_c (no runs)")
    ap.add_argument("--kind", default="initial", choices=("initial", "permanent"), help="imperfection.kind")
    ap.add_argument("--amplitude", type=float, default=0.01, help="imperfection.amplitude (h)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    if a.ranking:
        return ranking(out, [float(x) for x in a.ranking.split(",")], " ".join(sys.argv))
    if a.seeded:
        return seeded(out, [float(x) for x in a.seeded.split(",")], " ".join(sys.argv))
    eps_c, _, _ = onset_link.onset(100.0, 20.0, float("inf"), "expanded")
    runs = [(float(r), "auto") for r in a.ratios.split(",")]
    if not a.no_off:
        runs.append((runs[0][0], "off"))
    report = {"eps_c": eps_c, "kind": a.kind, "amplitude": a.amplitude, "runs": []}
    for ratio, cub in runs:
        name = f"r{ratio:.3f}_{cub}" + ("_permanent" if a.kind == "permanent" else "")
        s = Scene.default().with_overrides([
            "material.mu_ratio=100", f"geometry.Lx={a.L}", f"geometry.Ly={a.L}",
            f"loading.eps_p=[{ratio * eps_c}]", f"reduced.points_per_wavelength={a.ppw}",
            f"reduced.cubic='{cub}'", f"imperfection.kind='{a.kind}'", f"imperfection.amplitude={a.amplitude}"])
        t = time.perf_counter()
        m = ReducedModel(s)
        r = m.run()
        write_result(r, out / name, fields=False, plots=True)
        sn = {k: r.summary()["snapshots"][-1].get(k) for k in KEYS}
        rec = {"name": name, "ratio": ratio, "cubic": cub, "C3": m.C3, "grid": [m.grid.nx, m.grid.ny],
               "wall_s": time.perf_counter() - t, **sn,
               "pngs": [f for f in r.files if f.endswith(".png")]}
        report["runs"].append(rec)
        print(f"{name}: {ratio:.3f} eps_c (eps_p {sn['eps_p']:.5f}), C3 {m.C3:.3g} -> {sn['pattern']}, counts "
              f"{sn['counts']}, defects {sn['defects']}, psi6 {sn['psi6']}, {sn['polarity']}, "
              f"rms {sn['amplitude_rms']:.3g}, {sn['steps']} steps ({sn['stop']}), {rec['wall_s']:.0f} s",
              file=sys.stderr, flush=True)
        write_json(out / "mu100_onset.json", report)
    write_markdown(out, report, " ".join(sys.argv))
    return 0


def ranking(out, ratios, command):
    from wrinkletk.reduced import cubic
    from wrinkletk.reduced.cells import KINDS, lattice_energies
    from wrinkletk.reduced.energy import Material

    mat = Material(100.0, 20.0, float("inf"), "expanded")
    C3 = cubic.auto_C3(mat)
    rows = []
    for r in ratios:
        E = lattice_energies(mat, r, C3)
        best = min(E, key=E.get)
        rows.append({"ratio": r, **E, "lowest": best})
        print(f"{r:.3f} eps_c: " + ", ".join(f"{k} {E[k]:.4e}" for k in KINDS) + f" -> {best}", file=sys.stderr, flush=True)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "ranking.json", {"C3": C3, "rows": rows})
    lines = ["# Ideal-lattice energies, mu_ratio 100 (validation/reduced_mu100_onset.py --ranking)", "", f"`{command}`", "",
             f"C3 = {C3:.4g} (auto).  Relaxed unit cells at k_c (wrinkletk.reduced.cells), energy per area (mu_s h).", "",
             "| eps_p / eps_c | " + " | ".join(KINDS) + " | lowest |", "|" + "---|" * (len(KINDS) + 2)]
    lines += [f"| {r['ratio']:.3f} | " + " | ".join(f"{r[k]:.4e}" for k in KINDS) + f" | {r['lowest']} |" for r in rows]
    (out / "ranking.md").write_text("\n".join(lines) + "\n")
    return 0


def seeded(out, ratios, command):
    import math

    import numpy as np

    from wrinkletk.reduced.model import grid_shape
    from wrinkletk.results import describe

    eps_c, k_c, _ = onset_link.onset(100.0, 20.0, float("inf"), "expanded")
    L = 16 * 2 * math.pi / k_c
    rows = []
    for r in ratios:
        s = Scene.default().with_overrides(["material.mu_ratio=100", f"geometry.Lx={L}", f"geometry.Ly={L}",
                                            f"loading.eps_p=[{r * eps_c}]", "reduced.points_per_wavelength=8"])
        ny, nx = grid_shape(s)
        X, Y = np.meshgrid(np.arange(nx) * L / nx, np.arange(ny) * L / ny)
        k = 2 * math.pi * 16 / L
        m0 = ReducedModel(s)
        noise = m0.grid.inverse(m0.initial_state())
        starts = {"noise": 0.0 * X, "squares + noise": 0.2 * (np.cos(k * X) + np.cos(k * Y)),
                  "dents + noise": -0.15 * (np.cos(k * X) + np.cos(k * (-X / 2 + math.sqrt(3) / 2 * Y))
                                            + np.cos(k * (-X / 2 - math.sqrt(3) / 2 * Y)))}
        for name, base in starts.items():
            res = ReducedModel(s, imperfection=base + noise).run()
            sn = res.snapshots[0]
            d = describe(sn.w, sn.x, sn.y, True)
            rows.append({"ratio": r, "start": name, "pattern": d["pattern"], "counts": d["counts"],
                         "defects": d["defects"], "energy": sn.energy, "steps": sn.info["steps"]})
            print(f"{r:.3f} eps_c from {name}: {d['pattern']}, counts {d['counts']}, E {sn.energy:.5e}, "
                  f"{sn.info['steps']} steps", file=sys.stderr, flush=True)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "seeded.json", {"eps_c": eps_c, "rows": rows})
    lines = ["# Seeded runs, mu_ratio 100, 16 x 16 wavelengths (validation/reduced_mu100_onset.py --seeded)", "",
             f"`{command}`", "", "| eps_p / eps_c | start | pattern | counts | energy (mu_s h) | steps |", "|---|---|---|---|---|---|"]
    lines += [f"| {r['ratio']:.3f} | {r['start']} | {r['pattern']} | {r['counts']} | {r['energy']:.5e} | {r['steps']} |"
              for r in rows]
    (out / "seeded.md").write_text("\n".join(lines) + "\n")
    return 0


def write_markdown(out, report, command):
    lines = ["# Fig. 3b near onset: mu_ratio 100, 800 x 800 h (validation/reduced_mu100_onset.py)", "",
             f"`{command}`", "", f"eps_c = {report['eps_c']:.6g} (exact, energy per expanded volume, K/mu = 20). "
             "Paper: mixed hexagons and squares for a short range near onset.", "",
             f"Imperfection: {report['kind']}, RMS {report['amplitude']:g} h (seed 0).", "",
             "| eps_p / eps_c | cubic (C3) | pattern | counts 4/5/6/7/8 | defects | psi6 | rms (h) | steps | PNG |",
             "|" + "---|" * 9]
    for r in report["runs"]:
        c = r["counts"] or {}
        cnt = "/".join(str(c.get(k, 0)) for k in ("4", "5", "6", "7", "8"))
        psi = "-" if r["psi6"] is None else f"{r['psi6']:.3f}"
        png = r["pngs"][0] if r["pngs"] else ""
        lines.append(f"| {r['ratio']:.3f} | {r['cubic']} ({r['C3']:.3g}) | {r['pattern']} | {cnt} | {r['defects']} | "
                     f"{psi} | {r['amplitude_rms']:.3g} | {r['steps']} | {png} |")
    (out / "mu100_onset.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    sys.exit(main())
