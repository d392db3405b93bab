"""FE from flat vs FE warm-started from the reduced model (issue 5 item 7): the saving.

    nice -n 10 python validation/fe_warmstart.py [--out DIR] [--report DIR] [--flat FE_DIR [--flat-log LOG]
                                                 [--flat-cpu S]] [--cross-mu MU [--cross-cells 2|4]]
                                                 [--set key=value]... [--tag TAG]

The scene (defaults below, overridable with --set) is a small periodic box: mu_ratio 10,
2 x 2 theory wavelengths, eps_p = 0.09 = 1.175 eps_c, Hex8 (F-bar), 6 elements per wavelength, depth
1 wavelength, direct solver (small enough for the shared 2-core machine).  ``--cross-mu MU``: instead
the periodic Hex20 box of validation/cross_models.py (``box_scene``, 5 per wavelength, depth 0.75
wavelength, 2 or 4 hexagonal cells), snapshots at 1.05, 1.15, 1.30 eps_c: the box on which the two
models agree at mu 5-10 (report/cross/cross_models.md), i.e. where a warm start can save work.  Runs (1) the reduced model (``wrinkletk screen``), (2) the FE
model from the flat state (or reads an earlier run of the same scene: ``--flat FE_DIR``, its
scene is checked -- without ``--set`` the scene IS the flat run's scene, e.g. a
validation/bench_fe_fig4.py output folder; if it is still running, the script waits for its
summary.json), (3) the FE model with ``--from-reduced`` on the reduced result.

Reported per run: increments, Newton iterations, Krylov iterations, wall and CPU time (process
time, all threads); per common snapshot eps_p: pattern label, counts, psi6, wavelength of both
FE runs and the top-surface field agreement: the Pearson correlation of the two height fields
and the rms difference, raw and (periodic boxes) after the best periodic translation (the
pattern may sit elsewhere in the box).  Krylov iterations: the solver's own total
(``solver.info["krylov_iterations"]``, every solve including failed increments and the warm-start
relaxation) for runs made here; for ``--flat`` the sum of the ``its`` of the ``solve:`` lines of
its ``--log-solves`` log (``--flat-log``), else the summary's count (converged increments only).
CPU time of a ``--flat`` run: ``--flat-cpu`` (e.g. the ps TIME of that process), else unknown.
Output: REPORT/fe_warmstart.md and .csv (default validation/report/fe).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import re
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
LAMBDA_C_MU10 = 11.181  # exact theory wavelength at mu_ratio 10, K/mu 20, expanded (wrinkletk theory)
EPS_C_MU10 = 0.07659  # eps_p = 0.09 below is 1.175 eps_c

DEFAULTS = [f"geometry.Lx={2 * LAMBDA_C_MU10}", f"geometry.Ly={2 * LAMBDA_C_MU10}", "material.mu_ratio=10.0",
            "loading.eps_p=[0.09]", "fe.element='hex8'", "fe.elements_per_wavelength=6",
            "fe.boundary='periodic'", "fe.depth_wavelengths=1.0", "fe.solver='direct'", "output.plots=false"]


def snapshot_field(folder: Path, snap: dict) -> np.ndarray:
    from wrinkletk.analysis import load_field

    return load_field(folder / Path(snap["field"]).name).w


def correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation of two fields on the same grid: <a' b'> / sqrt(<a'^2> <b'^2>), a' = a - <a>."""
    a, b = a - a.mean(), b - b.mean()
    den = math.sqrt(float(np.mean(a * a)) * float(np.mean(b * b)))
    return float(np.mean(a * b)) / den if den > 0 else math.nan


def krylov_from_log(path: Path) -> int:
    """Sum of the Krylov iterations of the ``solve: METHOD its N ...`` lines of a --log-solves log."""
    return sum(int(m.group(1)) for m in re.finditer(r"^  solve: \S+ its (\d+)", Path(path).read_text(), re.M))


def aligned_difference(a: np.ndarray, b: np.ndarray) -> tuple[float, tuple[int, int]]:
    """min over periodic grid shifts of rms(a - roll(b)), via the FFT cross-correlation."""
    a, b = a - a.mean(), b - b.mean()
    cc = np.real(np.fft.ifft2(np.fft.fft2(a) * np.conj(np.fft.fft2(b))))
    j, i = np.unravel_index(np.argmax(cc), cc.shape)
    d = a - np.roll(b, (j, i), axis=(0, 1))
    return float(np.sqrt(np.mean(d**2))), (int(j), int(i))


def row_of(name: str, s: dict, wall: float, cpu: float | None = None, krylov: int | None = None) -> dict:
    last = s["snapshots"][-1]
    return {"run": name, "wall_s": round(wall, 1), "cpu_s": None if cpu is None else round(cpu, 1),
            "increments": s.get("increments"), "failed_attempts": s.get("failed_attempts"),
            "newton_iterations": s.get("newton_iterations"), "relax_steps": s.get("relax_steps"),
            "krylov_iterations": s.get("krylov_iterations") if krylov is None else krylov,
            "dof": s.get("mesh", {}).get("dof"), "eps_p": last["eps_p"], "pattern": last["pattern"],
            "amplitude_rms": last["amplitude_rms"], "amplitude_ptp": last["amplitude_ptp"],
            "wavelength": last["wavelength"], "energy": last["energy"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="fe_warmstart_runs", help="folder for the three runs (must not exist)")
    ap.add_argument("--report", default=str(HERE / "report" / "fe"))
    ap.add_argument("--flat", help="an existing `wrinkletk fe` output folder of the same scene (from flat)")
    ap.add_argument("--flat-log", help="the --log-solves log of the --flat run (its Krylov iterations)")
    ap.add_argument("--flat-cpu", type=float, help="CPU seconds of the --flat run (measured outside)")
    ap.add_argument("--set", action="append", default=[], metavar="key=value")
    ap.add_argument("--cross-mu", type=float,
                    help="the scene: validation/cross_models.py's periodic Hex20 box (box_scene) at this mu_ratio, "
                         "snapshots at 1.05, 1.15, 1.30 eps_c (where the models agree: its report), then --set")
    ap.add_argument("--cross-cells", type=int, default=4, choices=(2, 4), help="hexagonal cells of the --cross-mu box")
    ap.add_argument("--tag", default="", help="report names fe_warmstart_TAG.md/.csv (default: fe_warmstart.md)")
    ap.add_argument("--modified-newton", action="store_true",
                    help="iterative solvers: the modified-Newton direction on an indefinite tangent "
                         "(linsolve._IterativeSolver.solve_descent; default: the exact step)")
    a = ap.parse_args(argv)

    from wrinkletk.fe.model import FEModel
    from wrinkletk.reduced.model import run_scene
    from wrinkletk.results import require_new_folder
    from wrinkletk.scene import Scene

    def flat_summary() -> dict:
        flat_dir = Path(a.flat)
        while not (flat_dir / "summary.json").is_file():  # an earlier run still going: wait for it
            time.sleep(30)
        return json.loads((flat_dir / "summary.json").read_text())

    if a.flat and not a.set:  # the scene of the flat run itself (its checkpoint while it is still running)
        ck = Path(a.flat) / "checkpoint.npz"
        if (Path(a.flat) / "summary.json").is_file() or not ck.is_file():
            raw_scene = flat_summary()["scene"]
        else:
            with np.load(ck, allow_pickle=False) as z:
                raw_scene = json.loads(str(z["meta"]))["scene"]
        # the reduced section stored with the FE run is not the FE's and may predate a default: today's
        scene = Scene.from_dict(raw_scene, source=str(Path(a.flat))).with_section_defaults("reduced")
    elif a.cross_mu is not None:
        sys.path.insert(0, str(HERE))
        import cross_models as cm

        scene = cm.box_scene(a.cross_mu, factors=(1.05, 1.15, 1.30), cells=a.cross_cells)[0].with_overrides(a.set)
    else:
        scene = Scene.default().with_overrides(DEFAULTS + a.set)
    if a.modified_newton:
        scene = scene.with_overrides(["fe.modified_newton=true"])
    out = require_new_folder(a.out)
    out.mkdir(parents=True)
    log = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    rows = []

    t0, c0 = time.perf_counter(), time.process_time()
    _, red = run_scene(scene, out / "reduced")
    t_red, c_red = time.perf_counter() - t0, time.process_time() - c0
    last = red["snapshots"][-1]
    rows.append({"run": "reduced", "wall_s": round(t_red, 1), "cpu_s": round(c_red, 1), "increments": None,
                 "failed_attempts": None, "newton_iterations": None, "relax_steps": None,
                 "krylov_iterations": None, "dof": None, "eps_p": last["eps_p"], "pattern": last["pattern"],
                 "amplitude_rms": last["amplitude_rms"], "amplitude_ptp": last["amplitude_ptp"],
                 "wavelength": last["wavelength"], "energy": last["energy"]})
    log(f"reduced: {t_red:.1f} s, {last['pattern']}")

    warm_dir = out / "fe_warm"
    t0, c0 = time.perf_counter(), time.process_time()
    m_warm = FEModel(scene, progress=log, from_reduced=out / "reduced")
    s_warm = m_warm.run(warm_dir)
    t_warm, c_warm = time.perf_counter() - t0, time.process_time() - c0
    warm_row = row_of("fe_warm", s_warm, t_warm, c_warm, int(m_warm.solver.info.get("krylov_iterations", 0)))
    log(f"fe warm: {t_warm:.0f} s")

    if a.flat:
        flat_dir = Path(a.flat)
        s_flat = flat_summary()
        if s_flat["scene"] != json.loads(json.dumps(scene.to_dict())):
            print(f"--flat {flat_dir}: its scene differs from this one", file=sys.stderr)
            return 2
        t_flat, c_flat = float(s_flat["runtime_s"]), a.flat_cpu
        kry_flat = krylov_from_log(Path(a.flat_log)) if a.flat_log else None
        flat_note = (f"read from {flat_dir} (its runtime_s; CPU time "
                     + (f"{c_flat:.0f} s measured outside" if c_flat is not None else "unknown")
                     + "; Krylov iterations " + (f"from {a.flat_log}" if a.flat_log else "of the summary") + ")")
    else:
        flat_dir = out / "fe_flat"
        t0, c0 = time.perf_counter(), time.process_time()
        m_flat = FEModel(scene, progress=log)
        s_flat = m_flat.run(flat_dir)
        t_flat, c_flat = time.perf_counter() - t0, time.process_time() - c0
        kry_flat = int(m_flat.solver.info.get("krylov_iterations", 0))
        flat_note = "run here"
    rows.append(row_of("fe_flat", s_flat, t_flat, c_flat, kry_flat))

    rows.append(warm_row)
    periodic = scene.fe.boundary == "periodic"
    cmp_rows = []
    warm_by_eps = {round(sn["eps_p"], 9): sn for sn in s_warm["snapshots"]}
    for sf in s_flat["snapshots"]:
        sw = warm_by_eps.get(round(sf["eps_p"], 9))
        if sw is None:
            continue
        wf, ww = snapshot_field(flat_dir, sf), snapshot_field(warm_dir, sw)
        scale = float(np.sqrt(np.mean((wf - wf.mean()) ** 2)))
        raw = float(np.sqrt(np.mean(((wf - wf.mean()) - (ww - ww.mean())) ** 2)))
        ali, shift = aligned_difference(wf, ww) if periodic else (raw, (0, 0))
        cmp_rows.append({"eps_p": sf["eps_p"], "pattern_flat": sf["pattern"], "pattern_warm": sw["pattern"],
                         "counts_flat": json.dumps(sf["counts"]), "counts_warm": json.dumps(sw["counts"]),
                         "psi6_flat": sf["psi6"], "psi6_warm": sw["psi6"],
                         "wavelength_flat": sf["wavelength"], "wavelength_warm": sw["wavelength"],
                         "amplitude_ptp_flat": sf["amplitude_ptp"], "amplitude_ptp_warm": sw["amplitude_ptp"],
                         "correlation": correlation(wf, ww),
                         "correlation_aligned": correlation(wf, np.roll(ww, shift, axis=(0, 1))),
                         "rms_diff": raw, "rms_diff_aligned": ali, "shift": list(shift), "rms_flat": scale,
                         "energy_flat": sf["energy"], "energy_warm": sw["energy"]})
    if not cmp_rows:
        print("no common snapshot eps_p between the flat and the warm run", file=sys.stderr)
        return 1
    load = os.getloadavg()

    rep = Path(a.report)
    stem = "fe_warmstart" + (f"_{a.tag}" if a.tag else "")
    rep.mkdir(parents=True, exist_ok=True)
    keys = list(rows[0])
    with open(rep / f"{stem}.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    with open(rep / f"{stem}_snapshots.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(cmp_rows[0]))
        w.writeheader()
        w.writerows(cmp_rows)
    sc = scene.to_dict()
    fmt = lambda v, f="{}": "-" if v is None else f.format(v)  # noqa: E731
    lines = [
        "# FE warm start from the reduced model vs FE from flat",
        "",
        f"Command: `nice -n 10 python validation/fe_warmstart.py --out {a.out}"
        + (f" --flat {a.flat}" if a.flat else "") + (f" --flat-log {a.flat_log}" if a.flat_log else "")
        + (f" --flat-cpu {a.flat_cpu:g}" if a.flat_cpu is not None else "")
        + (" --modified-newton" if a.modified_newton else "")
        + (f" --cross-mu {a.cross_mu:g} --cross-cells {a.cross_cells}" if a.cross_mu is not None else "")
        + (f" --tag {a.tag}" if a.tag else "")
        + "".join(f" --set {x}" for x in a.set) + "`",
        "",
        f"Scene: mu_ratio {sc['material']['mu_ratio']:g}, {sc['geometry']['Lx']:.4g} x {sc['geometry']['Ly']:.4g} h, "
        f"{sc['fe']['boundary']}, {sc['fe']['element']}, {sc['fe']['elements_per_wavelength']:g} el./wavelength, "
        f"depth {sc['geometry'].get('depth') or sc['fe']['depth_wavelengths']} "
        f"({'h' if sc['geometry'].get('depth') else 'wavelengths'}), solver {sc['fe']['solver']}, eps_p "
        f"{sc['loading']['eps_p']}, noise {sc['imperfection']['amplitude']:g} h (seed {sc['imperfection']['seed']}).",
        f"FE from flat: {flat_note}.  Load average at the end: {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} "
        "(2 shared cores; wall times are upper bounds).",
        "",
        "| run | wall s | CPU s | increments (failed) | Newton its | relaxation steps | Krylov its | DOF | last eps_p "
        "| pattern | amplitude rms (h) | ptp (h) | wavelength (h) | energy |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r['run']} | {r['wall_s']} | {fmt(r['cpu_s'])} | {fmt(r['increments'])} "
                     f"({fmt(r.get('failed_attempts'))}) | {fmt(r['newton_iterations'])} | {fmt(r.get('relax_steps'))} | "
                     f"{fmt(r['krylov_iterations'])} | {r['dof'] or '-'} | "
                     f"{r['eps_p']:.4g} | {r['pattern']} | {r['amplitude_rms']:.4g} | {r['amplitude_ptp']:.4g} | "
                     f"{r['wavelength']:.4g} | {r['energy']:.6g} |")
    lines += ["", "Per snapshot, FE from flat vs FE warm (top-surface height fields on the same grid):", "",
              "| eps_p | pattern flat | pattern warm | counts flat | counts warm | psi6 flat | psi6 warm | wavelength "
              "flat / warm (h) | ptp flat / warm (h) | correlation | rms diff / rms flat | energy warm - flat |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in cmp_rows:
        corr = f"{c['correlation']:.3f}" + (f" ({c['correlation_aligned']:.3f} aligned, shift {c['shift']})"
                                             if periodic else "")
        rel = c["rms_diff_aligned"] / c["rms_flat"] if c["rms_flat"] else math.nan
        lines.append(f"| {c['eps_p']:.4g} | {c['pattern_flat']} | {c['pattern_warm']} | {c['counts_flat']} | "
                     f"{c['counts_warm']} | {fmt(c['psi6_flat'], '{:.3f}')} | {fmt(c['psi6_warm'], '{:.3f}')} | "
                     f"{c['wavelength_flat']:.4g} / {c['wavelength_warm']:.4g} | {c['amplitude_ptp_flat']:.3g} / "
                     f"{c['amplitude_ptp_warm']:.3g} | {corr} | {rel:.3g} | "
                     f"{c['energy_warm'] - c['energy_flat']:.3g} |")
    cpu_line = (f"CPU time: FE {c_flat:.0f} s from flat vs {c_warm:.0f} s warm (+ {c_red:.0f} s reduced) = "
                f"x{c_flat / (c_warm + c_red):.2g} including the reduced run." if c_flat is not None else
                "CPU time of the flat run: not measured.")
    lines += [
        "",
        "Energy in units mu_s h^3.  Wall time saving: FE "
        f"{t_flat:.0f} s from flat vs {t_warm:.0f} s warm (+ {t_red:.0f} s reduced) = "
        f"x{t_flat / (t_warm + t_red):.2g} including the reduced run.  " + cpu_line,
    ]
    (rep / f"{stem}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
