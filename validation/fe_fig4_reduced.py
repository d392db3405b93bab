"""An FE run on a roller box beside the reduced model of the same scene, from the same imperfection
(issue 16 item 4: the Fig. 4 box "beside the reduced model's run of the same scene").

The FE box of ``bench_fe_fig4.py`` has rollers on its sides: u_n = 0 and no shear traction on
x = 0, Lx and y = 0, Ly.  Such a wall is a mirror plane of the solution (u_x = 0 through the whole
thickness makes the film's slope dw/dx vanish there too), so the roller box is one quarter of a
periodic box of 2 Lx x 2 Ly whose fields are even in w about the walls.  The reduced model is
periodic; run on that doubled box from the FE's own imperfection mirrored about the walls, its
solution keeps the mirror symmetry (the equations and the start are symmetric; the script reports
the asymmetry it ends with), and its quarter [0, Lx] x [0, Ly] is the reduced model of the FE
scene itself: the two fields can be compared point by point, not only by their statistics.

The FE imperfection is geometric (the top-surface nodes moved by the seeded noise: a stress-free
initial shape), so the reduced model takes it as ``imperfection.kind = "permanent"``
(validation/cross_models.py does the same on periodic boxes).  The FE noise lives on the top node
lattice (spacing dx/2); its even extension has 4 nx x 4 ny points on the doubled box and is carried
to the reduced grid spectrally (zero padding: exact trigonometric interpolation).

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
import csv
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from wrinkletk import theory
from wrinkletk.fe.checkpoint import CHECKPOINT, read_checkpoint
from wrinkletk.fe.mesh import scene_mesh
from wrinkletk.fe.warmstart import mirror_asymmetry as asymmetry
from wrinkletk.fieldfile import load_field
from wrinkletk.reduced.model import ReducedModel, grid_shape
from wrinkletk.results import describe
from wrinkletk.scene import Scene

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


def top_noise(scene) -> np.ndarray:
    """The FE top-surface imperfection Z - h_top on the whole top node lattice (2 ny + 1, 2 nx + 1) of a
    Hex20 roller box (face centres, which carry no node: the mean of their 4 corners)."""
    on = theory.onset_for_scene(scene)
    mesh = scene_mesh(scene, on.wavelength)
    grid = mesh.top_grid()
    dz = np.full(grid.shape, np.nan)
    have = grid >= 0
    dz[have] = mesh.X[grid[have], 2] - mesh.z_levels[-1]
    c = dz[0::2, 0::2]
    dz[1::2, 1::2] = 0.25 * (c[:-1, :-1] + c[1:, :-1] + c[:-1, 1:] + c[1:, 1:])
    if not np.isfinite(dz).all():
        raise ValueError("top_noise: a top lattice point without a value (not a Hex20 box?)")
    return dz


def mirror(f: np.ndarray) -> np.ndarray:
    """Even extension of a field sampled from wall to wall, f_0 .. f_N on each axis: the periodic
    sequence f_0 .. f_N, f_(N-1) .. f_1 of 2N points per axis."""
    f = np.concatenate([f, f[-2:0:-1]], axis=0)
    return np.concatenate([f, f[:, -2:0:-1]], axis=1)


def fourier_resample(f: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """A periodic real field carried to ``shape`` points by zero padding (or truncation) of its
    Fourier coefficients; the Nyquist rows/columns are dropped (exact for the band-limited part)."""
    ny, nx = f.shape
    my, mx = shape
    F = np.fft.fft2(f) / f.size
    G = np.zeros(shape, complex)
    ky, kx = min(ny, my) // 2, min(nx, mx) // 2
    for sy in (slice(0, ky), slice(-ky + 1, None) if ky > 1 else slice(0, 0)):
        for sx in (slice(0, kx), slice(-kx + 1, None) if kx > 1 else slice(0, 0)):
            G[sy, sx] = F[sy, sx]
    return np.real(np.fft.ifft2(G)) * G.size


def reduced_scene(fe_scene, points: int, scheme: str | None = None) -> Scene:
    """The reduced model of the FE scene on the doubled box, ``points`` grid points per side wanted
    (fft_friendly may round up), the imperfection permanent, the FE snapshot loads.  The reduced
    section is today's defaults (the FE run's stored one is not read by the FE and may be older),
    ``scheme`` if given."""
    g = fe_scene.geometry
    on = theory.onset_for_scene(fe_scene)
    ppw = points * on.wavelength / (2.0 * float(g.Lx))
    sc = fe_scene.with_section_defaults("reduced")
    return sc.with_overrides(([f"reduced.scheme={scheme}"] if scheme else []) + [
        f"geometry.Lx={2 * float(g.Lx)}", f"geometry.Ly={2 * float(g.Ly)}",
        f"reduced.points_per_wavelength={ppw:.12g}", 'imperfection.kind="permanent"', "output.plots=false"])


def quarter(w: np.ndarray, Lx: float, Ly: float, shape: tuple[int, int]) -> np.ndarray:
    """The reduced field of the doubled box on the FE's top lattice of the quarter [0, Lx] x [0, Ly]
    (``shape`` points, wall to wall): spectral interpolation to the lattice of the doubled box."""
    ny, nx = shape
    full = fourier_resample(w, (2 * (ny - 1), 2 * (nx - 1)))
    return full[:ny, :nx]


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
    dz = top_noise(sc)
    lat = dz.shape
    eps = [float(s["eps_p"]) for s in snaps]
    rs = reduced_scene(sc, 2 * (lat[1] - 1), scheme).with_overrides([f"loading.eps_p={eps}"])
    shape = grid_shape(rs)
    noise = fourier_resample(mirror(dz), shape)
    t0, c0 = time.perf_counter(), time.process_time()
    red = ReducedModel(rs, imperfection=noise).run()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rows, pics = [], []
    for s, rsn in zip(snaps, red.snapshots):
        f = load_field(fe_dir / s["field"])
        wq = quarter(rsn.w, float(sc.geometry.Lx), float(sc.geometry.Ly), f.w.shape)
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
    with open(out / f"{tag}.csv", "w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=list(rows[0]))
        wr.writeheader()
        wr.writerows(rows)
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
        with open(out / f"{tag}_warm.csv", "w", newline="") as fh:
            wr = csv.DictWriter(fh, fieldnames=list(wrows[0]))
            wr.writeheader()
            wr.writerows(wrows)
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
