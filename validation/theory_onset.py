"""Onset of wrinkling across modulus ratios: exact theory vs thin-film estimates, both conventions.

Writes ``onset_table.csv``, ``onset_table.md`` and ``onset.png`` (eps_c and wavelength
against mu_f/mu_s; the paper's eps_p values marked) and ``neutral_curves.png`` into
``--out`` (default validation/report/theory).  Also times one onset computation and
checks the spectral-element method at every ratio of the table.

    python validation/theory_onset.py [--out DIR] [--no-sem] [--quick]

Exits 1 if a check fails: the spectral-element method must agree to 1e-4 relative at
every ratio, exact and thin-film results within 2 % at mu_f/mu_s = 1000, and the gap must
grow as the ratio falls.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from wrinkletk import theory, theory_sem  # noqa: E402

RATIOS = [1.5, 2, 3, 5, 10, 20, 50, 100, 300, 1000, 3000, 1e4]
# The paper's reported states (Zhang 2021): (mu_ratio, eps_p, what it shows)
PAPER = [(5, 0.13, "Fig. 4a hexagons"), (5, 0.17, "Fig. 4b segmented labyrinth"),
         (10, 0.08, "Fig. 5 hexagons (ratio not stated; hexagon regime)"), (1000, 0.004, "Fig. 3a labyrinth")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).parent / "report" / "theory"))
    ap.add_argument("--no-sem", action="store_true", help="skip the spectral-element cross-check")
    ap.add_argument("--quick", action="store_true", help="accepted for the suite runner (the script is quick)")
    ap.add_argument("--full", action="store_true", help="accepted for the suite runner")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    rows = []
    for r in RATIOS:
        for conv in ("reference", "expanded"):
            t0 = time.perf_counter()
            o = theory.onset(r, 20.0, math.inf, conv)
            dt = time.perf_counter() - t0
            sem = math.nan if args.no_sem else theory_sem.neutral_curve(o.k_c, r, 20.0, math.inf, conv)
            rows.append(dict(mu_ratio=r, energy_per=conv, eps_c=o.eps_c, wavelength=o.wavelength,
                             eps_c_fvk=o.eps_c_fvk, wavelength_fvk=o.wavelength_fvk,
                             eps_ratio=o.eps_c / o.eps_c_fvk, wavelength_ratio=o.wavelength / o.wavelength_fvk,
                             sem_rel_diff=(sem - o.eps_c) / o.eps_c, seconds=dt))
    with open(out / "onset_table.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)

    lines = ["# Exact onset of wrinkling, K/mu = 20, half-space substrate", "",
             "| mu_f/mu_s | convention | eps_c | wavelength (h) | eps_c FvK | wavelength FvK | exact/FvK eps | "
             "exact/FvK wavelength | SEM rel. diff | time (s) |", "|" + "---|" * 10]
    for d in rows:
        lines.append(f"| {d['mu_ratio']:g} | {d['energy_per']} | {d['eps_c']:.5g} | {d['wavelength']:.4g} | "
                     f"{d['eps_c_fvk']:.5g} | {d['wavelength_fvk']:.4g} | {d['eps_ratio']:.4f} | "
                     f"{d['wavelength_ratio']:.4f} | {d['sem_rel_diff']:.1e} | {d['seconds']:.3f} |")
    lines += ["", "## The paper's states relative to the exact onset", "",
              "| state | mu_f/mu_s | eps_p | eps_p/eps_c reference | eps_p/eps_c expanded |", "|---|---|---|---|---|"]
    for r, e, what in PAPER:
        ref = theory.onset(r, energy_per="reference").eps_c
        exp = theory.onset(r, energy_per="expanded").eps_c
        lines.append(f"| {what} | {r} | {e} | {e / ref:.3f} | {e / exp:.3f} |")
    (out / "onset_table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))

    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for conv, style in (("reference", "-"), ("expanded", "--")):
        sel = [d for d in rows if d["energy_per"] == conv]
        r = [d["mu_ratio"] for d in sel]
        ax[0].loglog(r, [d["eps_c"] for d in sel], "k" + style, marker="o", ms=3, label=f"exact, {conv}")
        ax[0].loglog(r, [d["eps_c_fvk"] for d in sel], "C0" + style, label=f"thin film, {conv}")
        ax[1].semilogx(r, [d["wavelength"] for d in sel], "k" + style, marker="o", ms=3, label=f"exact, {conv}")
        ax[1].semilogx(r, [d["wavelength_fvk"] for d in sel], "C0" + style, label=f"thin film, {conv}")
    for r, e, what in PAPER:
        ax[0].plot(r, e, "r*", ms=9)
        ax[0].annotate(what.split(" (")[0], (r, e), textcoords="offset points", xytext=(5, 4), fontsize=7, color="r")
    ax[0].set_xlabel("mu_f / mu_s"); ax[0].set_ylabel("critical film expansion eps_c"); ax[0].legend(fontsize=8)
    ax[1].set_xlabel("mu_f / mu_s"); ax[1].set_ylabel("wavelength at onset (h, reference)"); ax[1].legend(fontsize=8)
    ax[1].set_yscale("log")
    fig.suptitle("Onset of wrinkling, compressible neo-Hookean bilayer (K/mu = 20); red: the paper's states")
    fig.tight_layout()
    fig.savefig(out / "onset.png", dpi=110)

    fig, ax = plt.subplots(figsize=(6, 4.2))
    for r in (5, 10, 100, 1000):
        o = theory.onset(r, energy_per="expanded")
        ks = o.k_c * np.geomspace(0.3, 3.0, 60)
        eps = [theory.neutral_curve(k, r, energy_per="expanded") for k in ks]
        ax.loglog(2 * math.pi / ks, eps, label=f"mu_f/mu_s = {r}")
        ax.plot(o.wavelength, o.eps_c, "k.", ms=8)
    ax.set_xlabel("wavelength (h)"); ax.set_ylabel("neutral eps_p (expanded)"); ax.legend(fontsize=8)
    ax.set_title("Neutral curves; dots: onset (eps_c, wavelength)")
    fig.tight_layout()
    fig.savefig(out / "neutral_curves.png", dpi=110)
    print(f"# wrote {out}/onset_table.csv, onset_table.md, onset.png, neutral_curves.png")

    failures = []
    if not args.no_sem:
        worst = max(abs(d["sem_rel_diff"]) for d in rows)
        if not worst < 1e-4:
            failures.append(f"spectral-element method differs by {worst:.2e} > 1e-4")
    for conv in ("reference", "expanded"):
        sel = [d for d in rows if d["energy_per"] == conv]
        at1000 = next(d for d in sel if d["mu_ratio"] == 1000)
        if not (abs(at1000["eps_ratio"] - 1) < 0.02 and abs(at1000["wavelength_ratio"] - 1) < 0.02):
            failures.append(f"{conv}: exact vs thin film at 1000 differ by more than 2 %")
        gaps = [abs(d["eps_ratio"] - 1) for d in sorted(sel, key=lambda d: -d["mu_ratio"])]
        if any(b <= a for a, b in zip(gaps, gaps[1:])):
            failures.append(f"{conv}: the exact/thin-film gap does not grow monotonically as the ratio falls")
    for f in failures:
        print(f"FAIL: {f}", file=sys.stderr)
    if failures:
        sys.exit(1)
    print("# all checks passed")


if __name__ == "__main__":
    main()
