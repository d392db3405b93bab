"""FE mesh defaults sized from the physics: onset error vs mesh size and run time (issue 16, item 2).

For each mu_f/mu_s and each substrate mesh (fe.depth_wavelengths, fe.grading, fe.max_aspect)
at a given in-plane resolution (fe.elements_per_wavelength), the FE onset of a periodic
plane-strain strip (:func:`wrinkletk.fe.onset.fe_onset`: five strips L = lambda (1 + s),
s = 0, +-5, +-10 %, quartic fit of the neutral curve) is compared with the exact theory

* at the SAME depth H and roller bottom (``theory.onset(depth=H)``): the discretisation error;
* at H = inf (the half-space): what a user of the default scene gets, discretisation and
  truncation of the substrate together.

Each Fourier mode decays into the substrate like exp(-k z), so the wrinkle field at depth
H = d lambda is exp(-2 pi d) of its surface value (d = 0.5: 4.3e-2, 1: 1.9e-3, 2: 3.5e-6).

Besides the strip DOF and the strip run time, each row gives the mesh size of the scene a new
user meets: the periodic box Lx = Ly = 2 theory wavelengths of that mu with these keys
(:func:`wrinkletk.fe.mesh.scene_mesh_size`; DOF = 3 x nodes, before periodic identification).

    NUMBA_NUM_THREADS=1 python validation/fe_mesh_defaults.py --mu-ratios 5,10 --csv /tmp/a.csv
    NUMBA_NUM_THREADS=1 python validation/fe_mesh_defaults.py --mu-ratios 100,1000 --csv /tmp/b.csv
    python validation/fe_mesh_defaults.py --merge /tmp/a.csv /tmp/b.csv [--fe-run DIR ...]

The last writes validation/report/fe/fe_mesh_defaults.{csv,md,png} (``--out`` to change).
``--fe-run DIR`` adds the summary.json of a ``wrinkletk fe`` run to the md.  Times: wall
clock on a shared 2-core machine (indicative only).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from pathlib import Path

import numpy as np

from wrinkletk import theory
from wrinkletk.fe.mesh import scene_mesh_size
from wrinkletk.fe.onset import fe_onset
from wrinkletk.fe.output import write_csv
from wrinkletk.scene import Scene

BASE = (4.0, 1.3, 1.0)  # today's defaults: depth_wavelengths, grading, max_aspect
DEPTHS = (0.5, 0.75, 1.0, 1.5, 2.0, 4.0)
GRADINGS = (1.0, 1.3, 1.5, 2.0)
ASPECTS = (1.0, 2.0, 3.0, 5.0, 8.0)
COMBOS = [(d, g, a) for d in (0.75, 1.0, 1.5) for g in (1.5, 2.0) for a in (3.0, 8.0)] + [(0.5, 2.0, 8.0), (1.0, 1.5, 5.0)]
SHIFT_TOL = 1e-3  # largest change of eps_c^FE and lambda^FE from today's substrate mesh
THRESHOLD = 3e-3  # |eps_c^FE / eps_c^inf - 1| and |lambda^FE / lambda^inf - 1| (see the md)


def configs() -> list[tuple[float, float, float]]:
    """One-at-a-time sweeps around today's defaults, then combined substrate coarsenings."""
    out = [BASE]
    out += [(d, BASE[1], BASE[2]) for d in DEPTHS]
    out += [(BASE[0], g, BASE[2]) for g in GRADINGS]
    out += [(BASE[0], BASE[1], a) for a in ASPECTS]
    out += COMBOS
    seen, uniq = set(), []
    for c in out:
        if c not in seen:
            seen.add(c)
            uniq.append(c)
    return uniq


def box_size(mu: float, depth_w: float, grading: float, aspect: float, epw: float) -> dict:
    """scene_mesh_size of the periodic 2-wavelength box at this mu with these fe keys."""
    lam = theory.onset(mu).wavelength
    sc = Scene.default().with_overrides([
        f"material.mu_ratio={mu}", f"geometry.Lx={2 * lam}", f"geometry.Ly={2 * lam}", "fe.boundary='periodic'",
        f"fe.depth_wavelengths={depth_w}", f"fe.grading={grading}", f"fe.max_aspect={aspect}",
        f"fe.elements_per_wavelength={epw}"])
    return scene_mesh_size(sc, lam)


def measure(mu: float, cfg: tuple[float, float, float], epw: float) -> dict:
    """One fe_onset run and its errors against the theory at the same depth and at H = inf."""
    d, g, a = cfg
    th_inf = theory.onset(mu)
    t0 = time.perf_counter()
    r = fe_onset(mu, elements_per_wavelength=epw, depth_wavelengths=d, grading=g, max_aspect=a)
    dt = time.perf_counter() - t0
    mid = r["strips"][len(r["strips"]) // 2]
    box = box_size(mu, d, g, a, epw)
    return dict(
        mu_ratio=mu, elements_per_wavelength=epw, depth_wavelengths=d, grading=g, max_aspect=a,
        strip_dof=mid["dof"], box_nz=box["nz"], box_dof=3 * box["nodes"],
        eps_c_fe=r["eps_c_fe"], eps_c_theory_H=r["eps_c_theory"], eps_c_theory_inf=th_inf.eps_c,
        eps_err_H=r["eps_c_fe"] / r["eps_c_theory"] - 1, eps_err_inf=r["eps_c_fe"] / th_inf.eps_c - 1,
        wavelength_fe=r["wavelength_fe"], wavelength_theory_H=r["wavelength_theory"],
        wavelength_theory_inf=th_inf.wavelength,
        wl_err_H=r["wavelength_fe"] / r["wavelength_theory"] - 1,
        wl_err_inf=r["wavelength_fe"] / th_inf.wavelength - 1,
        theory_depth_effect=r["eps_c_theory"] / th_inf.eps_c - 1, seconds=dt)


def run(mus: list[float], epws: list[float], extra_epw_mu: float | None, csv_path: Path, only: list | None) -> None:
    rows = []
    for mu in mus:
        for epw in epws if mu == extra_epw_mu else epws[:1]:
            cfgs = configs() if epw == epws[0] else [BASE] + COMBOS
            for cfg in (only if only else cfgs):
                row = measure(mu, cfg, epw)
                rows.append(row)
                print(f"mu {mu:g} epw {epw:g} H/lam {cfg[0]:g} g {cfg[1]:g} a {cfg[2]:g}: strip {row['strip_dof']} "
                      f"box {row['box_dof']} eps_err H {row['eps_err_H']:+.2e} inf {row['eps_err_inf']:+.2e} "
                      f"wl inf {row['wl_err_inf']:+.2e} {row['seconds']:.1f} s", flush=True)
                write_csv(csv_path, rows)


KEY = ("mu_ratio", "elements_per_wavelength", "depth_wavelengths", "grading", "max_aspect")


def read_rows(paths: list[str]) -> list[dict]:
    """Rows of the raw csv files; a mesh measured again in a later file replaces the earlier row
    (e.g. a re-timing of the first run of a process, whose time includes the Numba compilation)."""
    rows: dict[tuple, dict] = {}
    for p in paths:
        with open(p, newline="") as f:
            for r in csv.DictReader(f):
                r = {k: float(v) for k, v in r.items()}
                rows[tuple(r[k] for k in KEY)] = r
    return sorted(rows.values(), key=lambda r: tuple(r[k] for k in KEY))


def passes(r: dict, thr: float = THRESHOLD) -> bool:
    return abs(r["eps_err_inf"]) <= thr and abs(r["wl_err_inf"]) <= thr


def shift(r: dict, base: dict) -> float:
    """Relative change of eps_c^FE from today's substrate mesh at the same mu and epw."""
    return r["eps_c_fe"] / base["eps_c_fe"] - 1


def wl_shift(r: dict, base: dict) -> float:
    """Relative change of the FE wavelength from today's substrate mesh at the same mu and epw."""
    return r["wavelength_fe"] / base["wavelength_fe"] - 1


def acceptable(r: dict, base: dict, tol: float = SHIFT_TOL) -> bool:
    """eps_c^FE and lambda^FE within ``tol`` of today's mesh, and within THRESHOLD of the half-space
    wherever today's mesh is."""
    close = abs(shift(r, base)) <= tol and abs(wl_shift(r, base)) <= tol
    return close and (passes(r) or not passes(base))


def propose(rows: list[dict], epw: float = 10.0) -> tuple[tuple | None, list]:
    """The (depth, grading, aspect) with the fewest mu-10 box DOF that is measured at every mu at
    ``epw`` and :func:`acceptable` at every (mu, elements per wavelength) where it is measured; and
    the sorted list of all such (box DOF, config)."""
    mus = sorted({r["mu_ratio"] for r in rows if r["elements_per_wavelength"] == epw})
    base = {(r["mu_ratio"], r["elements_per_wavelength"]): r for r in rows
            if (r["depth_wavelengths"], r["grading"], r["max_aspect"]) == BASE}
    by_cfg: dict[tuple, list] = {}
    for r in rows:
        by_cfg.setdefault((r["depth_wavelengths"], r["grading"], r["max_aspect"]), []).append(r)
    ok = []
    for cfg, per in by_cfg.items():
        covered = {r["mu_ratio"] for r in per if r["elements_per_wavelength"] == epw} == set(mus)
        fine = all(acceptable(r, base[(r["mu_ratio"], r["elements_per_wavelength"])]) for r in per
                   if (r["mu_ratio"], r["elements_per_wavelength"]) in base)
        if covered and fine:
            ok.append((box_size(10.0, *cfg, epw)["nodes"] * 3, cfg))
    ok.sort()
    return (ok[0][1] if ok else None), ok


def fmt_row(r: dict, base: dict | None) -> str:
    s = f"{shift(r, base):+.1e} / {wl_shift(r, base):+.1e}" if base else ""
    return (f"| {r['mu_ratio']:g} | {r['elements_per_wavelength']:g} | {r['depth_wavelengths']:g} | {r['grading']:g} | "
            f"{r['max_aspect']:g} | {int(r['strip_dof'])} | {int(r['box_nz'])} | {int(r['box_dof'])} | "
            f"{r['eps_c_fe']:.6f} | {r['eps_err_H']:+.2e} | {r['eps_err_inf']:+.2e} | {s} | "
            f"{r['wl_err_H']:+.2e} | {r['wl_err_inf']:+.2e} | {r['theory_depth_effect']:+.1e} | {r['seconds']:.1f} |")


def fe_run_lines(dirs: list[str]) -> list[str]:
    lines = []
    for d in dirs:
        p = Path(d) / "summary.json"
        if not p.exists():
            lines.append(f"- `{d}`: no summary.json (run did not finish)")
            continue
        s = json.loads(p.read_text())
        lines.append(f"- `{d}`: " + ", ".join(f"{k} = {s[k]}" for k in s if not isinstance(s[k], (dict, list)))[:1500])
    return lines


def plot(rows: list[dict], cfg, png: Path) -> None:
    """|eps_c error| vs box DOF and vs strip time, |wavelength error| vs box DOF (vs the half-space)."""
    import matplotlib.pyplot as plt

    mus = sorted({r["mu_ratio"] for r in rows})
    fig, axs = plt.subplots(1, 3, figsize=(16, 4.8))
    panels = ((axs[0], "box_dof", "eps_err_inf"), (axs[1], "seconds", "eps_err_inf"), (axs[2], "box_dof", "wl_err_inf"))
    for mu, c in zip(mus, plt.cm.viridis(np.linspace(0, 0.9, len(mus)))):
        for epw, mk in ((10.0, "o"), (8.0, "v"), (12.0, "^")):
            sel = [r for r in rows if r["mu_ratio"] == mu and r["elements_per_wavelength"] == epw]
            for i, (ax, xk, yk) in enumerate(panels):
                if not sel:
                    continue
                ax.scatter([r[xk] for r in sel], [max(abs(r[yk]), 1e-6) for r in sel], color=c, marker=mk, s=18,
                           label=f"mu {mu:g}, {epw:g} el/lambda" if i == 0 else None)
                for r in sel:
                    key = (r["depth_wavelengths"], r["grading"], r["max_aspect"])
                    y = max(abs(r[yk]), 1e-6)
                    if key == BASE:
                        ax.scatter([r[xk]], [y], facecolor="none", edgecolor="r", s=90)
                    if cfg and key == tuple(cfg):
                        ax.scatter([r[xk]], [y], marker="*", color="k", s=90)
    labels = (("DOF of the periodic 2-wavelength box", "|eps_c FE / eps_c half-space - 1|"),
              ("fe_onset wall time [s] (shared machine)", "|eps_c FE / eps_c half-space - 1|"),
              ("DOF of the periodic 2-wavelength box", "|lambda FE / lambda half-space - 1|"))
    for (ax, _, _), (xl, yl) in zip(panels, labels):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.axhline(THRESHOLD, color="grey", ls="--", lw=0.8)
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
    axs[0].legend(fontsize=7)
    fig.suptitle("FE onset error vs mesh size / time (red ring: today's substrate mesh, star: proposal)")
    fig.tight_layout()
    fig.savefig(png, dpi=110)


def report(rows: list[dict], out: Path, fe_runs: list[str], cmds: list[str], notes: str = "") -> None:
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "fe_mesh_defaults.csv", rows)
    cfg, ok = propose(rows)
    base = {(r["mu_ratio"], r["elements_per_wavelength"]): r for r in rows
            if (r["depth_wavelengths"], r["grading"], r["max_aspect"]) == BASE}
    head = ["| mu_f/mu_s | el./lambda | H/lambda | grading | max_aspect | strip DOF | box nz | box DOF (2 lambda) | "
            "eps_c FE | err vs theory(H) | err vs half-space | shift eps / lambda vs today's mesh | lambda err (H) | "
            "lambda err (inf) | theory depth effect | s |", "|" + "---|" * 16]
    lines = ["# FE mesh defaults sized from the physics (issue 16, item 2)", "", "Commands:", ""]
    lines += [f"    {c}" for c in cmds] + [""] + ([notes, ""] if notes else [])
    lines += ["Proposal (fewest mu-10 box DOF among the meshes measured at every mu at 10 el./lambda that move "
              f"eps_c^FE and lambda^FE by <= {SHIFT_TOL:g} from today's mesh at every (mu, el./lambda) measured and "
              f"stay within {THRESHOLD:g} of the half-space value wherever today's mesh does): "
              f"**depth_wavelengths, grading, max_aspect = {cfg}**", "",
              "Candidates passing (mu-10 box DOF, config): " + ", ".join(f"{n} {c}" for n, c in ok[:12]), ""]
    lines += ["## All runs", ""] + head
    lines += [fmt_row(r, base.get((r["mu_ratio"], r["elements_per_wavelength"]))) for r in rows]
    if fe_runs:
        lines += ["", "## wrinkletk fe runs (summary.json)", ""] + fe_run_lines(fe_runs)
    (out / "fe_mesh_defaults.md").write_text("\n".join(lines) + "\n")
    plot(rows, cfg, out / "fe_mesh_defaults.png")
    print(f"proposal {cfg}; wrote {out / 'fe_mesh_defaults.csv'}, .md, .png")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mu-ratios", default="5,10,100,1000")
    ap.add_argument("--epw", default="10,8,12", help="first: all meshes; others: today's + combos, at --epw-mu only")
    ap.add_argument("--epw-mu", type=float, default=10.0)
    ap.add_argument("--csv", help="measure and write the raw rows here")
    ap.add_argument("--merge", nargs="*", help="build the report from these raw csv files")
    ap.add_argument("--only", help="only these meshes, 'depth,grading,aspect;...' (e.g. '4,1.3,1' to re-time "
                    "today's mesh)")
    ap.add_argument("--fe-run", nargs="*", default=[])
    ap.add_argument("--command", action="append", default=[], help="command lines to quote in the md")
    ap.add_argument("--notes", help="a markdown file of findings to put after the commands")
    ap.add_argument("--out", default=str(Path(__file__).parent / "report" / "fe"))
    args = ap.parse_args(argv)
    if args.merge is None:
        csv_path = Path(args.csv or "/tmp/fe_mesh_defaults_raw.csv")
        run([float(v) for v in args.mu_ratios.split(",")], [float(v) for v in args.epw.split(",")], args.epw_mu,
            csv_path, [tuple(float(v) for v in c.split(",")) for c in args.only.split(";")] if args.only else None)
        args.merge = [str(csv_path)]
    notes = Path(args.notes).read_text().strip() if args.notes else ""
    report(read_rows(args.merge), Path(args.out), args.fe_run, args.command, notes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
