"""FE substrate mesh past the onset: wrinkle amplitude, energy and wavelength on two substrate meshes
(issue 16, item 2; the onset comparison is validation/fe_mesh_defaults.py).

Cell: a periodic box Lx = ``--periods`` theory wavelengths long and ``--ny`` elements wide
(Ly = ny in-plane element sizes: nearly plane strain, straight wrinkles across y), Hex20,
``fe.elements_per_wavelength`` in-plane, the scene's default imperfection (noise 0.01 h, seed 0),
static snapshots (settled, ``fe.settle_steps``) at the fractions ``--fractions`` of the exact
half-space eps_c.  For each substrate mesh (fe.depth_wavelengths, fe.grading, fe.max_aspect) and
each snapshot: rms and peak |w - <w>| of the top surface, peak-to-peak, energy per unit area
(mu_s h units), the dominant x-wavenumber of the top-surface profile (periods in the box), DOF,
Newton iterations and wall time.

The acceptance test compares the change of the amplitude between the two substrate meshes with the
in-plane discretisation error, i.e. the change between 8 and 10 (or 10 and 12) elements per
wavelength on the same substrate mesh (``--epws``).

    NUMBA_NUM_THREADS=1 python validation/fe_mesh_postbuckling.py --mu-ratios 5,10 --csv /tmp/pb.csv
    python validation/fe_mesh_postbuckling.py --merge /tmp/pb.csv [/tmp/pb2.csv ...]

The last writes validation/report/fe/fe_mesh_postbuckling.{csv,png} and prints the comparison
table (markdown) that validation/report/fe/fe_mesh_defaults.md quotes.  Times: wall clock on a
shared 2-core machine (indicative only).
"""

from __future__ import annotations

import argparse
import csv
import tempfile
import time
from pathlib import Path

import numpy as np

from wrinkletk import theory
from wrinkletk.fe.model import FEModel
from wrinkletk.fe.output import write_csv
from wrinkletk.scene import Scene

OLD = (4.0, 1.3, 1.0)  # the defaults before issue 16: depth_wavelengths, grading, max_aspect
NEW = (1.5, 1.5, 8.0)  # the proposal of validation/report/fe/fe_mesh_defaults.md
FRACTIONS = (1.05, 1.10, 1.30)
OUT = Path(__file__).resolve().parent / "report" / "fe"


def scene_for(mu: float, cfg: tuple, epw: float, periods: float, ny: int, fractions, seed: int = 0) -> tuple[Scene, float]:
    """The strip scene and its half-space eps_c."""
    th = theory.onset(mu)
    lam = th.wavelength
    d, g, a = cfg
    eps = [round(f * th.eps_c, 6) for f in fractions]
    sc = Scene.default().with_overrides([
        f"material.mu_ratio={mu}", f"geometry.Lx={periods * lam}", f"geometry.Ly={ny * lam / epw}",
        "fe.boundary='periodic'", f"fe.depth_wavelengths={d}", f"fe.grading={g}", f"fe.max_aspect={a}",
        f"fe.elements_per_wavelength={epw}", "fe.solver='direct'", f"loading.eps_p={eps}",
        "output.plots=false", "output.fields=false", f"imperfection.seed={seed}"])
    return sc, th.eps_c


def surface_measures(w: np.ndarray, Lx: float) -> dict:
    """rms, peak and peak-to-peak of w - <w> on the top grid (rows y, columns x; the nodes on the
    periodic max faces dropped), and the dominant wavenumber index of the y-averaged profile."""
    w = np.asarray(w, dtype=float)
    w = w[:-1, :-1] if w.shape[0] > 1 else w[:, :-1]
    w = w[np.isfinite(w)].reshape(w.shape) if np.all(np.isfinite(w)) else np.nan_to_num(w)
    dw = w - w.mean()
    prof = dw.mean(axis=0)
    spec = np.abs(np.fft.rfft(prof))
    k = int(np.argmax(spec[1:]) + 1)
    return {"w_rms": float(np.sqrt(np.mean(dw**2))), "w_peak": float(np.abs(dw).max()),
            "w_ptp": float(dw.max() - dw.min()), "k_periods": k, "wavelength": Lx / k,
            "harmonic2": float(spec[2 * k] / spec[k]) if 2 * k < spec.size else float("nan")}


def measure(mu: float, cfg: tuple, epw: float, periods: float, ny: int, fractions, seed: int = 0) -> list[dict]:
    sc, eps_c = scene_for(mu, cfg, epw, periods, ny, fractions, seed)
    model = FEModel(sc, progress=lambda msg: None)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        res = model.solve(tmp)
    dt = time.perf_counter() - t0
    g = sc.geometry
    rows = []
    for snap, f in zip(res.snapshots, fractions):
        m = surface_measures(snap.w, g.Lx)
        rows.append(dict(mu_ratio=mu, elements_per_wavelength=epw, depth_wavelengths=cfg[0], grading=cfg[1],
                         max_aspect=cfg[2], seed=seed, fraction=f, eps_p=snap.eps_p, dof=model.asm.n_dof,
                         nz=model.mesh.shape[2], static=int(bool(snap.info.get("static", True))),
                         energy_per_area=snap.energy / (g.Lx * g.Ly), **m,
                         newton=res.info.get("newton_iterations", -1), seconds=dt))
    return rows


def hom_energy_per_area(mu: float, epw: float, periods: float, ny: int, fraction: float) -> float:
    """Energy per unit area of the flat (homogeneous) state of the strip at ``fraction`` eps_c: the
    film's only (the substrate is unstrained under the confined film expansion), so the same on every
    substrate mesh; E_hom - E is the energy the wrinkles release."""
    sc, _ = scene_for(mu, NEW, epw, periods, ny, (fraction,))
    model = FEModel(sc, progress=lambda msg: None)
    model.build()
    lp = model.load(float(sc.loading.eps_p[0]))
    model.asm.set_layers(**lp.layer)
    return float(model.asm.energy(np.asarray(lp.u_hom))) / (sc.geometry.Lx * sc.geometry.Ly)


def run(mus, cfgs, epws, periods, ny, fractions, csv_path: Path, seeds=(0,)) -> None:
    rows = []
    for mu in mus:
        for epw in epws:
            for cfg in cfgs:
                for seed in seeds:
                    if (epw != epws[0] or seed != seeds[0]) and cfg != NEW:
                        continue  # in-plane error, imperfection: the other resolutions / seeds on the proposed mesh only
                    if epw != epws[0] and seed != seeds[0]:
                        continue
                    rows += measure(mu, cfg, epw, periods, ny, fractions, seed)
                    for r in rows[-len(fractions):]:
                        print(f"mu {mu:g} epw {epw:g} cfg {cfg} seed {seed} {r['fraction']:.2f} eps_c: dof {r['dof']} "
                              f"rms {r['w_rms']:.5f} peak {r['w_peak']:.5f} E/A {r['energy_per_area']:.6e} "
                              f"k {r['k_periods']} static {r['static']} {r['seconds']:.1f} s", flush=True)
                    write_csv(csv_path, rows)


def read_rows(paths) -> list[dict]:
    rows = []
    for p in paths:
        with open(p, newline="") as f:
            rows += [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]
    return rows


def _find(rows, mu, epw, cfg, f, seed=0):
    for r in rows:
        if (r["mu_ratio"], r["elements_per_wavelength"], r["fraction"], r.get("seed", 0.0)) == (mu, epw, f, seed) and \
                (r["depth_wavelengths"], r["grading"], r["max_aspect"]) == cfg:
            return r
    return None


def compare(rows: list[dict], epw: float = 10.0) -> list[dict]:
    """Per (mu, fraction): relative change old -> new mesh of w_rms, w_peak, energy at ``epw``, and
    the in-plane change (the other el./lambda -> epw on the new mesh)."""
    out = []
    mus = sorted({r["mu_ratio"] for r in rows})
    for mu in mus:
        for f in sorted({r["fraction"] for r in rows if r["mu_ratio"] == mu}):
            o, n = _find(rows, mu, epw, OLD, f), _find(rows, mu, epw, NEW, f)
            if o is None or n is None:
                continue
            e_hom = hom_energy_per_area(mu, epw, 2.0, 2, f)
            rel_o, rel_n = e_hom - o["energy_per_area"], e_hom - n["energy_per_area"]
            c = dict(mu_ratio=mu, fraction=f, dof_old=o["dof"], dof_new=n["dof"], release_old=rel_o,
                     d_release=rel_n / rel_o - 1,
                     rms_old=o["w_rms"], rms_new=n["w_rms"], d_rms=n["w_rms"] / o["w_rms"] - 1,
                     d_peak=n["w_peak"] / o["w_peak"] - 1,
                     k_old=o["k_periods"], k_new=n["k_periods"], s_old=o["seconds"], s_new=n["seconds"])
            for e in sorted({r["elements_per_wavelength"] for r in rows} - {epw}):
                r2 = _find(rows, mu, e, NEW, f)
                if r2 is not None:
                    c[f"inplane_rms_{e:g}"] = r2["w_rms"] / n["w_rms"] - 1
                    rel_2 = hom_energy_per_area(mu, e, 2.0, 2, f) - r2["energy_per_area"]
                    c[f"inplane_peak_{e:g}"] = r2["w_peak"] / n["w_peak"] - 1
                    c[f"inplane_release_{e:g}"] = rel_2 / rel_n - 1
            for sd in sorted({r.get("seed", 0.0) for r in rows} - {0.0}):
                r2 = _find(rows, mu, epw, NEW, f, sd)
                if r2 is not None:
                    c[f"seed_rms_{sd:g}"] = r2["w_rms"] / n["w_rms"] - 1
                    c[f"seed_peak_{sd:g}"] = r2["w_peak"] / n["w_peak"] - 1
            out.append(c)
    return out


def table(comp: list[dict]) -> str:
    extra = sorted({k for c in comp for k in c if k.startswith(("inplane_", "seed_"))})
    head = ["mu", "eps/eps_c", "DOF old", "DOF new", "w_rms old", "w_rms new", "d rms", "d peak",
            "release old", "d release",
            "periods old/new", "s old", "s new"] + [k.replace("inplane_", "in-plane ").replace("seed_", "seed ").replace("_", " @") for k in extra]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c in comp:
        vals = [f"{c['mu_ratio']:g}", f"{c['fraction']:.2f}", f"{c['dof_old']:.0f}", f"{c['dof_new']:.0f}",
                f"{c['rms_old']:.4f}", f"{c['rms_new']:.4f}", f"{c['d_rms']:+.2e}", f"{c['d_peak']:+.2e}",
                f"{c['release_old']:.3e}", f"{c['d_release']:+.2e}", f"{c['k_old']:.0f}/{c['k_new']:.0f}", f"{c['s_old']:.0f}", f"{c['s_new']:.0f}"]
        vals += [f"{c[k]:+.2e}" if k in c else "" for k in extra]
        lines.append("| " + " | ".join(vals) + " |")
    return "\n".join(lines)


def plot(rows: list[dict], png: Path) -> None:
    import matplotlib.pyplot as plt

    mus = sorted({r["mu_ratio"] for r in rows})
    fig, axes = plt.subplots(1, len(mus), figsize=(4.5 * len(mus), 3.6), squeeze=False)
    for ax, mu in zip(axes[0], mus):
        for (cfg, epw), style in {(OLD, 10.0): "o-", (NEW, 10.0): "s--", (NEW, 8.0): "^:", (NEW, 12.0): "v:"}.items():
            rs = sorted((r for r in rows if r["mu_ratio"] == mu and r["elements_per_wavelength"] == epw
                         and (r["depth_wavelengths"], r["grading"], r["max_aspect"]) == cfg), key=lambda r: r["fraction"])
            if rs:
                ax.plot([r["fraction"] for r in rs], [r["w_rms"] for r in rs], style,
                        label=f"depth {cfg[0]:g} grading {cfg[1]:g} aspect {cfg[2]:g}, {epw:g} el./lambda")
        ax.set_xlabel("eps_p / eps_c")
        ax.set_ylabel("rms w (h)")
        ax.set_title(f"mu_f/mu_s = {mu:g}")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mu-ratios", default="5,10")
    ap.add_argument("--epws", default="10,8", help="first: the comparison; the others: the proposed mesh only")
    ap.add_argument("--periods", type=float, default=2.0)
    ap.add_argument("--ny", type=int, default=2)
    ap.add_argument("--seeds", default="0", help="imperfection seeds; the others than the first: proposed mesh, first epw")
    ap.add_argument("--fractions", default=",".join(map(str, FRACTIONS)))
    ap.add_argument("--configs", default="", help="'d,g,a;d,g,a' (default: today's and the proposed mesh)")
    ap.add_argument("--csv", type=Path, default=Path("/tmp/fe_mesh_postbuckling.csv"))
    ap.add_argument("--merge", nargs="+", help="raw csv files -> report csv, png and the markdown table")
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args()
    if a.merge:
        rows = read_rows(a.merge)
        write_csv(a.out / "fe_mesh_postbuckling.csv", rows)
        plot(rows, a.out / "fe_mesh_postbuckling.png")
        print(table(compare(rows)))
        return
    cfgs = [tuple(float(x) for x in c.split(",")) for c in a.configs.split(";")] if a.configs else [OLD, NEW]
    run([float(m) for m in a.mu_ratios.split(",")], cfgs, [float(e) for e in a.epws.split(",")], a.periods,
        a.ny, [float(f) for f in a.fractions.split(",")], a.csv, [int(x) for x in a.seeds.split(",")])


if __name__ == "__main__":
    main()
