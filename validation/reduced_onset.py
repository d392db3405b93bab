"""Reduced model vs exact onset theory (issue 3 items 2 and 7).

For mu_ratio 5, 10, 100, 1000 and both energy conventions: the onset (eps_c) and wavelength
measured from the reduced energy (wrinkletk.reduced.measure) with the exact-onset linear part and
with plain FvK, against ``wrinkletk.theory.onset``; then runs from noise on an 8 x 8 wavelength
box at 0.95 and 1.05 eps_c (noise decays / wrinkles at the theory wavelength, within 3 %).
Writes reduced_onset.csv in --out and prints the table.

    .venv/bin/python validation/reduced_onset.py --out validation/report/reduced
"""

import argparse
import csv
import math
import sys
import time
from pathlib import Path

from wrinkletk.reduced import onset as onset_link
from wrinkletk.reduced.energy import Material
from wrinkletk.reduced.measure import measured_onset
from wrinkletk.reduced.model import ReducedModel
from wrinkletk.scene import Scene


def run_box(mu, ep, factor, eps_c, lam, ppw):
    L = 8 * lam
    s = Scene.default().with_overrides([
        f"material.mu_ratio={mu}", f"material.energy_per='{ep}'", f"geometry.Lx={L}", f"geometry.Ly={L}",
        f"loading.eps_p=[{factor * eps_c}]", f"reduced.points_per_wavelength={ppw}", "reduced.cubic='off'"])
    return ReducedModel(s).run().summary()["snapshots"][0]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="validation/report/reduced")
    ap.add_argument("--ppw", type=float, default=12.0)
    ap.add_argument("--no-runs", action="store_true", help="skip the runs from noise")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for ep in ("expanded", "reference"):
        for mu in (5.0, 10.0, 100.0, 1000.0):
            eps_c, k_c, src = onset_link.onset(mu, 20.0, math.inf, ep)
            lam = 2 * math.pi / k_c
            mat = Material(mu, 20.0, math.inf, ep)
            e1, k1 = measured_onset(mat, k_c, True)
            e0, k0 = measured_onset(mat, k_c, False)
            row = {"energy_per": ep, "mu_ratio": mu, "eps_c_theory": eps_c, "wavelength_theory": lam,
                   "eps_c_err_exact": e1 / eps_c - 1, "wavelength_err_exact": k_c / k1 - 1,
                   "eps_c_err_fvk": e0 / eps_c - 1, "wavelength_err_fvk": k_c / k0 - 1}
            if not a.no_runs:
                t = time.perf_counter()
                lo = run_box(mu, ep, 0.95, eps_c, lam, a.ppw)
                hi = run_box(mu, ep, 1.05, eps_c, lam, a.ppw)
                row.update({"rms_0.95": lo["amplitude_rms"], "stop_0.95": lo["stop"],
                            "rms_1.05": hi["amplitude_rms"], "wavelength_err_1.05": hi["wavelength"] / lam - 1,
                            "runs_s": time.perf_counter() - t})
            rows.append(row)
            print("  ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()),
                  file=sys.stderr)
    with open(out / "reduced_onset.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {out / 'reduced_onset.csv'}")
    # acceptance (issue 3 items 2 and 7)
    bad = []
    for r in rows:
        tag = f"{r['energy_per']} mu_ratio {r['mu_ratio']:g}"
        if abs(r["eps_c_err_exact"]) > 0.02 or abs(r["wavelength_err_exact"]) > 0.02:
            bad.append(f"{tag}: onset/wavelength error above 2 %")
        if "stop_0.95" in r:
            if r["stop_0.95"] != "flat":
                bad.append(f"{tag}: noise did not decay at 0.95 eps_c")
            if not (r["rms_1.05"] > 0.05 and abs(r["wavelength_err_1.05"]) <= 0.03):
                bad.append(f"{tag}: no wrinkles at the theory wavelength (3 %) at 1.05 eps_c")
    for b in bad:
        print("FAILED: " + b)
    print("all checks passed" if not bad else f"{len(bad)} checks failed")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
