"""An FE run on a roller box beside the reduced model of the same scene, from the same imperfection
(issue 16 item 4: the Fig. 4 box "beside the reduced model's run of the same scene").

The reduced side is the FE scene's twin (:mod:`wrinkletk.twin`): the mirror-doubled periodic box
2 Lx x 2 Ly (the roller walls are mirror planes) from the FE's own top-surface noise mirrored
about the walls, as a permanent imperfection; the quarter of its solution is the reduced model of
the roller box itself, so the two fields compare point by point, not only by their statistics.

Per FE snapshot: pattern, defects, psi6 (wrinkletk.results.describe, non-periodic on the quarter),
amplitude and wavelength of both models, the correlation of the two height fields on the FE
lattice, and the reduced field's mirror asymmetry.  Writes <tag>.csv, <tag>.md and <tag>.png
(both fields side by side per snapshot) in --out.

    python validation/fe_fig4_reduced.py --fe /work/runs/L240b/out --out validation/report/fe --tag fig4_L240_reduced

``--fe`` is a bench_fe_fig4 output folder: its summary.json, or, for a run still under way, its
checkpoint (the snapshots written so far).

``--warm DIR`` (issue 16 item 3): the reduced result is written to DIR/reduced and the FE scene is run
again, warm-started at its first snapshot load from that doubled-box field (``FEModel(from_reduced=)``:
the mirrored field maps exactly, wrinkletk.fe.warmstart), into DIR/fe; the report gets a second table,
the warm FE run beside the FE run from flat (pattern, defects, psi6, energy, relaxation steps, Krylov
iterations, wall and CPU seconds).  The run from flat's time is its summary's runtime_s.

    python validation/fe_fig4_reduced.py --fe <L60 run> --warm /tmp/warm60 --tag fig4_L60_reduced
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from wrinkletk.fe.checkpoint import CHECKPOINT, read_checkpoint
from wrinkletk.fe.output import write_csv
from wrinkletk.fe.warmstart import mirror_asymmetry as asymmetry
from wrinkletk.fieldfile import load_field
from wrinkletk.reduced.model import ReducedModel
from wrinkletk.results import describe
from wrinkletk.scene import Scene
from wrinkletk.twin import quarter, reduced_twin

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_common import write_table_md  # noqa: E402


def fe_run(folder: Path) -> tuple[Scene, list[dict], str]:
    """(scene, snapshot records, source) of an FE output folder: summary.json, else the checkpoint."""
    p = folder / "summary.json"
    if p.is_file():
        s = json.loads(p.read_text())
        return Scene.from_dict(s["scene"], source=str(p)), s["snapshots"], "summary.json"
    meta, _ = read_checkpoint(folder / CHECKPOINT)
    return Scene.from_dict(meta["scene"], source=str(folder / CHECKPOINT)), meta["snapshots"], CHECKPOINT


def warm_run(sc, red, folder: Path, flat: dict) -> list[dict]:
    """The FE scene warm-started from the reduced doubled-box result ``red`` (written to folder/reduced),
    run into folder/fe; rows of the warm run and the run from flat (``flat``: its summary)."""
    from wrinkletk.fe.model import FEModel
    from wrinkletk.results import write_result

    write_result(red, folder / "reduced", fields=True, plots=False)
    t0, c0 = time.perf_counter(), time.process_time()
    warm = FEModel(sc, progress=lambda m: print(m, file=sys.stderr, flush=True),
                   from_reduced=folder / "reduced").run(folder / "fe")
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rows = []
    for name, s, w, c in (("FE from flat", flat, flat.get("runtime_s"), None), ("FE warm from reduced", warm, wall, cpu)):
        sn = s["snapshots"][-1]
        rows.append({"run": name, "eps_p": round(float(sn["eps_p"]), 6), "pattern": sn["pattern"], "defects": sn["defects"],
                     "psi6": round(sn["psi6"], 3) if sn["psi6"] is not None else None, "energy": round(sn["energy"], 3),
                     "static": sn.get("static"), "increments": s.get("increments"), "newton": s.get("newton_iterations"),
                     "relax_steps": s.get("relax_steps"), "krylov": s.get("krylov_iterations"),
                     "wall_s": round(w, 1) if w is not None else None, "cpu_s": round(c, 1) if c is not None else None})
    return rows


def compare(fe_dir: Path, out: Path, tag: str, warm: Path | None = None, scheme: str | None = None) -> list[dict]:
    sc, snaps, source = fe_run(fe_dir)
    if sc.fe.boundary != "rollers" or sc.fe.element != "hex20":
        raise SystemExit(f"--fe {fe_dir}: a Hex20 roller box is needed (boundary {sc.fe.boundary}, element {sc.fe.element})")
    if not snaps:
        raise SystemExit(f"--fe {fe_dir}: no snapshot in its {source} yet")
    eps = [float(s["eps_p"]) for s in snaps]
    rs, noise, _ = reduced_twin(sc.with_overrides([f"loading.eps_p={eps}"]), scheme)
    rs = rs.with_overrides(["output.plots=false"])
    shape = noise.shape
    t0, c0 = time.perf_counter(), time.process_time()
    red = ReducedModel(rs, imperfection=noise).run()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rows, pics = [], []
    for s, rsn in zip(snaps, red.snapshots):
        f = load_field(fe_dir / s["field"])
        wq = quarter(rsn.w, f.w.shape)
        dr = describe(wq, f.x, f.y, periodic=False)
        a, b = f.w - f.w.mean(), wq - wq.mean()
        corr = float((a * b).sum() / math.sqrt((a * a).sum() * (b * b).sum()))
        row = {"eps_p": round(float(s["eps_p"]), 6), "fe_pattern": s["pattern"], "reduced_pattern": dr["pattern"],
               "fe_defects": s["defects"], "reduced_defects": dr["defects"],
               "fe_psi6": round(s["psi6"], 3) if s["psi6"] is not None else None,
               "reduced_psi6": round(dr["psi6"], 3) if dr["psi6"] is not None else None,
               "fe_ptp": round(s["amplitude_ptp"], 4), "reduced_ptp": round(dr["amplitude_ptp"], 4),
               "fe_wavelength": round(s["wavelength"], 3), "reduced_wavelength": round(dr["wavelength"], 3),
               "correlation": round(corr, 3), "reduced_asymmetry": f"{asymmetry(rsn.w):.1e}",
               "reduced_stop": rsn.info.get("stop")}
        rows.append(row)
        pics.append((f.x, f.y, f.w, wq, row))
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / f"{tag}.csv", rows)
    cmd = "python validation/fe_fig4_reduced.py " + " ".join(sys.argv[1:])
    note = (f"FE: {fe_dir} ({source}; {sc.geometry.Lx:g} x {sc.geometry.Ly:g} h, mu {sc.material.mu_ratio:g}, rollers). "
            f"Reduced: the doubled {2 * sc.geometry.Lx:g} x {2 * sc.geometry.Ly:g} h periodic box on a {shape[1]} x "
            f"{shape[0]} grid from the FE imperfection mirrored (scheme {rs.reduced.scheme}, rtol {rs.reduced.rtol:g}), "
            f"{wall:.1f} s wall, {cpu:.1f} s CPU, load {os.getloadavg()[0]:.2f}; analysed on its quarter, the FE box.")
    write_table_md(out / f"{tag}.md", "FE beside the reduced model, same scene and imperfection", cmd, note, rows)
    plot(pics, out / f"{tag}.png")
    if warm is not None:
        if source != "summary.json":
            raise SystemExit(f"--warm needs a finished FE run (summary.json in {fe_dir})")
        flat = json.loads((fe_dir / "summary.json").read_text())
        wrows = warm_run(sc, red, warm, flat)
        write_csv(out / f"{tag}_warm.csv", wrows)
        write_table_md(out / f"{tag}_warm.md", "FE warm-started from the mirror-doubled reduced run vs FE from flat",
                       cmd, f"Warm run in {warm / 'fe'}, load {os.getloadavg()[0]:.2f}; the run from flat's wall time "
                       f"is its summary's runtime_s (another process, another load).", wrows)
        rows = rows + wrows
    return rows


def plot(pics, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(pics), 2, figsize=(9, 4.3 * len(pics)), squeeze=False)
    for (x, y, wf, wr, row), ax in zip(pics, axes):
        for a, w, name in ((ax[0], wf, "FE"), (ax[1], wr, "reduced")):
            im = a.imshow(w - w.mean(), origin="lower", extent=(x[0], x[-1], y[0], y[-1]), cmap="RdBu_r")
            key = "fe" if name == "FE" else "reduced"
            a.set_title(f"{name}, eps_p {row['eps_p']:g}: {row[key + '_pattern']}, {row[key + '_defects']} defects, "
                        f"psi6 {row[key + '_psi6']}", fontsize=8)
            a.set_xlabel("x / h")
            fig.colorbar(im, ax=a, shrink=0.8, label="w - mean (h)")
        ax[0].set_ylabel(f"y / h (correlation {row['correlation']})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fe", required=True, help="a bench_fe_fig4 output folder (summary.json or checkpoint.npz)")
    ap.add_argument("--out", default="validation/report/fe", help="report folder")
    ap.add_argument("--tag", default="fig4_reduced", help="file stem of the report files")
    ap.add_argument("--warm", default=None, metavar="DIR", help="also run the FE warm-started from the reduced "
                    "result (written to DIR/reduced; the FE run to DIR/fe; DIR must not exist)")
    ap.add_argument("--scheme", default=None, choices=("lbfgs", "semi_implicit"),
                    help="reduced.scheme of the reduced run (default: the scene default)")
    a = ap.parse_args(argv)
    if a.warm is not None and Path(a.warm).exists():
        ap.error(f"--warm {a.warm}: exists; give a new folder")
    rows = compare(Path(a.fe), Path(a.out), a.tag, Path(a.warm) if a.warm else None, a.scheme)
    for r in rows:
        print(json.dumps(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
