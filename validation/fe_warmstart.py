"""FE from flat vs FE warm-started from the reduced model (issue 5 item 7): the saving.

    nice -n 10 python validation/fe_warmstart.py [--out DIR] [--report DIR] [--flat FE_DIR] [--set key=value]...

The scene (defaults below, overridable with --set) is a small periodic box: mu_ratio 10,
2 x 2 theory wavelengths, eps_p = 0.09 = 1.175 eps_c, Hex8 (F-bar), 6 elements per wavelength, depth
1 wavelength, direct solver (small enough for the shared 2-core machine).  Runs (1) the reduced model (``wrinkletk screen``), (2) the FE
model from the flat state (or reads an earlier run of the same scene: ``--flat FE_DIR``, its
scene is checked; if it is still running, the script waits for its summary.json), (3) the FE model with ``--from-reduced`` on the reduced result.  Reports
increments, Newton and Krylov iterations, wall time, the final patterns and the final-field
difference (raw, and after the best periodic translation: the pattern may sit elsewhere in
the box), in REPORT/fe_warmstart.md and .csv (default validation/report/fe).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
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


def load_w(folder: Path, summary: dict) -> np.ndarray:
    from wrinkletk.analysis import load_field

    return load_field(folder / Path(summary["snapshots"][-1]["field"]).name)


def aligned_difference(a: np.ndarray, b: np.ndarray) -> tuple[float, tuple[int, int]]:
    """min over periodic grid shifts of rms(a - roll(b)), via the FFT cross-correlation."""
    a, b = a - a.mean(), b - b.mean()
    cc = np.real(np.fft.ifft2(np.fft.fft2(a) * np.conj(np.fft.fft2(b))))
    j, i = np.unravel_index(np.argmax(cc), cc.shape)
    d = a - np.roll(b, (j, i), axis=(0, 1))
    return float(np.sqrt(np.mean(d**2))), (int(j), int(i))


def row_of(name: str, s: dict, wall: float) -> dict:
    last = s["snapshots"][-1]
    return {"run": name, "wall_s": round(wall, 1), "increments": s.get("increments"),
            "newton_iterations": s.get("newton_iterations"), "krylov_iterations": s.get("krylov_iterations"),
            "dof": s.get("mesh", {}).get("dof"), "eps_p": last["eps_p"], "pattern": last["pattern"],
            "amplitude_rms": last["amplitude_rms"], "amplitude_ptp": last["amplitude_ptp"],
            "wavelength": last["wavelength"], "energy": last["energy"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="fe_warmstart_runs", help="folder for the three runs (must not exist)")
    ap.add_argument("--report", default=str(HERE / "report" / "fe"))
    ap.add_argument("--flat", help="an existing `wrinkletk fe` output folder of the same scene (from flat)")
    ap.add_argument("--set", action="append", default=[], metavar="key=value")
    a = ap.parse_args(argv)

    from wrinkletk.fe.model import FEModel
    from wrinkletk.reduced.model import run_scene
    from wrinkletk.results import require_new_folder
    from wrinkletk.scene import Scene

    scene = Scene.default().with_overrides(DEFAULTS + a.set)
    out = require_new_folder(a.out)
    out.mkdir(parents=True)
    log = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    rows = []

    t0 = time.perf_counter()
    _, red = run_scene(scene, out / "reduced")
    t_red = time.perf_counter() - t0
    last = red["snapshots"][-1]
    rows.append({"run": "reduced", "wall_s": round(t_red, 1), "increments": None, "newton_iterations": None,
                 "krylov_iterations": None, "dof": None, "eps_p": last["eps_p"], "pattern": last["pattern"],
                 "amplitude_rms": last["amplitude_rms"], "amplitude_ptp": last["amplitude_ptp"],
                 "wavelength": last["wavelength"], "energy": last["energy"]})
    log(f"reduced: {t_red:.1f} s, {last['pattern']}")

    warm_dir = out / "fe_warm"
    t0 = time.perf_counter()
    s_warm = FEModel(scene, progress=log, from_reduced=out / "reduced").run(warm_dir)
    t_warm = time.perf_counter() - t0
    warm_row = row_of("fe_warm", s_warm, t_warm)
    log(f"fe warm: {t_warm:.0f} s")

    if a.flat:
        flat_dir = Path(a.flat)
        while not (flat_dir / "summary.json").is_file():  # an earlier run still going: wait for it
            time.sleep(30)
        s_flat = json.loads((flat_dir / "summary.json").read_text())
        if s_flat["scene"] != json.loads(json.dumps(scene.to_dict())):
            print(f"--flat {flat_dir}: its scene differs from this one", file=sys.stderr)
            return 2
        t_flat = float(s_flat["runtime_s"])
        flat_note = f"read from {flat_dir} (its runtime_s)"
    else:
        flat_dir = out / "fe_flat"
        t0 = time.perf_counter()
        s_flat = FEModel(scene, progress=log).run(flat_dir)
        t_flat = time.perf_counter() - t0
        flat_note = "run here"
    rows.append(row_of("fe_flat", s_flat, t_flat))

    rows.append(warm_row)
    wf, ww = load_w(flat_dir, s_flat).w, load_w(warm_dir, s_warm).w
    scale = float(np.sqrt(np.mean((wf - wf.mean()) ** 2)))
    raw = float(np.sqrt(np.mean(((wf - wf.mean()) - (ww - ww.mean())) ** 2)))
    ali, shift = aligned_difference(wf, ww)
    load = os.getloadavg()

    rep = Path(a.report)
    rep.mkdir(parents=True, exist_ok=True)
    keys = list(rows[0])
    with open(rep / "fe_warmstart.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    sc = scene.to_dict()
    lines = [
        "# FE warm start from the reduced model vs FE from flat",
        "",
        f"Command: `nice -n 10 python validation/fe_warmstart.py --out {a.out}"
        + (f" --flat {a.flat}" if a.flat else "") + "".join(f" --set {x}" for x in a.set) + "`",
        "",
        f"Scene: mu_ratio {sc['material']['mu_ratio']:g}, {sc['geometry']['Lx']:.4g} x {sc['geometry']['Ly']:.4g} h, "
        f"{sc['fe']['boundary']}, {sc['fe']['element']}, {sc['fe']['elements_per_wavelength']:g} el./wavelength, "
        f"depth {sc['fe']['depth_wavelengths']:g} wavelengths, solver {sc['fe']['solver']}, eps_p "
        f"{sc['loading']['eps_p']}, noise {sc['imperfection']['amplitude']:g} h (seed {sc['imperfection']['seed']}).",
        f"FE from flat: {flat_note}.  Load average at the end: {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} "
        "(2 shared cores; wall times are upper bounds).",
        "",
        "| run | wall s | increments | Newton its | DOF | pattern | amplitude rms (h) | ptp (h) | wavelength (h) | energy |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r['run']} | {r['wall_s']} | {r['increments'] if r['increments'] is not None else '-'} | "
                     f"{r['newton_iterations'] if r['newton_iterations'] is not None else '-'} | "
                     f"{r['dof'] or '-'} | {r['pattern']} | {r['amplitude_rms']:.4g} | {r['amplitude_ptp']:.4g} | "
                     f"{r['wavelength']:.4g} | {r['energy']:.6g} |")
    lines += [
        "",
        f"Final top-surface height, FE warm vs FE flat: rms difference {raw:.3g} h raw, {ali:.3g} h after the best "
        f"periodic shift {shift} (grid points); rms of the flat run's field {scale:.3g} h "
        f"(relative {ali / scale if scale else math.nan:.2g} aligned).",
        f"Energy difference (warm - flat): {s_warm['snapshots'][-1]['energy'] - s_flat['snapshots'][-1]['energy']:.3g} "
        "(units mu_s h^3).",
        f"Wall time saving: FE {t_flat:.0f} s from flat vs {t_warm:.0f} s warm (+ {t_red:.0f} s reduced) = "
        f"x{t_flat / (t_warm + t_red):.2g} including the reduced run.",
    ]
    (rep / "fe_warmstart.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
