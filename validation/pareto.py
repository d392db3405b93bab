"""Run time against error for both models (issue 6 item 4): resolutions and tolerances swept, Pareto fronts.

Three sweeps, each point = (process CPU time, error against a reference).  Run time is the process CPU
time (``time.process_time``, all threads of the process): the machine's 2 cores are shared by several
sessions, so wall time measures the others' load; the wall time and the load average are in the CSV.

A. Reduced model, post-buckled field: mu_ratio 10, 12 x 12 theory wavelengths, eps_p = 1.1 eps_c, the same
   seeded noise at every resolution (``ReducedModel.initial_state`` is resolution independent);
   reduced.points_per_wavelength x reduced.rtol with the default coarse-to-fine start (reduced.coarse_ppw,
   the scene default; off at ppw <= coarse_ppw), and direct runs (coarse_ppw 0) at the default rtol; reference = a direct run on the
   finest grid at the tightest tolerance.  One untimed run first (imports, FFTW plans, Numba cache).
   Errors: relative L2 difference of the relaxed field w from the reference (the reference's Fourier
   series truncated to the coarse grid's modes and evaluated on it), |E / E_ref - 1|, |rms / rms_ref - 1|.
   (The reduced onset has no resolution error: its linear operator is exact for every resolved mode,
   ``validation/reduced_onset.py``.)
B. FE onset: ``wrinkletk.fe.onset.fe_onset`` (periodic plane-strain strips, first loss of positive
   definiteness, minimised over the strip length) for hex20 and hex8 (F-bar) at several elements per
   wavelength, mu_ratio 10; error |eps_c^FE / eps_c^exact - 1| against the exact theory at the same depth.
C. FE post-buckled field: a periodic strip Lx = lambda_c, 2 (hex20) or 4 (hex8) elements across y
   (the 4 surface points the analysis needs; the noise makes it nearly plane strain),
   depth 0.75 lambda_c, mu_ratio 10, eps_p = 1.2 eps_c from 1 % h noise, ``wrinkletk.fe.model.FEModel`` with
   the direct solver, over fe.elements_per_wavelength x fe.rtol (hex20; hex8 at the finer meshes);
   reference = hex20 at the finest mesh and tightest tolerance.  Errors: |rms / rms_ref - 1| of the
   top-surface deflection and the relative L2 difference of the deflection profile w(x) (reference
   interpolated linearly onto the coarse nodes, minimised over translations: the strip's wrinkle phase is
   arbitrary).

The defaults of both models are marked (the scene's reduced.points_per_wavelength, reduced.coarse_ppw and
reduced.rtol: 16, 6, 1e-4; fe.element, fe.elements_per_wavelength, fe.rtol: hex20, 10, 1e-8) and the Pareto front
(no other point both faster and more accurate) is drawn.  The FE rows are written to ``pareto_fe.csv``
in --out and cached in validation/.cache/pareto/pareto_fe.csv (validation/cache.py; ``--fe-only`` fills
it); quick mode runs a smaller reduced sweep and reuses the cached rows when they are there (else it runs
an FE subset and caches it; a full run replaces them).

Acceptance (exit 1): every run finite and converged (reduced stop steady, FE snapshot static); errors
decrease from the coarsest to the finest resolution at the tightest tolerance in each sweep.

    .venv/bin/python validation/pareto.py --out validation/report/pareto [--quick]
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from wrinkletk import theory
from wrinkletk.fe.onset import fe_onset
from wrinkletk.reduced.model import ReducedModel
from wrinkletk.scene import Scene

import cache

_D = Scene.default()
DEFAULTS = {"reduced": {"ppw": float(_D.reduced.points_per_wavelength), "coarse": float(_D.reduced.coarse_ppw),
                        "rtol": float(_D.reduced.rtol)},
            "fe": {"epw": float(_D.fe.elements_per_wavelength), "element": str(_D.fe.element), "rtol": float(_D.fe.rtol)}}


def spectral_on(w_ref: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """The Fourier series of w_ref (ny, nx) truncated to the modes of a grid of ``shape`` and evaluated on it."""
    ny, nx = shape
    F = np.fft.fft2(w_ref) / w_ref.size
    G = np.zeros((ny, nx), complex)
    ky = np.fft.fftfreq(ny, 1.0 / ny).astype(int)
    kx = np.fft.fftfreq(nx, 1.0 / nx).astype(int)
    RY, RX = F.shape
    for i, a in enumerate(ky):
        if abs(a) >= ny // 2 or abs(a) >= RY // 2:
            continue
        for j, b in enumerate(kx):
            if abs(b) >= nx // 2 or abs(b) >= RX // 2:
                continue
            G[i, j] = F[a % RY, b % RX]
    return np.real(np.fft.ifft2(G) * G.size)


def reduced_sweep(ppws, rtols, ref_ppw, ref_rtol, direct_ppws=(), factor=1.1, n_lambda=12):
    """ppw x rtol with the default coarse-to-fine start (reduced.coarse_ppw = DEFAULTS coarse; off where
    ppw <= coarse), plus direct runs (coarse_ppw = 0) at ``direct_ppws`` and the default rtol; the
    reference (ref_ppw, ref_rtol) is a direct run.  Run time = process CPU time (all threads)."""
    rows = []
    scene0 = Scene.default().with_overrides(["material.mu_ratio=10"])
    on = theory.onset_for_scene(scene0)
    L = n_lambda * on.wavelength
    cdef, rdef = DEFAULTS["reduced"]["coarse"], DEFAULTS["reduced"]["rtol"]
    runs = ([(p, r, cdef if p > cdef else 0.0) for p in ppws for r in rtols]
            + [(p, rdef, 0.0) for p in direct_ppws if p > cdef] + [(ref_ppw, ref_rtol, 0.0)])
    warm = scene0.with_overrides([f"geometry.Lx={L}", f"geometry.Ly={L}", f"loading.eps_p=[{factor * on.eps_c}]",
                                  "reduced.points_per_wavelength=8", "reduced.rtol=1e-2", "output.plots=false"])
    ReducedModel(warm).run()  # untimed: imports, FFTW plans, Numba cache loads
    for i, (ppw, rtol, coarse) in enumerate(runs):
        sc = scene0.with_overrides([f"geometry.Lx={L}", f"geometry.Ly={L}", f"loading.eps_p=[{factor * on.eps_c}]",
                                    f"reduced.points_per_wavelength={ppw}", f"reduced.rtol={rtol}",
                                    f"reduced.coarse_ppw={coarse}", "output.plots=false"])
        t0, c0 = time.perf_counter(), time.process_time()
        m = ReducedModel(sc)
        res = m.run()
        dt, dc = time.perf_counter() - t0, time.process_time() - c0
        s = res.snapshots[-1]
        sweep = "post-buckled field, " + (f"coarse start {coarse:g}" if coarse else "direct")
        rows.append(dict(model="reduced", sweep=sweep, resolution=ppw, rtol=rtol, coarse=coarse, grid=f"{m.grid.nx}",
                         runtime_s=dc, wall_s=dt, steps=s.info["steps"], stop=s.info["stop"], energy=s.energy,
                         rms=float(np.std(s.w)), w=s.w, load=os.getloadavg()[0], ref=i == len(runs) - 1))
        print(f"  reduced ppw {ppw:g} rtol {rtol:g} coarse {coarse:g}: CPU {dc:.2f} s (wall {dt:.2f} s), "
              f"{s.info['steps']} steps, {s.info['stop']}", file=sys.stderr, flush=True)
    ref = rows[-1]
    for r in rows:
        wr = spectral_on(ref["w"], r["w"].shape)
        r["error_field"] = float(np.linalg.norm(r["w"] - wr) / np.linalg.norm(wr))
        r["error_energy"] = abs(r["energy"] / ref["energy"] - 1)
        r["error_rms"] = abs(r["rms"] / ref["rms"] - 1)
        r["error"] = r["error_field"]
        r["finite"] = bool(np.all(np.isfinite(r["w"])))
        r["converged"] = r["stop"] == "steady"
    for r in rows:
        r.pop("w")
    return [r for r in rows if not r["ref"]], ref


def fe_onset_sweep(configs, mu=10.0, sink=None):
    rows = []
    for rule, epw in configs:
        t0, c0 = time.perf_counter(), time.process_time()
        d = fe_onset(mu, elements_per_wavelength=epw, depth_wavelengths=1.0, rule=rule, film_layers=3)
        dt, dc = time.perf_counter() - t0, time.process_time() - c0
        err = abs(d["eps_c_fe"] / d["eps_c_theory"] - 1)
        rows.append(dict(model="fe", sweep=f"onset {rule}", resolution=epw, rtol="", grid=f"{d['strips'][0]['dof']} DOF/strip",
                         runtime_s=dc, wall_s=dt, error=err, error_onset=err,
                         error_wavelength=abs(d["wavelength_fe"] / d["wavelength_theory"] - 1),
                         finite=math.isfinite(d["eps_c_fe"]), converged=True, load=os.getloadavg()[0]))
        print(f"  FE onset {rule} epw {epw:g}: err {err:.2e}, CPU {dc:.1f} s (wall {dt:.1f} s)", file=sys.stderr,
              flush=True)
        if sink:
            sink(rows)
    return rows


def strip_scene(element, epw, rtol, factor=1.2, mu=10.0):
    base = Scene.default().with_overrides([f"material.mu_ratio={mu}"])
    lam0 = theory.onset_for_scene(base).wavelength
    base = base.with_overrides([f"geometry.depth={0.75 * lam0}"])
    on = theory.onset_for_scene(base)
    sc = base.with_overrides([
        f"geometry.Lx={on.wavelength}", f"geometry.Ly={(2 if element == 'hex20' else 4) * on.wavelength / epw}", f"fe.element='{element}'",
        f"fe.elements_per_wavelength={epw}", "fe.boundary='periodic'", "fe.grading=1.5", "fe.max_aspect=3.0",
        f"fe.rtol={rtol}", "fe.solver='direct'", f"loading.eps_p=[{factor * on.eps_c}]", "output.plots=false"])
    return sc, on


def profile_error(x, w, x_ref, w_ref, n_shift=2000) -> float:
    """Relative L2 difference of a periodic profile w(x) from the reference, minimised over translations.

    The periodic strip is translation invariant: the wrinkle's phase is set by the noise and differs between
    meshes, so the reference (linear interpolation, period L) is shifted by s in [0, L) (n_shift values) and
    the smallest ||w - w_ref(x + s)|| / ||w_ref|| is returned."""
    L = x_ref[-1] + (x_ref[1] - x_ref[0])
    best = math.inf
    for sft in np.linspace(0.0, L, n_shift, endpoint=False):
        wr = np.interp(x + sft, x_ref, w_ref, period=L)
        best = min(best, float(np.linalg.norm(w - wr) / np.linalg.norm(wr)))
    return best


def fe_field_sweep(configs, ref_cfg, sink=None):
    """The reference first, then each configuration with its errors (so a killed sweep keeps its rows)."""
    from wrinkletk.fe.model import FEModel

    rows, ref = [], None
    for element, epw, rtol in [ref_cfg] + list(configs):
        sc, on = strip_scene(element, epw, rtol)
        with tempfile.TemporaryDirectory() as d:
            t0, c0 = time.perf_counter(), time.process_time()
            m = FEModel(sc, progress=lambda s: None)
            s = m.run(d)
            dt, dc = time.perf_counter() - t0, time.process_time() - c0
            sn = s["snapshots"][-1]
            with np.load(Path(d) / sn["field"]) as z:  # a strip: too few y points for load_field's checks
                fx, fw = np.array(z["x"]), np.array(z["w"])
            prof = fw.mean(axis=0)
        r = dict(model="fe", sweep=f"post-buckled {element}", resolution=epw, rtol=rtol,
                 grid=f"{s['mesh']['dof']} DOF", runtime_s=dc, wall_s=dt, steps=s["increments"],
                 newton=s["newton_iterations"], rms=float(np.std(prof)), x=fx, w=prof - prof.mean(),
                 finite=bool(np.all(np.isfinite(fw))), converged=bool(sn.get("static", True)),
                 load=os.getloadavg()[0])
        print(f"  FE strip {element} epw {epw:g} rtol {rtol:g}: CPU {dc:.1f} s (wall {dt:.1f} s), rms {r['rms']:.4g}",
              file=sys.stderr, flush=True)
        if ref is None:
            ref = r
            continue
        r["error_field"] = profile_error(r["x"], r["w"], ref["x"], ref["w"])
        r["error_rms"] = abs(r["rms"] / ref["rms"] - 1)
        r["error"] = r["error_rms"]
        rows.append(r)
        if sink:
            sink([{k: v for k, v in q.items() if k not in ("x", "w")} for q in rows])
    for r in rows:
        r.pop("x")
        r.pop("w")
    return rows, ref


def pareto_front(rows):
    pts = sorted(rows, key=lambda r: (r["runtime_s"], r["error"]))
    front, best = [], math.inf
    for r in pts:
        if r["error"] < best:
            front.append(r)
            best = r["error"]
    return front


KEYS = ["model", "sweep", "resolution", "rtol", "coarse", "grid", "runtime_s", "wall_s", "steps", "newton", "stop", "error", "error_field",
        "error_energy", "error_rms", "error_onset", "error_wavelength", "finite", "converged", "pareto", "default", "load",
        "mode"]


def read_csv(path):
    out = []
    with open(path) as fh:
        for r in csv.DictReader(fh):
            for k in ("resolution", "coarse", "runtime_s", "wall_s", "error", "error_field", "error_rms", "error_onset", "error_wavelength",
                      "error_energy", "load"):
                if r.get(k) not in (None, ""):
                    r[k] = float(r[k])
            if r.get("rtol") not in (None, ""):
                r["rtol"] = float(r["rtol"])
            for k in ("finite", "converged"):
                r[k] = r[k] == "True"
            out.append(r)
    return out


def write_csv(path, rows):
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=KEYS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in KEYS})


def is_default(r):
    d = DEFAULTS[r["model"]]
    if r["model"] == "reduced":
        return (math.isclose(r["resolution"], d["ppw"]) and math.isclose(r["rtol"], d["rtol"])
                and math.isclose(r.get("coarse") or 0.0, d["coarse"]))
    if r["sweep"].startswith("onset"):
        return r["sweep"] == f"onset {d['element']}" and math.isclose(r["resolution"], d["epw"])
    return r["sweep"] == f"post-buckled {d['element']}" and math.isclose(r["resolution"], d["epw"]) and \
        math.isclose(r["rtol"], d["rtol"])


def plot(groups, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(groups), figsize=(4.3 * len(groups), 3.8))
    for ax, (title, rows, ylabel) in zip(np.atleast_1d(axes), groups):
        series = {}
        for r in rows:
            series.setdefault((r["sweep"], r["rtol"]), []).append(r)
        for (sw, rt), rr in sorted(series.items(), key=lambda kv: str(kv[0])):
            rr = sorted(rr, key=lambda r: r["resolution"])
            lab = sw + (f", rtol {rt:g}" if rt != "" else "")
            ax.loglog([r["runtime_s"] for r in rr], [max(r["error"], 1e-16) for r in rr], "o-", ms=4, label=lab)
            for r in rr:
                ax.annotate(f"{r['resolution']:g}", (r["runtime_s"], max(r["error"], 1e-16)), fontsize=6)
        fr = pareto_front(rows)
        ax.loglog([r["runtime_s"] for r in fr], [max(r["error"], 1e-16) for r in fr], "k-", lw=2, alpha=0.3,
                  label="Pareto front")
        for r in rows:
            if r.get("default"):
                ax.loglog(r["runtime_s"], max(r["error"], 1e-16), "*", color="gold", mec="k", ms=14, label="default")
        ax.set_xlabel("process CPU time (s)")
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def _pick(rows, sweep_start, res, rtol=None):
    for r in rows:
        if r["sweep"].startswith(sweep_start) and math.isclose(r["resolution"], res) and \
                (rtol is None or (r["rtol"] != "" and math.isclose(r["rtol"], rtol))):
            return r
    return None


def defaults_text(red, fe_rows) -> list[str]:
    """What the curves say about each default, with the numbers (written from the rows; a missing point is said)."""
    L = ["", "## What the curves support (numbers from the tables above)", ""]
    d = DEFAULTS["reduced"]
    dr = _pick(red, "post-buckled field, coarse", d["ppw"], d["rtol"])
    direct = _pick(red, "post-buckled field, direct", d["ppw"], d["rtol"])
    d8 = _pick(red, "post-buckled field, direct", d["coarse"], d["rtol"])
    if dr and direct and d8:
        L.append(f"- Reduced, coarse-to-fine start: at rtol {d['rtol']:g}, {d['ppw']:g} points per wavelength cost "
                 f"{dr['runtime_s']:.2f} s CPU with the coarse start at {d['coarse']:g} against {direct['runtime_s']:.2f} s "
                 f"direct ({direct['runtime_s'] / dr['runtime_s']:.1f}x) and {d8['runtime_s']:.2f} s for a direct "
                 f"{d['coarse']:g}-point run, at the same error ({dr['error']:.2e} / {direct['error']:.2e} / "
                 f"{d8['error']:.2e}): " + ("the coarse start makes the default resolution cost about what "
                 f"{d['coarse']:g} points cost. Supported." if dr["runtime_s"] <= 1.5 * d8["runtime_s"] else
                 f"the coarse start does not bring the default down to the cost of {d['coarse']:g} points here."))
    tight = min((r["rtol"] for r in red), default=None)
    if tight is not None:
        byp = {r["resolution"]: r["error"] for r in red if math.isclose(r["rtol"], tight)}
        L.append(f"- Reduced, resolution: at the tightest rtol ({tight:g}) the field error is "
                 + ", ".join(f"{e:.1e} at {p:g}" for p, e in sorted(byp.items()))
                 + " points per wavelength (at 1.1 eps_c). Higher resolution than the smallest converged one is a "
                 "margin for deeper post-buckling (sharper profiles); its cost is set by the coarse start (above).")
    rts = sorted({r["rtol"] for r in red}, reverse=True)
    row = []
    for rt in rts:
        r = _pick(red, "post-buckled field, coarse", d["ppw"], rt)
        if r:
            row.append(r)
    if row:
        L.append("- Reduced, rtol (at the default resolution): " + "; ".join(
            f"{r['rtol']:g}: field {r['error']:.1e}, energy {r['error_energy']:.1e}, rms {r['error_rms']:.1e}, "
            f"{r['runtime_s']:.2f} s" for r in row) + ".")
        dflt = next((r for r in row if math.isclose(r["rtol"], d["rtol"])), None)
        conv = [r for r in row if r["error"] < 1e-2]
        if dflt and dflt["error"] > 1e-2 and conv:
            c = max(conv, key=lambda r: r["rtol"])
            L.append(f"  At the default rtol the rms and energy are within {dflt['error_rms']:.0e} / "
                     f"{dflt['error_energy']:.0e} but the field is {100 * dflt['error']:.0f} % off the converged one "
                     "(the relaxation stops while the arrangement is still evolving slowly at 1.1 eps_c); the field "
                     f"is within 1 % from rtol {c['rtol']:g} on, at {c['runtime_s'] / dflt['runtime_s']:.1f}x the CPU "
                     "time. So the default rtol is adequate for amplitude, wavelength and energy, NOT for the final "
                     f"arrangement (defects); rtol {c['rtol']:g} would be. Decided in issue 6 "
                     "(report/reduced/stopping_rule.md, measured on the paper scenes past the stop): `wrinkletk "
                     "screen` keeps rtol 1e-4 (label converged in all 6 scenes, wavelength within 0.3 % on "
                     "paper-size boxes; defect counts not converged: Fig. 3c 391 at 1e-4 vs 242 at 1e-6), and the "
                     "paper comparisons use rtol 1e-6 (validation/reduced_paper.py's default `--rtol`), capped at "
                     "reduced.max_steps, with the default-stop count and the trend stated.")
    f = DEFAULTS["fe"]
    on = {r["resolution"]: r for r in fe_rows if r["sweep"] == f"onset {f['element']}"}
    pb = {r["resolution"]: r for r in fe_rows if r["sweep"] == f"post-buckled {f['element']}"
          and r["rtol"] != "" and math.isclose(r["rtol"], f["rtol"])}
    if on:
        L.append(f"- FE, onset ({f['element']}): error " + ", ".join(
            f"{on[k]['error']:.1e} at {k:g} ({on[k]['runtime_s']:.1f} s)" for k in sorted(on))
            + " elements per wavelength; hex8 F-bar: " + ", ".join(
                f"{r['error']:.1e} at {r['resolution']:g} ({r['runtime_s']:.1f} s)" for r in fe_rows
                if r["sweep"] == "onset hex8fbar") + ". The default "
            + ("is" if any(r.get("default") for r in pareto_front([r for r in fe_rows if r["sweep"].startswith("onset")]))
               else "is NOT") + " on the Pareto front.")
    if pb:
        L.append(f"- FE, post-buckled strip ({f['element']}, rtol {f['rtol']:g}): rms error " + ", ".join(
            f"{pb[k]['error']:.1e} at {k:g} ({pb[k]['runtime_s']:.1f} s)" for k in sorted(pb))
            + "; the default " + ("is" if any(r.get("default") for r in pareto_front(
                [r for r in fe_rows if r["sweep"].startswith("post")])) else "is NOT") + " on the Pareto front. "
            + "Newton rtol at 6 per wavelength: " + ", ".join(
                f"{r['rtol']:g}: {r['error']:.2e} ({r['runtime_s']:.1f} s)" for r in fe_rows
                if r["sweep"] == f"post-buckled {f['element']}" and math.isclose(r["resolution"], 6))
            + " (Newton converges quadratically: the rtol hardly changes the result). Hex8: " + ", ".join(
                f"{r['error']:.1e} at {r['resolution']:g} ({r['runtime_s']:.1f} s)" for r in fe_rows
                if r["sweep"] == "post-buckled hex8") + ".")
    return L


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="validation/report/pareto")
    ap.add_argument("--quick", action="store_true", help="small reduced sweep; FE rows from pareto_fe.csv if present")
    ap.add_argument("--rerun-fe", action="store_true", help="run the FE sweeps even if pareto_fe.csv exists")
    ap.add_argument("--fe-only", action="store_true", help="run the FE sweeps only (write pareto_fe.csv), no report")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()
    if a.fe_only:
        red = []
    elif a.quick:
        red, ref = reduced_sweep((6, 8, 12, 16), (1e-3, 1e-4, 1e-6, 1e-8), 24, 1e-9, direct_ppws=(12, 16))
    else:
        red, ref = reduced_sweep((4, 6, 8, 12, 16, 24), (1e-3, 1e-4, 1e-5, 1e-6, 1e-8), 32, 1e-10,
                                 direct_ppws=(12, 16, 24))
    fe_csv = cache.seed(cache.folder("pareto", "pareto_fe.csv"),  # the FE rows' cache; a copy goes to out
                        Path(__file__).resolve().parent / "report" / "pareto" / "pareto_fe.csv")
    fe_csv.parent.mkdir(parents=True, exist_ok=True)
    fe_source = "run now"
    if fe_csv.is_file() and not a.rerun_fe and a.quick and not a.fe_only:
        fe_rows = [r for r in read_csv(fe_csv) if isinstance(r.get("error"), float)]
        fe_source = (f"reused from {fe_csv.name} (written by a {fe_rows[0].get('mode', '?')} run of this script; "
                     "--rerun-fe to recompute)")
    else:
        if a.quick:
            on_cfg = [("hex20", 6), ("hex20", 10), ("hex8fbar", 12)]
            fd_cfg = [("hex20", 6, 1e-8), ("hex20", 10, 1e-8), ("hex20", 10, 1e-4)]
            fd_ref = ("hex20", 16, 1e-10)
        else:
            on_cfg = [("hex20", n) for n in (4, 6, 8, 10, 12)] + [("hex8fbar", n) for n in (8, 12, 16, 24)]
            fd_cfg = ([("hex20", n, 1e-8) for n in (4, 6, 8, 10)] + [("hex20", 6, r) for r in (1e-4, 1e-6)]
                      + [("hex8", n, 1e-8) for n in (8, 16)])
            fd_ref = ("hex20", 12, 1e-10)
        done = []

        def sink(rows, _done=done):  # partial results survive a killed run (mode 'partial')
            write_csv(fe_csv, [dict(r, mode="partial") for r in _done + rows])

        fo = fe_onset_sweep(on_cfg, sink=sink)
        done += fo
        ff, fref = fe_field_sweep(fd_cfg, fd_ref, sink=sink)
        fe_rows = fo + ff
        for r in fe_rows:
            r["default"] = is_default(r)
        for r in fe_rows:
            r["mode"] = "quick" if a.quick else "full"
        write_csv(fe_csv, fe_rows)
    shutil.copyfile(fe_csv, out / "pareto_fe.csv")  # the rows used, byte for byte
    if a.fe_only:
        print(f"pareto: {len(fe_rows)} FE rows in {fe_csv}")
        return 0
    for r in red + fe_rows:
        r["default"] = is_default(r)
        r["pareto"] = False
    groups = [("A. reduced: post-buckled field (1.1 eps_c, mu 10)", red, "relative L2 field error vs finest"),
              ("B. FE onset vs exact theory (mu 10)", [r for r in fe_rows if r["sweep"].startswith("onset")],
               "|eps_c FE / exact - 1|"),
              ("C. FE post-buckled strip (1.2 eps_c, mu 10)", [r for r in fe_rows if r["sweep"].startswith("post")],
               "|rms / rms_finest - 1|")]
    for _, rows, _ in groups:
        for r in pareto_front(rows):
            r["pareto"] = True
    write_csv(out / "pareto.csv", red + fe_rows)
    plot(groups, out / "pareto.png")
    bad = []
    for r in red + fe_rows:
        if not r["finite"]:
            bad.append(f"{r['sweep']} {r['resolution']} {r['rtol']}: non-finite")
        if not r["converged"]:
            bad.append(f"{r['sweep']} {r['resolution']} {r['rtol']}: not converged")
    for title, rows, _ in groups:
        tight = {}
        for r in rows:
            tight.setdefault(r["sweep"], []).append(r)
        for sw, rr in tight.items():
            rt = min((r["rtol"] for r in rr if r["rtol"] != ""), default="")
            rr = sorted([r for r in rr if r["rtol"] == rt], key=lambda r: r["resolution"])
            if len(rr) >= 2 and not rr[-1]["error"] < rr[0]["error"]:
                bad.append(f"{sw}: error does not fall with resolution ({rr[0]['error']:.2e} -> {rr[-1]['error']:.2e})")
    L = ["# Run time against error, both models (issue 6 item 4)", "",
         f"Command: `.venv/bin/python validation/pareto.py --out {a.out}{' --quick' if a.quick else ''}`; "
         f"{time.perf_counter() - t_all:.0f} s wall, {time.process_time():.0f} s process CPU, load average "
         f"{os.getloadavg()[0]:.1f} at the end. Run time = process CPU time (2 cores shared by several sessions: "
         f"wall time measures their load; wall time and load per point in pareto.csv). FE rows: {fe_source}. Method: the docstring of `validation/pareto.py`. "
         "Gold star = the model's default; grey line = Pareto front.", "", "![pareto](pareto.png)", ""]
    for title, rows, ylabel in groups:
        L += [f"## {title}", "", f"error = {ylabel}", "",
              "| sweep | resolution | rtol | size | run time (s) | error | other errors | Pareto | default |",
              "|---|---|---|---|---|---|---|---|---|"]
        for r in sorted(rows, key=lambda r: (r["sweep"], r["resolution"], -(r["rtol"] or 0))):
            other = "; ".join(f"{k[6:]} {r[k]:.2e}" for k in ("error_energy", "error_rms", "error_field",
                                                               "error_wavelength")
                              if isinstance(r.get(k), float) and k != "error" and r[k] != r["error"])
            L.append(f"| {r['sweep']} | {r['resolution']:g} | {r['rtol'] if r['rtol'] != '' else '-'} | {r['grid']} | "
                     f"{r['runtime_s']:.2f} | {r['error']:.2e} | {other} | {'yes' if r['pareto'] else ''} | "
                     f"{'**default**' if r['default'] else ''} |")
        L.append("")
    L += ["## The defaults against these curves", ""]
    for title, rows, ylabel in groups:
        d = [r for r in rows if r["default"]]
        fr = pareto_front(rows)
        if not d:
            L.append(f"- {title}: the default is not in this sweep.")
            continue
        d = d[0]
        on_front = any(r is d for r in fr)
        cheaper = [r for r in rows if r["runtime_s"] < d["runtime_s"] and r["error"] <= 2 * d["error"] and r is not d]
        L.append(f"- {title}: default ({d['sweep']}, resolution {d['resolution']:g}, rtol {d['rtol'] or '-'}) error "
                 f"{d['error']:.2e} in {d['runtime_s']:.2f} s; {'on' if on_front else 'NOT on'} the Pareto front"
                 + (f"; within 2x its error and faster: " + ", ".join(f"{r['sweep']} {r['resolution']:g}/"
                                                                      f"{r['rtol'] or '-'} ({r['error']:.1e}, "
                                                                      f"{r['runtime_s']:.2f} s)" for r in cheaper[:4])
                    if cheaper else "") + ".")
    L += defaults_text(red, fe_rows)
    # what the reduced curves say: the error's spread over resolution at fixed rtol vs over rtol at fixed resolution
    if red:
        L += ["", "Reduced model, resolution vs tolerance (relative L2 field error, min-max over the swept values):"]
        for rt in sorted({r["rtol"] for r in red}, reverse=True):
            e = [r["error"] for r in red if r["rtol"] == rt]
            L.append(f"- rtol {rt:g}: {min(e):.2e} - {max(e):.2e} over points_per_wavelength "
                     + ", ".join(sorted({f"{r['resolution']:g}" for r in red if r["rtol"] == rt}, key=float)))
    (out / "pareto.md").write_text("\n".join(L) + "\n")
    print(f"pareto: {len(red)} reduced + {len(fe_rows)} FE points; report {out / 'pareto.md'}")
    for b in bad:
        print("FAILED: " + b)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
