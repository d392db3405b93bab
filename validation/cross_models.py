"""Reduced model vs FE on the same scene (issue 6 item 3): same box, loading and noise field.

Scene (both models): a periodic box Lx = 2 lambda_c / sqrt(3), Ly = 2 lambda_c (lambda_c the exact
theory wavelength), the smallest rectangle that holds a hexagonal lattice with one triad wave
vector along y at |k| = k_c (2 dents/bumps), 1.15 x 2 wavelengths (``cells=4``: 2 x 2.31); substrate depth
``geometry.depth`` = 0.75 lambda_c with a roller bottom (FE) / the finite-depth kernel with the same
roller bottom (reduced), so both models see the same depth.  Monotonic loading, snapshots at
eps_p / eps_c = 0.9, 1.05, 1.15, 1.3 (exact onset of the scene).  FE mesh: Hex20, 5 elements per
wavelength in plane (6 x 10), 3 through the film, substrate graded 1.5 (7-8.5k DOF): what the
direct solver can do here in the time available on 2 cores shared by ~6 sessions (the 4-cell box
at 6 per wavelength, 1 wavelength deep, 24-29k DOF, needed ~1.5 min per factorisation at load 12,
and its snapshots ~1 hour each; the Hex20 onset error on strips is 0.69 % at 6 and 3.3 % at 4
elements per wavelength, validation/pareto.py, so about 1.5 % at 5).

Same noise: the FE imperfection is the permanent geometric top-surface noise of
:func:`wrinkletk.fe.mesh.perturb_top` (N(0, a^2) at the top corner nodes, mid-edge nodes at edge
midpoints).  The reduced grid is chosen to coincide with the FE top-surface node lattice (hex20:
2 nx x 2 ny points, corners and mid-edge nodes; face centres take the mean of their 4 corners, the
bilinear value), and the FE noise is sampled there, node by node (:func:`fe_noise_on_lattice`).
The reduced model uses it as its imperfection through :func:`reduced_model` (one switch:
``IMPERFECTION_KIND``): "permanent" (default) is ``ReducedModel(scene, imperfection=noise)`` with
``imperfection.kind = "permanent"``, the film's stress-free shape as the FE mesh's geometric
imperfection (modes the reduced grid's 2/3 rule removes are dropped); "initial" makes it the initial
condition of the flow only.

Measured per model and eps_p: rms and peak-to-peak amplitude of the deflection (FE: top-surface
u_z minus the homogeneous state, so without the geometric imperfection itself; reduced: the total
shape w minus its permanent imperfection w0, the same quantity), spectral
wavelength, pattern label and defect counts (``wrinkletk.analysis.analyze``, the same call on both
fields); onset as the eps_p where the rms amplitude takes off (crosses ``--takeoff`` x h, linear
interpolation between snapshots).  FE runs: ``wrinkletk.fe.model.FEModel`` (Hex20, periodic,
direct solver) with the LU factorisation in symmetric mode with an MMD ordering on A^T + A
(``DirectSolver(symmetric=True)``; scipy's default COLAMD ordering fills 2-4x more on these meshes and
factors 2-5x slower here; measured, see the report).  FE results are cached in
``validation/.cache/cross/fe_mu{R}/`` (summary.json + fields + checkpoint; ``cache.py``) and reused
when the scene equals this run's (floats to a relative 1e-6) and the settle rule is the same
(``--rerun-fe`` to force), so the quick suite does not repeat the FE runs; a missing entry is rebuilt.

Acceptance (exit 1): every field finite; FE and reduced converge (steady/static snapshots);
the FE onset (take-off) within 5 % of the exact onset; the reduced model wrinkled above
1.1 eps_c at the FE's wavelength within 10 %.  The trust statement is computed from the table,
not asserted.

    .venv/bin/python validation/cross_models.py --out validation/report/cross [--mu 10,100] [--rerun-fe]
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
import scipy.sparse as sp

from wrinkletk import theory
from wrinkletk.analysis import analyze, load_field, triad_cell
from wrinkletk.fe.linsolve import DirectSolver
from wrinkletk.fe.model import FEModel
from wrinkletk.reduced.model import ReducedModel
from wrinkletk.fe.output import write_csv
from wrinkletk.results import write_json
from wrinkletk.scene import Scene
from wrinkletk.twin import top_imperfection

import cache

# "permanent": ReducedModel(scene, imperfection=noise) with imperfection.kind = "permanent" (as the FE's);
# "initial": the FE noise is only the initial condition of the reduced flow
IMPERFECTION_KIND = "permanent"
FACTORS = (0.9, 1.05, 1.15, 1.3)
# The FE noise moves the top-surface nodes only (wrinkletk.fe.mesh.perturb_top): the film's thickness varies by dz
# and its mid-surface is offset by dz / 2.  The reduced model's permanent imperfection is the film's (mid-surface)
# stress-free shape, so the equivalent imperfection is dz / 2.  The report also shows the reduced run with the full
# dz (IMPERFECTION_SCALE 1) below onset, where the difference is a factor ~2 in the amplified imperfection.
IMPERFECTION_SCALE = 0.5


SETTLE_STEPS = 100  # Psi-tc relaxation steps (one linear solve each) at a snapshot (= the library default)
# wrinkletk.fe.relax and its rule; cached FE results of an older relaxation are rerun ("psi-tc": session-3
# rule, s/10 after every good step; "psi-tc-regrow2": after a raise of the shift s/2, /4, /8, then /10, and
# the forcing ratio against the best earlier residual, 2026-12-16; same equilibria, other step counts)
SETTLE_METHOD = "psi-tc-regrow2"


class CrossFE(FEModel):
    """FEModel with the sparse LU in SuperLU's symmetric mode (``DirectSolver(symmetric=True)``: MMD
    ordering of A^T + A, diagonal pivots preferred) when the scene's solver is the direct one; the
    settle cap is the scene key ``fe.settle_steps`` (:func:`fe_scene`)."""

    def build(self) -> None:
        super().build()
        if self.solver_kind == "direct":
            self.solver = DirectSolver(symmetric=True, modified_newton=self.scene.fe.modified_newton)


def fe_scene(scene):
    """The box scene as the FE runs it: at most SETTLE_STEPS relaxation steps per snapshot (``--settle``)."""
    return scene.with_overrides([f"fe.settle_steps={SETTLE_STEPS}"])


FE_CACHE = cache.folder("cross")  # fe_mu{R}/ (the FE runs) and fe_mesh_onset.csv: validation/cache.py
MESH_ONSET: dict = {}  # mu -> (eps_c error, wavelength error) of the box's FE mesh on a strip (main fills it)


def fe_mesh_onset(mu: float, epw: float, out: Path) -> tuple[float, float]:
    """Relative onset and wavelength errors of the FE mesh of this box (Hex20, ``epw`` per wavelength,
    depth 0.75 wavelength, grading 1.5, aspect 3) on a periodic strip (wrinkletk.fe.onset.fe_onset)
    against the exact theory at the same depth; cached in FE_CACHE/fe_mesh_onset.csv (a minute per ratio, keyed
    on (mu, epw)), the rows written to out/fe_mesh_onset.csv for the report."""
    from wrinkletk.fe.onset import fe_onset

    path = cache.seed(FE_CACHE / "fe_mesh_onset.csv",  # starts from the reference report's rows
                      Path(__file__).resolve().parent / "report" / "cross" / "fe_mesh_onset.csv")
    have = {}
    if path.is_file():
        with open(path, newline="") as fh:
            have = {(float(r["mu"]), float(r["epw"])): r for r in csv.DictReader(fh)}
    r = have.get((float(mu), float(epw)))
    if r is None:
        f = fe_onset(mu, elements_per_wavelength=epw, depth_wavelengths=0.75, grading=1.5, max_aspect=3.0)
        r = {"mu": mu, "epw": epw, "eps_c_theory": f["eps_c_theory"], "eps_c_fe": f["eps_c_fe"],
             "wavelength_theory": f["wavelength_theory"], "wavelength_fe": f["wavelength_fe"]}
        have[(float(mu), float(epw))] = r
        path.parent.mkdir(parents=True, exist_ok=True)
        write_csv(path, list(have.values()))
    report = out / "fe_mesh_onset.csv"  # this run's ratios, for the report
    rows = {}
    if report.is_file():
        with open(report, newline="") as fh:
            rows = {(float(q["mu"]), float(q["epw"])): q for q in csv.DictReader(fh)}
    rows[(float(mu), float(epw))] = r
    write_csv(report, list(rows.values()))
    return (float(r["eps_c_fe"]) / float(r["eps_c_theory"]) - 1.0,
            float(r["wavelength_fe"]) / float(r["wavelength_theory"]) - 1.0)


def box_scene(mu: float, factors=FACTORS, noise: float = 0.01, epw: float = 5.0, depth_wavelengths: float = 0.75,
              cells: int = 2, extra=()) -> tuple[Scene, float, float]:
    """The shared scene: hexagon-commensurate periodic box, exact onset of this depth; (scene, eps_c, lambda).

    cells = 2: Lx = 2 lambda / sqrt(3), Ly = 2 lambda (triad k1 along y); cells = 4: Lx = 2 lambda,
    Ly = 4 lambda / sqrt(3) (k1 along x)."""
    base = Scene.default().with_overrides([f"material.mu_ratio={mu}"])
    on0 = theory.onset_for_scene(base)
    depth = depth_wavelengths * on0.wavelength
    base = base.with_overrides([f"geometry.depth={depth}"])
    on = theory.onset_for_scene(base)
    lam, ec = on.wavelength, on.eps_c  # the mesh and the reduced grid are sized from this wavelength
    eps = [round(f * ec, 7) for f in factors]
    Lx, Ly = (2 * lam / math.sqrt(3), 2 * lam) if cells == 2 else (2 * lam, 4 * lam / math.sqrt(3))
    sc = base.with_overrides([
        f"geometry.Lx={Lx}", f"geometry.Ly={Ly}", f"imperfection.amplitude={noise}",
        'fe.element="hex20"', f"fe.elements_per_wavelength={epw}", 'fe.boundary="periodic"', "fe.grading=1.5",
        "fe.max_aspect=3.0", "fe.max_increment=0.2", 'fe.solver="direct"', f"loading.eps_p={eps}",
        f"reduced.points_per_wavelength={2 * epw}", "output.plots=false", *extra])
    return sc, ec, on.wavelength


def fe_noise_on_lattice(scene) -> np.ndarray:
    """The FE top-surface imperfection (Z - h_top) on the top node lattice, periodic copy dropped: (ny_l, nx_l)
    (:func:`wrinkletk.twin.top_imperfection`: hex20 face centres, which carry no node, the mean of their corners)."""
    return top_imperfection(scene)[:-1, :-1]  # periodic: the max faces repeat the min faces


def reduced_model(scene, noise):
    """The reduced model with the FE noise as its imperfection (the one-line switch)."""
    if IMPERFECTION_KIND == "permanent":
        return ReducedModel(scene.with_overrides(['imperfection.kind="permanent"']), imperfection=noise)
    return ReducedModel(scene.with_overrides(['imperfection.kind="initial"']), imperfection=noise)


def cached_fe(scene, folder: Path) -> dict | None:
    """The cached FE summary in ``folder`` if it was made for ``scene`` (floats to a relative cache.RTOL) with
    this settle (SETTLE_STEPS, SETTLE_METHOD), else None."""
    p = folder / "summary.json"
    if not p.is_file():
        return None
    try:
        s = json.loads(p.read_text())
    except ValueError:
        return None
    if (cache.same_inputs(cache.scene_key(s.get("scene"), "fe"), cache.canonical(fe_scene(scene).inputs("fe")))
            and s.get("settle_steps", 6) == SETTLE_STEPS
            and s.get("settle_method") == SETTLE_METHOD):
        s["cached"] = True
        return s
    return None


def fe_run(scene, folder: Path, rerun: bool, log) -> dict:
    """FE summary for ``scene``: from the cache folder if valid (:func:`cached_fe`), else run (and cache)."""
    p = folder / "summary.json"
    if not rerun:
        s = cached_fe(scene, folder)
        if s is not None:
            return s
        if p.is_file():
            log(f"cache {p}: different scene or settle, rerunning")
    folder.mkdir(parents=True, exist_ok=True)
    for f in folder.iterdir():
        if f.is_file() and (f.suffix in (".npz", ".csv", ".json", ".png")):
            f.unlink()
    m = CrossFE(fe_scene(scene), progress=log)
    c0 = time.process_time()
    s = m.run(folder)
    s["cpu_s"] = time.process_time() - c0  # process CPU time (all threads): the machine is shared
    s["settle_steps"] = SETTLE_STEPS
    s["settle_method"] = SETTLE_METHOD
    s["load_end"] = os.getloadavg()[0]
    write_json(p, s)  # the cached summary keeps the CPU time
    s["cached"] = False
    return s


def fe_static_rows(folder: Path) -> dict:
    """The FE history's static-solve rows by load: {eps_p: (curvature, negative)}; curvature = the Rayleigh
    quotient of the static tangent along the inhomogeneous part of the solution (wrinkletk.fe.loading.march),
    negative = the state is not a minimum (an unstable equilibrium)."""
    p = folder / "history.csv"
    out = {}
    if not p.is_file():
        return out
    with open(p, newline="") as fh:
        for r in csv.DictReader(fh):
            if r.get("kind") == "static" and r.get("ok") == "True":
                cv = float(r["curvature"]) if r.get("curvature") not in (None, "") else math.nan
                out[round(float(r["t_to"]), 9)] = (cv, r.get("negative") == "True" or cv < 0)
    return out


def takeoff(eps, rms, level):
    """First eps where the rms amplitude crosses ``level`` (linear interpolation), or None."""
    for i in range(1, len(eps)):
        if rms[i - 1] < level <= rms[i]:
            return eps[i - 1] + (level - rms[i - 1]) * (eps[i] - eps[i - 1]) / (rms[i] - rms[i - 1])
    return eps[0] if rms and rms[0] >= level else None


def describe_field(w, x, y) -> dict:
    """The same analysis call on both models' fields (periodic, auto polarity, height)."""
    a = analyze(w, x, y, periodic=True, polarity="auto", field="height")
    d = a.to_dict()
    f = w - w.mean()
    return {"rms": float(np.sqrt(np.mean(f ** 2))), "ptp": float(f.max() - f.min()), "wavelength": d.get("wavelength"),
            "pattern": d.get("pattern"), "counts": d.get("counts") or {}, "defects": d.get("defects"),
            "polarity": d.get("polarity"), "psi6": d.get("psi6")}


def counts_text(c) -> str:
    return " ".join(f"{k}:{v}" for k, v in sorted(c.items(), key=lambda kv: int(kv[0])) if v) or "-"


def scene_of(mu, a):
    return box_scene(mu, factors=[float(v) for v in a.factors.split(",")], epw=a.epw)[0]


def compare(mu, a, out: Path, log):
    sc = scene_of(mu, a)
    on = theory.onset_for_scene(sc)
    ec, lam = on.eps_c, on.wavelength
    folder = FE_CACHE / f"fe_mu{mu:g}"
    fe = fe_run(sc, folder, a.rerun_fe, log)
    log(f"mu {mu:g}: FE {'cached' if fe['cached'] else 'ran'} ({fe['runtime_s']:.0f} s, {fe['mesh']['dof']} DOF)")
    noise = fe_noise_on_lattice(sc)
    c0 = time.process_time()
    model = reduced_model(sc, IMPERFECTION_SCALE * noise)
    res = model.run()
    t_red = time.process_time() - c0  # process CPU time
    alt = reduced_model(sc, noise)  # the full top-surface offset as the imperfection (for the report)
    res_alt = alt.run()
    w0_alt = alt.grid.inverse(alt.w0h) if alt.permanent else 0.0
    rows, fields = [], {}
    # compare deflections: FE w = u_z - u_z^hom on the top (the mesh noise not included); the reduced model with a
    # permanent imperfection reports the total shape w, so its imperfection w0 (as the model holds it) is removed
    w0 = model.grid.inverse(model.w0h) if model.permanent else 0.0
    stat = fe_static_rows(folder)
    for fs, rs, ra in zip(fe["snapshots"], res.snapshots, res_alt.snapshots):
        f = load_field(folder / fs["field"])
        d_fe = describe_field(f.w, f.x, f.y)
        d_rd = describe_field(rs.w - w0, rs.x, rs.y)
        c_fe = triad_cell(f.w, sc.geometry.Lx, sc.geometry.Ly, lam)
        c_rd = triad_cell(rs.w - w0, sc.geometry.Lx, sc.geometry.Ly, lam)
        for c, d in ((c_fe, d_fe), (c_rd, d_rd)):
            if d["pattern"] == "flat":
                c["cell"] = "flat"
        if not (np.allclose(f.x, rs.x) and np.allclose(f.y, rs.y)):
            raise SystemExit("FE top lattice and reduced grid differ")
        fields[round(rs.eps_p / ec, 3)] = (f.x, f.y, f.w, rs.w - w0)
        rows.append(dict(mu_ratio=mu, eps_p=rs.eps_p, eps_over_c=rs.eps_p / ec,
                         rms_fe=d_fe["rms"], rms_reduced=d_rd["rms"],
                         rms_ratio=d_rd["rms"] / d_fe["rms"] if d_fe["rms"] > 0 else math.nan,
                         rms_reduced_full_dz=float(np.std(ra.w - w0_alt)),
                         ptp_fe=d_fe["ptp"], ptp_reduced=d_rd["ptp"],
                         wavelength_fe=d_fe["wavelength"], wavelength_reduced=d_rd["wavelength"],
                         pattern_fe=d_fe["pattern"], pattern_reduced=d_rd["pattern"],
                         cell_fe=c_fe["cell"], cell_reduced=c_rd["cell"], balance_fe=c_fe["balance"],
                         balance_reduced=c_rd["balance"],
                         polarity_fe=d_fe["polarity"], polarity_reduced=d_rd["polarity"],
                         counts_fe=counts_text(d_fe["counts"]), counts_reduced=counts_text(d_rd["counts"]),
                         defects_fe=d_fe["defects"], defects_reduced=d_rd["defects"],
                         fe_static=fs.get("static"), reduced_stop=rs.info.get("stop"),
                         fe_curvature=stat.get(round(fs["eps_p"], 9), (math.nan, None))[0],
                         fe_unstable=stat.get(round(fs["eps_p"], 9), (math.nan, None))[1],
                         finite=bool(np.all(np.isfinite(f.w)) and np.all(np.isfinite(rs.w)))))
    meta = dict(mu_ratio=mu, eps_c=ec, wavelength=lam, Lx=sc.geometry.Lx, Ly=sc.geometry.Ly,
                depth=sc.geometry.depth, noise=sc.imperfection.amplitude, noise_rms_lattice=float(noise.std()),
                fe_dof=fe["mesh"]["dof"], fe_mesh=f"{fe['mesh']['nx']} x {fe['mesh']['ny']} x {fe['mesh']['nz']} hex20",
                fe_runtime_s=fe["runtime_s"], fe_cpu_s=fe.get("cpu_s"), fe_load=fe.get("load_end"), fe_cached=fe["cached"], fe_newton=fe.get("newton_iterations"),
                fe_increments=fe.get("increments"), reduced_runtime_s=t_red,
                reduced_grid=f"{model.grid.nx} x {model.grid.ny}", imperfection=IMPERFECTION_KIND,
                imperfection_scale=IMPERFECTION_SCALE,
                takeoff_fe=takeoff([r["eps_p"] for r in rows], [r["rms_fe"] for r in rows], a.takeoff),
                takeoff_reduced=takeoff([r["eps_p"] for r in rows], [r["rms_reduced"] for r in rows], a.takeoff))
    return rows, meta, fields


def trust(rows, tol, wl_tol=0.05):
    """eps_p/eps_c values (>= 1) where the reduced rms is within tol of FE, the wavelengths within wl_tol, and the
    cell shape (:func:`triad_cell`) and polarity agree."""
    def wl_ok(r):
        a, b = r["wavelength_fe"], r["wavelength_reduced"]
        return isinstance(a, float) and isinstance(b, float) and abs(b / a - 1) <= wl_tol
    return [r["eps_over_c"] for r in rows if r["eps_over_c"] >= 1.0 and abs(r["rms_ratio"] - 1) <= tol
            and wl_ok(r) and r["cell_fe"] == r["cell_reduced"] and r["polarity_fe"] == r["polarity_reduced"]]


def plot(all_rows, metas, all_fields, path: Path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mus = sorted(metas)
    fig, axes = plt.subplots(1, 1 + len(mus), figsize=(4.2 * (1 + len(mus)), 3.6))
    ax = axes[0]
    for mu, c in zip(mus, ("C0", "C3", "C2")):
        rr = [r for r in all_rows if r["mu_ratio"] == mu]
        e = [r["eps_over_c"] for r in rr]
        ax.plot(e, [r["rms_fe"] for r in rr], "o-", color=c, label=f"FE mu {mu:g}")
        nc = [r for r in rr if r["fe_static"] is False]
        if nc:
            ax.plot([r["eps_over_c"] for r in nc], [r["rms_fe"] for r in nc], "x", color="k", ms=9,
                    label=f"FE mu {mu:g}: not a static equilibrium")
        ax.plot(e, [r["rms_reduced"] for r in rr], "s--", color=c, mfc="none", label=f"reduced mu {mu:g}")
    ax.axvline(1.0, color="k", lw=0.5)
    ax.set_xlabel("eps_p / eps_c (exact)")
    ax.set_ylabel("rms deflection (h)")
    ax.legend(fontsize=7)
    ax.set_title("amplitude vs load, same box and noise", fontsize=9)
    for ax, mu in zip(axes[1:], mus):
        key = max(all_fields[mu])
        x, y, wf, wr = all_fields[mu][key]
        both = np.hstack([wf - wf.mean(), np.full((wf.shape[0], 2), np.nan), wr - wr.mean()])
        vm = np.nanmax(np.abs(both))
        ax.imshow(both, origin="lower", cmap="RdBu_r", vmin=-vm, vmax=vm)
        ax.set_title(f"mu {mu:g}, {key:g} eps_c: FE (left) | reduced (right)", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def fmt(v, d=4):
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{d}g}" if math.isfinite(v) else "-"
    return str(v)


def main(argv=None) -> int:
    global SETTLE_STEPS
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="validation/report/cross")
    ap.add_argument("--mu", default="10,100", help="modulus ratios (comma separated)")
    ap.add_argument("--extra-mu", default="", help="ratios compared and reported whose acceptance failures are "
                    "listed in the report but do not fail the check (e.g. an FE run known not to converge)")
    ap.add_argument("--rerun-fe", action="store_true", help="ignore cached FE results")
    ap.add_argument("--fe-only", action="store_true", help="run/cache the FE part only")
    ap.add_argument("--settle", type=int, default=SETTLE_STEPS,
                    help="FE relaxation steps per snapshot (library default 100)")
    ap.add_argument("--trust-tol", type=float, default=0.25, help="relative rms tolerance of the trust statement")
    ap.add_argument("--takeoff", type=float, default=0.1, help="rms amplitude (h) that defines the take-off")
    ap.add_argument("--epw", type=float, default=5.0, help="FE elements per wavelength (reduced grid: 2x that)")
    ap.add_argument("--factors", default=",".join(map(str, FACTORS)), help="eps_p / eps_c of the snapshots")
    a = ap.parse_args(argv)
    SETTLE_STEPS = a.settle
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)

    def log(msg):
        print(f"{time.strftime('%H:%M:%S')} {msg}", file=sys.stderr, flush=True)

    mus = [float(v) for v in a.mu.split(",")]
    if a.fe_only:
        for mu in mus:
            fe = fe_run(scene_of(mu, a), FE_CACHE / f"fe_mu{mu:g}", a.rerun_fe, log)
            log(f"mu {mu:g}: FE {'cached' if fe['cached'] else 'ran'} in {fe['runtime_s']:.0f} s")
        return 0
    extra = [float(v) for v in a.extra_mu.split(",")] if a.extra_mu else []
    all_rows, metas, all_fields, bad, info = [], {}, {}, [], []
    for mu in mus + [m for m in extra if m not in mus]:
        MESH_ONSET[mu] = fe_mesh_onset(mu, a.epw, out)
        rows, meta, fields = compare(mu, a, out, log)
        all_rows += rows
        metas[mu], all_fields[mu] = meta, fields
        n_bad = len(bad)
        for r in rows:
            if not r["finite"]:
                bad.append(f"mu {mu:g} eps {r['eps_over_c']:.2f}: non-finite field")
            if r["fe_static"] is False or r["reduced_stop"] not in ("steady", "flat"):
                bad.append(f"mu {mu:g} eps {r['eps_over_c']:.2f}: not converged (FE static {r['fe_static']}, "
                           f"reduced {r['reduced_stop']})")
            if r["eps_over_c"] >= 1.1:
                if not (r["rms_reduced"] > 0.05 and r["rms_fe"] > 0.05):
                    bad.append(f"mu {mu:g} eps {r['eps_over_c']:.2f}: not wrinkled (rms FE {r['rms_fe']:.3g}, "
                               f"reduced {r['rms_reduced']:.3g})")
                elif not (isinstance(r["wavelength_fe"], float) and isinstance(r["wavelength_reduced"], float)
                          and abs(r["wavelength_reduced"] / r["wavelength_fe"] - 1) <= 0.10):
                    bad.append(f"mu {mu:g} eps {r['eps_over_c']:.2f}: wavelength reduced {r['wavelength_reduced']} "
                               f"vs FE {r['wavelength_fe']}")
        if meta["takeoff_fe"] is None or abs(meta["takeoff_fe"] / meta["eps_c"] - 1) > 0.05:
            bad.append(f"mu {mu:g}: FE take-off {meta['takeoff_fe']} not within 5 % of eps_c {meta['eps_c']:.5g}")
        if mu not in mus:  # --extra-mu: compared and reported, its acceptance failures listed, not failed
            info += bad[n_bad:]
            del bad[n_bad:]
    keys = list(all_rows[0])
    with open(out / "cross_models.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(all_rows)
    write_json(out / "cross_models_meta.json", metas)
    plot(all_rows, metas, all_fields, out / "cross_models.png")
    L = ["# Reduced model vs FE on the same scene (issue 6 item 3)", "",
         f"Command: `validation/cross_models.py --out {a.out} --mu {a.mu}"
         + (f" --extra-mu {a.extra_mu}" if a.extra_mu else "") + "` (FE results cached in `validation/.cache/cross/fe_mu*/`, rebuilt when missing, rerun with `--rerun-fe`). Scene and method: the docstring of "
         "`validation/cross_models.py`. Same box, depth, loading and noise field for both models; the reduced grid "
         f"is the FE top-node lattice. Reduced imperfection: **{IMPERFECTION_KIND}**, {IMPERFECTION_SCALE:g} x the FE's "
         "top-surface noise dz, node by node, as the reduced film's stress-free shape: the FE noise moves the top "
         "nodes only, so the film's mid-surface is offset by dz/2 (and its thickness varies by dz); the column "
         "'rms reduced, full dz' is the reduced run with the whole dz as its imperfection. "
         "Compared: the deflection (FE u_z - u_z^hom at the top; reduced w - w0). Run times are process CPU "
         "time (the machine's 2 cores are shared by several sessions; the 1-min load average at the end of the FE "
         "run is given).", "",
         "Size: this box is what the direct solver does in minutes on this machine; the 4-cell box at 6 elements "
         "per wavelength and 1 wavelength deep (24-29k DOF) took about an hour per snapshot at load 12 (earlier "
         "session), so the box is the 2-cell one at 5 Hex20 per wavelength (coarser than the FE default 10: about "
         "1.5 % stiff in eps_c, `report/pareto`).", "", "![amplitude](cross_models.png)", "",
         "| mu_f/mu_s | eps_c (exact, this depth) | lambda_c (h) | box (h) | FE mesh, DOF | FE CPU s (wall s, load) | "
         "reduced grid | reduced CPU s | take-off FE / reduced (rms > " f"{a.takeoff:g} h), eps_p/eps_c |",
         "|---|---|---|---|---|---|---|---|---|"]
    for mu, m in metas.items():
        tf = "-" if m["takeoff_fe"] is None else f"{m['takeoff_fe'] / m['eps_c']:.3f}"
        tr = "-" if m["takeoff_reduced"] is None else f"{m['takeoff_reduced'] / m['eps_c']:.3f}"
        cpu = "-" if m.get("fe_cpu_s") is None else f"{m['fe_cpu_s']:.0f}"
        ld = "" if m.get("fe_load") is None else f", load {m['fe_load']:.1f}"
        L.append(f"| {mu:g} | {m['eps_c']:.5g} | {m['wavelength']:.4g} | {m['Lx']:.3g} x {m['Ly']:.3g} x {m['depth']:.3g} "
                 f"| {m['fe_mesh']}, {m['fe_dof']} | {cpu} ({m['fe_runtime_s']:.0f}{ld}){' cached' if m['fe_cached'] else ''} | "
                 f"{m['reduced_grid']} | {m['reduced_runtime_s']:.1f} | {tf} / {tr} |")
    L += ["", "| mu | eps_p/eps_c | rms FE | rms reduced | reduced/FE | rms reduced, full dz | ptp FE / reduced | "
          "wavelength FE / reduced | cell FE / reduced (triad balance) | pattern FE / reduced | polarity FE / reduced "
          "| counts FE | counts reduced | defects FE / reduced | FE static, curvature |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in all_rows:
        L.append(f"| {r['mu_ratio']:g} | {r['eps_over_c']:.3f} | {fmt(r['rms_fe'])} | {fmt(r['rms_reduced'])} | "
                 f"{fmt(r['rms_ratio'], 3)} | {fmt(r['rms_reduced_full_dz'])} | {fmt(r['ptp_fe'], 3)} / {fmt(r['ptp_reduced'], 3)} | "
                 f"{fmt(r['wavelength_fe'])} / {fmt(r['wavelength_reduced'])} | {r['cell_fe']} / {r['cell_reduced']} "
                 f"({r['balance_fe']:.2f} / {r['balance_reduced']:.2f}) | {r['pattern_fe']} / {r['pattern_reduced']} "
                 f"| {r['polarity_fe']} / {r['polarity_reduced']} | {r['counts_fe']} | {r['counts_reduced']} | "
                 f"{r['defects_fe']} / {r['defects_reduced']} | {r['fe_static']}, {fmt(r['fe_curvature'], 3)}"
                 f"{' (UNSTABLE)' if r['fe_unstable'] else ''} |")
    L += ["", "## Where the reduced model can be trusted (computed from the rows above)", "",
          f"Criterion per snapshot above onset: reduced rms within {int(100 * a.trust_tol)} % of FE, wavelength within "
          "5 %, same cell shape (triad balance: hexagons / rhombic / stripes) and polarity. (The analysis' Voronoi "
          "label, 'pattern', rests on 2 sites here and is shown, not used.)", ""]
    ok_range = {}
    for mu in metas:
        rr = [r for r in all_rows if r["mu_ratio"] == mu]
        above = [r for r in rr if r["eps_over_c"] > 1.0]
        conv = [r for r in above if r["fe_static"] is not False]
        noconv = [r["eps_over_c"] for r in above if r["fe_static"] is False]
        good = trust(conv, a.trust_tol)
        bad_e = [r["eps_over_c"] for r in conv if r["eps_over_c"] not in good]
        L.append(f"- mu {mu:g}: passes at eps_p/eps_c = {', '.join(f'{v:.2f}' for v in good) or 'none'}"
                 + (f"; fails at {', '.join(f'{v:.2f}' for v in bad_e)}" if bad_e else "")
                 + (f"; no FE evidence at {', '.join(f'{v:.2f}' for v in noconv)} (FE snapshot not a static "
                    "equilibrium)" if noconv else "") + ".")
        if good:
            lo_fail = min([e for e in bad_e if e > min(good)], default=None)
            ok_range[mu] = (min(good), max(good) if lo_fail is None else max(e for e in good if e < lo_fail))
    failed_conv = [mu for mu in metas if mu not in ok_range
                   and any(r["fe_static"] is not False for r in all_rows if r["mu_ratio"] == mu and r["eps_over_c"] > 1)]
    if ok_range:
        L += ["", "**Trust range (tested):** " + "; ".join(
            f"mu_f/mu_s = {mu:g}: eps_p/eps_c from {lo:.2f} to {hi:.2f}" for mu, (lo, hi) in ok_range.items())
              + f" (ratios tested: {', '.join(f'{m:g}' for m in metas)}; snapshots at "
              f"{', '.join(f'{f:g}' for f in sorted({round(r['eps_over_c'], 2) for r in all_rows}))} eps_c). "
              "So the numbers: mu_f/mu_s " + (f"{min(ok_range):g} to {max(ok_range):g}" if len(ok_range) > 1 else
                                               f"{min(ok_range):g} only")
              + ", eps_p/eps_c " + f"{min(v[0] for v in ok_range.values()):.2f} to "
              f"{max(v[1] for v in ok_range.values()):.2f}. "
              + (f"At mu_f/mu_s = {', '.join(f'{m:g}' for m in failed_conv)} the FE snapshots are static equilibria "
                 "and the criterion fails (amplitude, wavelength or cell shape: see the discrepancies; the FE mesh "
                 "error of the box is quoted there, it grows with the ratio). " if failed_conv else "")
              + "Outside the tested ratios and loads there is no FE evidence here (not a verdict against the reduced "
              "model); below onset see the first discrepancy line of each ratio."]
    else:
        L += ["", "**Trust range:** no tested snapshot passes the criterion; the reduced model is not confirmed by "
              "this FE comparison at the tested ratios and loads."]
    L += ["", "## Discrepancies and their explanations", ""]
    for mu, m in metas.items():
        rr = [r for r in all_rows if r["mu_ratio"] == mu]
        below = [r for r in rr if r["eps_over_c"] < 1.0]
        above = [r for r in rr if r["eps_over_c"] > 1.0]
        for r in below:
            L.append(f"- mu {mu:g}, {r['eps_over_c']:.2f} eps_c (below onset): FE rms {fmt(r['rms_fe'], 3)} h, reduced "
                     f"{fmt(r['rms_reduced'], 3)} h (ratio {fmt(r['rms_ratio'], 3)}; with the full dz as imperfection "
                     f"{fmt(r['rms_reduced_full_dz'], 3)} h, ratio {fmt(r['rms_reduced_full_dz'] / r['rms_fe'], 3)}). "
                     "Below onset the deflection is the imperfection amplified by the approach to the onset (mode by "
                     f"mode, for a mode at k_c the response is {r['eps_over_c'] / (1 - r['eps_over_c']):.2g} x its "
                     "imperfection), so it is linear in the imperfection: the factor 2 between dz and dz/2 shows in "
                     "full, and which one matches the FE says how the FE's top-node noise acts (a mid-surface offset "
                     "dz/2; its thickness variation adds no transverse load at first order). The rest: each model's "
                     "neutral curve sets the amplification (a 1 % shift of eps_c, the FE mesh at 5 per wavelength, "
                     "changes the k_c amplification by ~10 % at 0.9 eps_c) and the reduced grid's 2/3 rule drops the "
                     "noise's high modes (hardly amplified).")
        bad_fe = [r for r in above if r["fe_static"] is False]
        if bad_fe:
            L.append(f"- mu {mu:g}: the FE snapshots at " + ", ".join(f"{r['eps_over_c']:.2f}" for r in bad_fe)
                     + f" eps_c are NOT static equilibria: after at most {SETTLE_STEPS} pseudo-transient relaxation "
                     "steps the static residual was above the tolerance, and the FE kept the relaxed, still evolving state "
                     "(rms " + ", ".join(f"{r['rms_fe']:.3g}" for r in bad_fe) + " h against the reduced "
                     + ", ".join(f"{r['rms_reduced']:.3g}" for r in bad_fe) + " h). These rows compare the "
                     "reduced equilibrium with an unfinished FE relaxation, not two equilibria: the amplitude, "
                     "take-off and wavelength differences at this ratio are the FE's, and say nothing about the "
                     "reduced model. (The growth near onset is slow, ~ 1/(eps/eps_c - 1), and slower at large "
                     "mu_f/mu_s in the FE's pseudo-time; the library's default is 100 steps, `--settle`.)")
        above = [r for r in above if r["fe_static"] is not False]
        if above:
            ratios = [r["rms_ratio"] for r in above if math.isfinite(r["rms_ratio"])]
            if ratios:
                L.append(f"- mu {mu:g}, above onset: reduced/FE rms from {min(ratios):.3f} to {max(ratios):.3f} "
                         "(" + ", ".join(f"{r['eps_over_c']:.2f}: {r['rms_ratio']:.3f}" for r in above) + "). Contributions: (i) "
                         + (f"the FE mesh of this box is stiff: its strip onset is {100 * MESH_ONSET[mu][0]:+.1f} % "
                            f"and wavelength {100 * MESH_ONSET[mu][1]:+.1f} % off the exact values at this depth "
                            "(`fe_mesh_onset.csv`, wrinkletk.fe.onset.fe_onset on the same mesh)"
                            if mu in MESH_ONSET else "the FE mesh (Hex20 at 5 elements per wavelength) is stiff")
                         + ", which lowers the FE "
                         "amplitude most near onset, where the amplitude is most sensitive to the distance from eps_c; "
                         "(ii) the reduced model is a small-slope FvK plate on a linear substrate with the exact onset "
                         "and a cubic (hexagon) term from theory at onset: its amplitude error grows with the amplitude "
                         "(substrate and film nonlinearity beyond cubic order, finite rotations); (iii) the FE "
                         f"snapshots are relaxed by at most {SETTLE_STEPS} pseudo-transient steps to a static "
                         "equilibrium (`SETTLE_STEPS`, wrinkletk.fe.relax), the reduced ones to rtol.")
            wl = [(r["eps_over_c"], r["wavelength_fe"], r["wavelength_reduced"]) for r in above
                  if isinstance(r["wavelength_fe"], float) and isinstance(r["wavelength_reduced"], float)]
            if wl:
                L.append(f"- mu {mu:g}: wavelength reduced/FE " + ", ".join(f"{e:.2f}: {b / a_:.3f}" for e, a_, b in wl)
                         + " (both quantised by the box: |k| = k_c is the only triad mode near the onset).")
            pats = [(r["eps_over_c"], r["cell_fe"], r["cell_reduced"]) for r in above
                    if r["cell_fe"] != r["cell_reduced"]]
            if pats:
                L.append(f"- mu {mu:g}: cell shapes differ at " + ", ".join(f"{e:.2f} (FE {p1}, reduced {p2})"
                                                                       for e, p1, p2 in pats)
                         + ": the hexagon/stripe competition is decided by the cubic term (reduced: from theory at "
                         "onset) against the quartic one; a 2-cell box has one triad only, so a difference here is a "
                         "difference in that balance.")
            pol = [(r["eps_over_c"], r["polarity_fe"], r["polarity_reduced"]) for r in above
                   if r["polarity_fe"] != r["polarity_reduced"]]
            if pol:
                L.append(f"- mu {mu:g}: polarity differs at " + ", ".join(f"{e:.2f} (FE {p1}, reduced {p2})"
                                                                      for e, p1, p2 in pol)
                         + ": the sign of the cubic (hexagon) term decides dents vs bumps.")
        if m["takeoff_fe"] is not None and m["takeoff_reduced"] is not None and not bad_fe:
            d = m["takeoff_reduced"] / m["takeoff_fe"] - 1
            L.append(f"- mu {mu:g}: take-off (rms > {a.takeoff:g} h) FE {m['takeoff_fe'] / m['eps_c']:.3f} eps_c, reduced "
                     f"{m['takeoff_reduced'] / m['eps_c']:.3f} eps_c ({100 * d:+.1f} %): same imperfection, so the "
                     "difference is the models' onsets (FE mesh stiffness) and their amplitude growth; the linear "
                     "interpolation between snapshots 0.1-0.15 eps_c apart limits the take-off to about +-2 %.")
    L += ["", "## Acceptance", "", f"Checked ratios: {', '.join(f'{m:g}' for m in mus)}: "
          + ("all checks pass." if not bad else "FAILED: " + "; ".join(bad))]
    if extra:
        L += ["", f"Reported, not accepted (`--extra-mu {a.extra_mu}`): these ratios' acceptance failures, listed "
              "here so nobody reads them as passes: " + ("; ".join(info) if info else "none") + "."]
    (out / "cross_models.md").write_text("\n".join(L) + "\n")
    print(f"cross models: mu {a.mu}; report {out / 'cross_models.md'}")
    for b in bad:
        print("FAILED: " + b)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
