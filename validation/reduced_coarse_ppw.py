"""Run time against error of the reduced model's coarse-to-fine start (``reduced.coarse_ppw``; issue 18 item 3).

For every scene of ``--scenes`` (those of validation/reduced_schemes.py: ``fig3c``, ``above``,
``fig5_seq``, ...), every noise seed of ``--seeds`` and every ``--coarse-ppw`` (0 = no coarse start,
the reference path: every step on the 16-point grid), one run with the scene's rtol and the
``--scheme`` (default lbfgs, the default scheme), timed by process CPU seconds (and wall) with the
1-min load average before and after (:func:`reduced_schemes.run`).  The coarse_ppw order rotates from
one (scene, seed) to the next so that a drift of the machine's load does not fall on one value.  A
warm-up run on a small box first compiles the Numba kernels (not recorded).

The "same answer" rule of validation/report/reduced/schemes.md, against the coarse_ppw = 0 run of the
same scene and seed: the same pattern label; the wavelength within 0.5 %; the energy not higher by more
than the larger of the seed-to-seed range of the reference energies (what the noise alone moves at
that rtol) and the rtol gap (the energy the tolerance leaves: the scene's rtol against the
``--tight-rtol`` run of the same seed and coarse_ppw, the largest over the ``--tight-seeds`` and
``--tight-ppw``); the defect count within the reference runs' range over the seeds.

With ``--dist-gap scene=g,...`` the table adds the distribution rule of coarse_ppw.md ("Distributions
over 10 seeds", :func:`judge_dist`): per scene and coarse_ppw, over the seeds it shares with the
reference, the same labels, the mean wavelength within 0.5 %, the mean energy not higher than
max(2 standard errors of the reference mean, g), the mean defect count within 2 Welch standard errors;
and the CPU ratio to coarse_ppw 8 per seed (mean, range); it is also written to <name>_summary.csv.

Writes <name>.csv (one row per run), <name>_table.md (runs, per-coarse_ppw summary and verdict,
the command, load) and <name>.png (CPU s against energy error and defects) in ``--out``; the
discussion is in validation/report/reduced/coarse_ppw.md.

    NUMBA_NUM_THREADS=1 python validation/reduced_coarse_ppw.py --out validation/report/reduced
    NUMBA_NUM_THREADS=1 python validation/reduced_coarse_ppw.py --scenes fig3c,above --seeds 0,1,2,3,4,5,6,7,8,9 \
        --coarse-ppw 0,6,8 --dist-gap fig3c=0.0084,above=0.0032 --name coarse_ppw_dist --out /work/runs/ppw2
"""

import argparse
import csv
import math
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from reduced_schemes import run, scenes  # noqa: E402

KEY = ("scene", "coarse_ppw", "seed", "rtol")
TEXT = ("scene", "scheme", "grid", "coarse_grid", "stop", "pattern")


def read_rows(path):
    def num(v):
        for f in (int, float):
            try:
                return f(v)
            except ValueError:
                pass
        return v

    with open(path) as fh:
        return [{k: (v if k in TEXT else num(v)) for k, v in r.items()} for r in csv.DictReader(fh)]


def write_csv(path, rows):
    fields = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=fields)
        wr.writeheader()
        wr.writerows(rows)


def judge(rows, rtols):
    """Per scene: the reference spread (coarse_ppw 0 over seeds) and per (scene, coarse_ppw) the
    comparison with the reference run of each seed.  ``rtols``: scene -> the scene's rtol (the rows at
    other rtols are the --tight-rtol runs)."""
    out = {}
    for scene in dict.fromkeys(r["scene"] for r in rows):
        at = [r for r in rows if r["scene"] == scene and r["rtol"] == rtols[scene]]
        ref = {r["seed"]: r for r in at if r["coarse_ppw"] == 0}
        if not ref:
            continue
        e = [r["energy"] for r in ref.values()]
        d = [r["defects"] for r in ref.values()]
        tight = [r for r in rows if r["scene"] == scene and r["rtol"] < rtols[scene]]
        gaps = []  # (tight run, the energy the scene's rtol leaves above it / |E|)
        for t in tight:
            base = next((r for r in at if r["seed"] == t["seed"] and r["coarse_ppw"] == t["coarse_ppw"]), None)
            if base:
                gaps.append((t, (base["energy"] - t["energy"]) / abs(t["energy"])))
        gap = max((g for _, g in gaps), default=None)
        e_range = (max(e) - min(e)) / abs(float(np.mean(e)))
        allow = max(e_range, gap or 0.0)
        s = {"ref_seeds": sorted(ref), "e_range": e_range, "allow": allow, "d_lo": min(d), "d_hi": max(d),
             "d_mean": float(np.mean(d)), "d_sd": float(np.std(d, ddof=1)) if len(d) > 1 else math.nan,
             "rtol_gap": gap, "gaps": gaps, "per": {}}
        for cp in sorted(dict.fromkeys(r["coarse_ppw"] for r in at)):
            runs = [r for r in at if r["coarse_ppw"] == cp and r["seed"] in ref]
            cmp = []
            for r in runs:
                r0 = ref[r["seed"]]
                de = (r["energy"] - r0["energy"]) / abs(r0["energy"])
                dl = abs(r["wavelength"] / r0["wavelength"] - 1)
                ok = {"pattern": r["pattern"] == r0["pattern"], "wavelength": dl <= 5e-3,
                      "energy": de <= allow, "defects": s["d_lo"] <= r["defects"] <= s["d_hi"]}
                cmp.append({"seed": r["seed"], "de": de, "dl": dl, "ok": ok})
            cpu = [r["cpu_s"] for r in runs]
            s["per"][cp] = {"runs": runs, "cmp": cmp, "cpu_mean": float(np.mean(cpu)), "cpu_min": min(cpu),
                            "cpu_max": max(cpu), "wall_mean": float(np.mean([r["wall_s"] for r in runs])),
                            "steps": float(np.mean([r["coarse_steps"] for r in runs])),
                            "fine": float(np.mean([r["fine_steps"] for r in runs])),
                            "de_max": max(c["de"] for c in cmp), "de_mean": float(np.mean([c["de"] for c in cmp])),
                            "dl_max": max(c["dl"] for c in cmp),
                            "d": [r["defects"] for r in runs],
                            "pass": all(all(c["ok"].values()) for c in cmp),
                            "fails": sorted({k for c in cmp for k, v in c["ok"].items() if not v})}
        out[scene] = s
    return out



def welch(a, b):
    """(mean(a) - mean(b), sqrt(var(a)/n_a + var(b)/n_b)) with sample variances (ddof 1)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    va = float(np.var(a, ddof=1)) if len(a) > 1 else 0.0
    vb = float(np.var(b, ddof=1)) if len(b) > 1 else 0.0
    return float(a.mean() - b.mean()), math.sqrt(va / len(a) + vb / len(b))


def judge_dist(rows, rtols, gaps, base_ppw=8.0):
    """The distribution rule (coarse_ppw.md, "Distributions over 10 seeds"), per scene and coarse_ppw
    against coarse_ppw 0 over the seeds both have: (1) every run has the label of the reference run of
    its seed; (2) |mean lambda - mean lambda_ref| <= 0.5 % of mean lambda_ref; (3) mean E - mean E_ref
    <= max(2 SE_ref, g) |mean E_ref|, SE_ref = sd(E_ref)/sqrt(n)/|mean E_ref| and g = ``gaps[scene]``
    (the reference path's rtol gap, fixed before the runs); (4) |mean d - mean d_ref| <= 2 x the Welch
    standard error sqrt(s^2/n + s_ref^2/n) (if that is 0: equal means).  Also the per-seed CPU ratio to
    ``base_ppw`` (the present default) of the same seed."""
    out = {}
    for scene in dict.fromkeys(r["scene"] for r in rows):
        at = [r for r in rows if r["scene"] == scene and r["rtol"] == rtols[scene]]
        ref = {r["seed"]: r for r in at if r["coarse_ppw"] == 0}
        if not ref or scene not in gaps:
            continue
        base = {r["seed"]: r for r in at if r["coarse_ppw"] == base_ppw}
        res = {}
        for cp in sorted(dict.fromkeys(r["coarse_ppw"] for r in at)):
            runs = {r["seed"]: r for r in at if r["coarse_ppw"] == cp and r["seed"] in ref}
            sd = sorted(runs)
            n = len(sd)
            R = [ref[k] for k in sd]
            L = [runs[k] for k in sd]
            e0 = np.array([r["energy"] for r in R])
            e = np.array([r["energy"] for r in L])
            lam0 = float(np.mean([r["wavelength"] for r in R]))
            lam = float(np.mean([r["wavelength"] for r in L]))
            se_ref = (float(np.std(e0, ddof=1)) / math.sqrt(n) if n > 1 else 0.0) / abs(float(e0.mean()))
            allow = max(2 * se_ref, gaps[scene])
            de = (float(e.mean()) - float(e0.mean())) / abs(float(e0.mean()))
            de_diff, de_se = welch(e, e0)
            dd, dd_se = welch([r["defects"] for r in L], [r["defects"] for r in R])
            dlam = lam / lam0 - 1
            labels = [r["pattern"] == ref[r["seed"]]["pattern"] for r in L]
            ok = {"pattern": all(labels), "wavelength": abs(dlam) <= 5e-3, "energy": de <= allow,
                  "defects": abs(dd) <= 2 * dd_se if dd_se > 0 else dd == 0}
            ratios = [runs[k]["cpu_s"] / base[k]["cpu_s"] for k in sd if k in base]
            res[cp] = {"seeds": sd, "n": n, "labels": sum(labels), "lam": lam, "lam0": lam0, "dlam": dlam,
                       "E": float(e.mean()), "E0": float(e0.mean()), "dE": de, "se_ref": se_ref, "allow": allow,
                       "dE_z": de_diff / de_se if de_se > 0 else math.nan,
                       "d": float(np.mean([r["defects"] for r in L])),
                       "d_sd": float(np.std([r["defects"] for r in L], ddof=1)) if n > 1 else math.nan,
                       "d0": float(np.mean([r["defects"] for r in R])), "dd": dd, "dd_se": dd_se,
                       "cpu": float(np.mean([r["cpu_s"] for r in L])),
                       "cpu_min": min(r["cpu_s"] for r in L), "cpu_max": max(r["cpu_s"] for r in L),
                       "ratio": float(np.mean(ratios)) if ratios else math.nan,
                       "ratio_min": min(ratios, default=math.nan), "ratio_max": max(ratios, default=math.nan),
                       "steps": float(np.mean([r["coarse_steps"] for r in L])),
                       "fine": float(np.mean([r["fine_steps"] for r in L])),
                       "load": (min(min(r["load_before"], r["load_after"]) for r in L),
                                max(max(r["load_before"], r["load_after"]) for r in L)),
                       "ok": ok, "pass": all(ok.values()), "fails": [k for k, v in ok.items() if not v]}
        out[scene] = res
    return out


def dist_md(dist, gaps):
    """The distribution table (markdown lines)."""
    lines = ["Distributions over the seeds against coarse_ppw 0 (the rule of coarse_ppw.md, \"Distributions "
             "over 10 seeds\"): labels = runs with the reference label of their seed; dlam = mean lambda / mean "
             "lambda_ref - 1 (<= 0.5 %); dE = (mean E - mean E_ref)/|mean E_ref| <= allowance = max(2 SE_ref, g); "
             "defects mean (sd), d - d_ref against 2 Welch SE; CPU ratio = mean over seeds of CPU / CPU at 8 "
             "of the same seed (min..max); z_E = (mean E - mean E_ref) / Welch SE of the energies (not part of "
             "the rule).", "",
             "| scene | coarse_ppw | n | labels | mean lambda h (dlam) | mean E (dE) | allowance (2 SE_ref / g) "
             "| z_E | defects mean (sd) | d - d_ref (2 SE) | CPU s mean (min..max) | CPU ratio to 8 (min..max) "
             "| coarse + fine steps | load | passes |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for scene, res in dist.items():
        for cp, p in res.items():
            lines.append("| " + " | ".join([
                scene, f"{cp:g}", str(p["n"]), f"{p['labels']}/{p['n']}", f"{p['lam']:.4f} ({100 * p['dlam']:+.3f} %)",
                f"{p['E']:.7g} ({100 * p['dE']:+.3f} %)",
                f"{100 * p['allow']:.3f} % ({100 * 2 * p['se_ref']:.3f} / {100 * gaps[scene]:.2f} %)",
                f"{p['dE_z']:+.2f}" if cp else "-",
                f"{p['d']:.1f} ({p['d_sd']:.1f})", f"{p['dd']:+.1f} ({2 * p['dd_se']:.1f})" if cp else "-",
                f"{p['cpu']:.1f} ({p['cpu_min']:.1f}..{p['cpu_max']:.1f})",
                f"{p['ratio']:.2f} ({p['ratio_min']:.2f}..{p['ratio_max']:.2f})",
                f"{p['steps']:.0f} + {p['fine']:.0f}", f"{p['load'][0]:.1f}-{p['load'][1]:.1f}",
                ("yes" if p["pass"] else "no: " + ", ".join(p["fails"])) if cp else "(reference)"]) + " |")
    return lines


def write_md(path, rows, verdict, command, fftw_threads, dist=None, gaps=None):
    hdr = ["scene", "coarse_ppw", "seed", "rtol", "grid (coarse)", "coarse + fine steps", "CPU s", "wall s",
           "energy", "pattern", "defects", "psi6", "wavelength h", "load"]
    lines = ["# Reduced model: coarse_ppw run time against error (issue 18 item 3)", "",
             "Command:", "", "```bash", command, "```", "",
             f"Machine: {os.cpu_count()} cores; NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS', 'unset')}, "
             f"FFTW threads {fftw_threads}; CPU = process CPU seconds of the run, wall beside it; load = 1-min "
             "load average before/after the run.", "",
             "| " + " | ".join(hdr) + " |", "|" + "---|" * len(hdr)]
    for r in rows:
        lines.append("| " + " | ".join([
            r["scene"], f"{r['coarse_ppw']:g}", str(r["seed"]), f"{r['rtol']:g}",
            f"{r['grid']} ({r['coarse_grid'] if r['coarse_ppw'] else '-'})",
            f"{r['coarse_steps']} + {r['fine_steps']}", f"{r['cpu_s']:.1f}", f"{r['wall_s']:.1f}",
            f"{r['energy']:.8g}", r["pattern"], str(r["defects"]), f"{r['psi6']:.3f}", f"{r['wavelength']:.3f}",
            f"{r['load_before']:.2f}/{r['load_after']:.2f}"]) + " |")
    lines += ["", "Summary against coarse_ppw 0 of the same seed (dE = (E - E_0)/|E_0|, dlam = |lam/lam_0 - 1|; "
              "energy allowance = the larger of the range of the coarse_ppw-0 energies over the seeds / |mean| "
              "and the rtol gap (the energy the scene's rtol leaves above the --tight-rtol state of the same "
              "seed and coarse_ppw, the largest measured); defects allowed = the coarse_ppw-0 range over the "
              "seeds):", "",
              "| scene | coarse_ppw | CPU s mean (min..max) | wall s mean | coarse + fine steps (mean) | "
              "dE max (mean) | seed range / rtol gap of E | dlam max | defects (per seed) | ref. defects | same answer |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for scene, s in verdict.items():
        for cp, p in s["per"].items():
            lines.append("| " + " | ".join([
                scene, f"{cp:g}", f"{p['cpu_mean']:.1f} ({p['cpu_min']:.1f}..{p['cpu_max']:.1f})",
                f"{p['wall_mean']:.1f}", f"{p['steps']:.0f} + {p['fine']:.0f}",
                f"{100 * p['de_max']:+.3f} % ({100 * p['de_mean']:+.3f} %)",
                f"{100 * s['e_range']:.3f} % / {100 * (s['rtol_gap'] or math.nan):.3f} %",
                f"{100 * p['dl_max']:.3f} %", ", ".join(map(str, p["d"])),
                f"{s['d_lo']}..{s['d_hi']} (mean {s['d_mean']:.1f}, sd {s['d_sd']:.1f})",
                "yes" if p["pass"] else "no: " + ", ".join(p["fails"])]) + " |")
    lines += ["", "Energy the scene's rtol leaves above the --tight-rtol state of the same seed and coarse_ppw "
              "(the rtol gap; the table's value is the largest):", ""]
    for scene, s in verdict.items():
        for t, g in s["gaps"]:
            lines.append(f"- {scene}, seed {t['seed']}, coarse_ppw {t['coarse_ppw']:g}, rtol {t['rtol']:g}: "
                         f"{100 * g:.4f} % of |E| (E {t['energy']:.8g}, {t['pattern']}, {t['defects']} defects)")
    if dist:
        lines += [""] + dist_md(dist, gaps)
    path.write_text("\n".join(lines) + "\n")



def write_dist_csv(path, dist):
    rows = []
    for scene, res in dist.items():
        for cp, p in res.items():
            rows.append({"scene": scene, "coarse_ppw": cp, "n": p["n"], "seeds": " ".join(map(str, p["seeds"])),
                         "labels_same": p["labels"], "lambda_mean": p["lam"], "lambda_ref_mean": p["lam0"],
                         "dlambda": p["dlam"], "E_mean": p["E"], "E_ref_mean": p["E0"], "dE": p["dE"],
                         "se_ref": p["se_ref"], "allowance": p["allow"], "z_E": p["dE_z"],
                         "defects_mean": p["d"], "defects_sd": p["d_sd"], "defects_ref_mean": p["d0"],
                         "d_minus_ref": p["dd"], "welch_se": p["dd_se"], "cpu_mean": p["cpu"],
                         "cpu_min": p["cpu_min"], "cpu_max": p["cpu_max"], "cpu_ratio_to_8": p["ratio"],
                         "cpu_ratio_min": p["ratio_min"], "cpu_ratio_max": p["ratio_max"],
                         "coarse_steps_mean": p["steps"], "fine_steps_mean": p["fine"],
                         "load_min": p["load"][0], "load_max": p["load"][1],
                         **{f"ok_{k}": v for k, v in p["ok"].items()}, "passes": p["pass"] if cp else ""})
    write_csv(path, rows)


def plot(path, verdict):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(1, 2, figsize=(11, 4))
    for scene, s in verdict.items():
        cps = list(s["per"])
        cpu = [s["per"][c]["cpu_mean"] for c in cps]
        de = [100 * s["per"][c]["de_max"] for c in cps]
        ln, = axs[0].plot(cpu, de, "o-", label=f"{scene} (allowance {100 * s['allow']:.3f} %)")
        for c, x, y in zip(cps, cpu, de):
            axs[0].annotate(f"{c:g}", (x, y), textcoords="offset points", xytext=(4, 4), fontsize=8)
        for c, x in zip(cps, cpu):
            axs[1].plot([x] * len(s["per"][c]["d"]), s["per"][c]["d"], "o", color=ln.get_color(), ms=4)
        axs[1].fill_between([min(cpu), max(cpu)], s["d_lo"], s["d_hi"], color=ln.get_color(), alpha=0.15)
    axs[0].axhline(0, color="k", lw=0.5)
    axs[0].set_xscale("log")
    axs[0].set_xlabel("CPU s (mean over seeds; label = coarse_ppw)")
    axs[0].set_ylabel("max over seeds of (E - E_0)/|E_0|, %")
    axs[0].legend(fontsize=8)
    axs[1].set_xscale("log")
    axs[1].set_xlabel("CPU s (mean over seeds)")
    axs[1].set_ylabel("defects per seed (band: coarse_ppw 0 range)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", default="fig3c,above,fig5_seq")
    ap.add_argument("--seeds", default="0,1,2,3")
    ap.add_argument("--coarse-ppw", default="0,6,7,8", help="comma list; 0 = no coarse start (the reference)")
    ap.add_argument("--scheme", default="lbfgs")
    ap.add_argument("--tight-rtol", type=float, default=0.0,
                    help="also run the --tight-seeds of the --tight-scenes at this rtol with each --tight-ppw "
                         "(the energy the tolerance leaves)")
    ap.add_argument("--tight-scenes", default="", help="comma list (default: all --scenes)")
    ap.add_argument("--tight-seeds", default="0", help="comma list of the noise seeds of the --tight-rtol runs")
    ap.add_argument("--tight-ppw", default="8", help="comma list of coarse_ppw of the --tight-rtol runs")
    ap.add_argument("--box", type=float, default=800.0)
    ap.add_argument("--fftw-threads", type=int, default=1, help="FFTW threads of the grids (default 1)")
    ap.add_argument("--out", type=Path, default=Path("validation/report/reduced"))
    ap.add_argument("--name", default="coarse_ppw")
    ap.add_argument("--append", action="store_true",
                    help="keep the rows of an existing <name>.csv and skip the runs it already has "
                         "(resume, extra values)")
    ap.add_argument("--dist-gap", default="",
                    help="scene=g,...: the rtol gap g (fraction of |E|) of the distribution rule per scene; "
                         "with it the table adds the distribution verdict (judge_dist), e.g. fig3c=0.0084,above=0.0032")
    ap.add_argument("--replot", default="", help="only redraw the table and figure from <name>.csv, stating this "
                                                 "command as the one that produced it")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    sc = scenes(a.box)
    names = [n for n in a.scenes.split(",") if n]
    rtols = {n: float(next(o for o in sc[n] if o.startswith("reduced.rtol=")).split("=")[1]) for n in sc}
    csv_path = a.out / f"{a.name}.csv"
    rows = read_rows(csv_path) if (a.append or a.replot) and csv_path.exists() else []
    command = a.replot or ("NUMBA_NUM_THREADS=1 python validation/reduced_coarse_ppw.py "
                           + " ".join(argv or sys.argv[1:]))
    if not a.replot:
        from wrinkletk.reduced import grid as grid_mod

        grid_mod._THREADS = a.fftw_threads
        run("warm-up", ["geometry.Lx=60", "geometry.Ly=60", "loading.eps_p=[0.08]"], a.scheme, 0,
            ["reduced.coarse_ppw=8"])
        cps = [float(c) for c in a.coarse_ppw.split(",") if c]
        jobs = [(n, seed, None) for seed in (int(x) for x in a.seeds.split(",") if x) for n in names]
        tight_ppw = [float(c) for c in a.tight_ppw.split(",") if c]
        jobs += [(n, int(sd), a.tight_rtol) for sd in a.tight_seeds.split(",") if sd
                 for n in (a.tight_scenes.split(",") if a.tight_scenes else names) if n] if a.tight_rtol else []
        done = {tuple(r[k] for k in KEY) for r in rows}
        for i, (name, seed, rtol) in enumerate(jobs):
            order = cps[i % len(cps):] + cps[:i % len(cps)] if rtol is None else tight_ppw
            for cp in order:
                extra = [f"reduced.coarse_ppw={cp:g}"] + ([f"reduced.rtol={rtol}"] if rtol else [])
                if (name, cp, seed, rtol or rtols[name]) in done:
                    continue
                r = run(name, sc[name], a.scheme, seed, extra)
                rows.append(r)
                print("  ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in r.items()),
                      file=sys.stderr, flush=True)
                write_csv(csv_path, rows)
    rows.sort(key=lambda r: (names.index(r["scene"]) if r["scene"] in names else len(names),
                             r["rtol"] != rtols[r["scene"]], r["coarse_ppw"], r["seed"]))
    verdict = judge(rows, rtols)
    gaps = {k: float(v) for k, v in (kv.split("=") for kv in a.dist_gap.split(",") if kv)}
    dist = judge_dist(rows, rtols, gaps) if gaps else None
    write_md(a.out / f"{a.name}_table.md", rows, verdict, command, a.fftw_threads, dist, gaps)
    if dist:
        write_dist_csv(a.out / f"{a.name}_summary.csv", dist)
    plot(a.out / f"{a.name}.png", verdict)
    return verdict


if __name__ == "__main__":
    main()
