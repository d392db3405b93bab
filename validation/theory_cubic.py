"""Cubic (hexagon) coefficient C3 at onset across modulus ratios and compressibilities.

C3 of the triad energy Pi_3 = C3 mu_s k_c^2 A1 A2 A3 (wrinkletk.theory_cubic), exact in
k h for the compressible neo-Hookean bilayer.  Writes cubic_table.csv, cubic_table.md and
cubic.png into --out (default validation/report/theory).  Checks (exit 1 on failure): the
nearly incompressible values match the independent exact incompressible calculation of
shared/notes/reduced_model.md Sec. 4.2 within 0.0015, and C3 > 0 (dents) at K/mu = 20.

    python validation/theory_cubic.py [--out DIR] [--quick]
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from wrinkletk.theory_cubic import cubic_coefficient  # noqa: E402

INCOMPRESSIBLE_REF = {2.0: 0.391, 3.0: 0.371, 5.0: 0.346, 10.0: 0.316, 20.0: 0.293, 30.0: 0.283, 50.0: 0.274,
                      100.0: 0.265, 300.0: 0.257, 1000.0: 0.253}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).parent / "report" / "theory"))
    ap.add_argument("--quick", action="store_true", help="fewer ratios")
    ap.add_argument("--full", action="store_true", help="accepted for the suite runner")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ratios = [2.0, 5.0, 10.0, 100.0, 1000.0] if args.quick else [2.0, 3.0, 5.0, 10.0, 20.0, 50.0, 100.0, 300.0,
                                                                  1000.0, 1e4]
    cases = [(20.0, "expanded"), (20.0, "reference"), (1e4, "expanded"), (5.0, "expanded"), (2.0, "expanded")]
    rows = []
    for kom, conv in cases:
        for r in ratios:
            t0 = time.perf_counter()
            c3 = cubic_coefficient(r, kom, energy_per=conv)
            rows.append(dict(mu_ratio=r, K_over_mu=kom, energy_per=conv, C3=c3,
                             C3_incompressible_ref=INCOMPRESSIBLE_REF.get(r, float("nan")) if kom >= 1e4 else
                             float("nan"), seconds=time.perf_counter() - t0))
            print(f"mu_ratio {r:g} K/mu {kom:g} {conv}: C3 = {c3:.4f}", flush=True)
    with open(out / "cubic_table.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = ["# Cubic triad coefficient C3 at onset (Pi_3 = C3 mu_s k_c^2 A1 A2 A3; C3 > 0: dents)", "",
             "| mu_f/mu_s | " + " | ".join(f"K/mu={k:g} {c}" for k, c in cases) + " | incompressible ref. |",
             "|" + "---|" * (len(cases) + 2)]
    for r in ratios:
        vals = [next(d["C3"] for d in rows if d["mu_ratio"] == r and (d["K_over_mu"], d["energy_per"]) == kc)
                for kc in cases]
        ref = INCOMPRESSIBLE_REF.get(r)
        lines.append(f"| {r:g} | " + " | ".join(f"{v:.4f}" for v in vals) + f" | {ref if ref else '-'} |")
    (out / "cubic_table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for kom, conv in cases:
        sel = [d for d in rows if (d["K_over_mu"], d["energy_per"]) == (kom, conv)]
        ax.semilogx([d["mu_ratio"] for d in sel], [d["C3"] for d in sel], marker="o", ms=3,
                    label=f"K/mu = {kom:g}, {conv}")
    ax.semilogx(list(INCOMPRESSIBLE_REF), list(INCOMPRESSIBLE_REF.values()), "k+", ms=8,
                label="incompressible, independent (notes 4.2)")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("mu_f / mu_s"); ax.set_ylabel("C3"); ax.legend(fontsize=7)
    ax.set_title("Triad coefficient at onset (> 0: hexagonal dents)")
    fig.tight_layout()
    fig.savefig(out / "cubic.png", dpi=110)

    failures = []
    for d in rows:
        if d["K_over_mu"] >= 1e4 and d["mu_ratio"] in INCOMPRESSIBLE_REF:
            if abs(d["C3"] - INCOMPRESSIBLE_REF[d["mu_ratio"]]) > 0.0015:
                failures.append(f"incompressible C3 at {d['mu_ratio']:g}: {d['C3']:.4f} vs "
                                f"{INCOMPRESSIBLE_REF[d['mu_ratio']]}")
        if d["K_over_mu"] == 20.0 and not d["C3"] > 0:
            failures.append(f"C3 <= 0 at K/mu = 20, mu_ratio {d['mu_ratio']:g}")
    for f in failures:
        print("FAIL:", f, file=sys.stderr)
    print(f"# wrote {out}/cubic_table.csv, cubic_table.md, cubic.png")
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
