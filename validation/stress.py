"""Numerical stability under stress (issue 6 item 5): exact theory and the reduced model.

Theory: ``wrinkletk.reduced.onset.onset`` (exact finite-strain onset) at mu_ratio 1.5..1e4, K/mu 5..1000,
both energy conventions: finite, positive eps_c and wavelength; eps_c falls as the ratio grows.
Reduced model, small periodic boxes (a few theory wavelengths, few points per wavelength in quick mode):
mu_ratio 1.5..1e4, K/mu 5..1000, noise 1e-4..0.1 h, deep post-buckling (3 and 5 x eps_c), large sequential
stretches, time-step controls (stabiliser 0 / 100, no acceleration, rtol 1e-8 / 0.1, max_steps 5).
For every case the outcome is either a run that stopped for a stated reason (steady / flat, or max_steps
where the case caps it) or a clean InputError/SolverError with a message; never NaN. Asserted per case:
  * every field written to disk is finite (loaded through ``wrinkletk.analysis.load_field``, which rejects
    NaN/inf), energies and descriptors finite;
  * the energy is non-increasing within every load stage (every accepted step, recorded by the progress
    callback; tolerance 1e-12 relative, the stepper's own acceptance test);
  * the expected outcome: flat below the onset, wrinkled (rms > 0.05 h) above it, up to 2 eps_c at a
    wavelength the flat state is linearly unstable to at that eps_p (k = 2 pi / wavelength inside the band
    of the exact neutral curve, the criterion of the FE cases below; deeper, the wavelength is reported,
    not asserted: period doubling and localisation are expected there, paper Fig. 4), converged (steady)
    unless the case caps the steps; a clean InputError where eps_p leaves the allowed range.  (The first
    full run, 2026-12-16, showed why not "theory wavelength within 10 %": the full-mode box is 6 lambda_c
    wide, so a periodic mode has lambda_c x 6/5, 1 or 6/7, steps of 14-20 %, and at 2 eps_c the unstable
    band is wide; mixed patterns there measured 1.17 and 1.11 lambda_c (mu 5, 10) and the sequential
    stretch 0.1 case 0.90 lambda_c, all inside the band.  The wavelength / theory ratio stays in the table.)
FE model (``wrinkletk.fe.model.FEModel``, direct solver): small scenes, a periodic plane-strain strip
(Lx = 2 lambda_c, two elements across y, Hex20 at 6 elements per wavelength, depth 1 lambda_c; 2-4k DOF)
or, for the sequential protocol, the same strip on rollers: mu_ratio 1.5..1e4, K/mu 5..1000, noise
1e-4..0.1 h, deep post-buckling (3 and 5 eps_c), sequential stretch 0.2-0.5, extreme increments
(fe.max_increment 0.01 and 10 x eps_c), no / maximal viscous stabilisation, Newton rtol 1e-12.  Per case:
either a run whose every snapshot is a static equilibrium with finite fields on disk (loaded through
np.load; the strips are too narrow for ``load_field``'s grid checks), finite energies and the expected
state (wrinkled above onset, rms > 0.05 h, in a strip mode k = 2 pi n / Lx that the flat state is
unstable to at that eps_p by the exact neutral curve, up to 2 eps_c: a 2-wavelength strip can and
does pick n = 3, k = 1.5 k_c, far above onset or from large noise; the mode is the profile's dominant
Fourier mode, reported with its share of the power), or a clean InputError/SolverError with its message;
CPU and wall time are recorded.  Quick mode reruns the 3 quick FE cases and shows the others from
``stress_fe.csv`` (cached in validation/.cache/stress/, validation/cache.py, a copy in --out; every FE case
run updates it; ``--fe-all --fe-only`` runs all 19), marked 'cached';
the exit code judges the cases run now (cached failures are shown, not re-judged).
Writes stress.md and stress.csv into --out.

    .venv/bin/python validation/stress.py --out validation/report/stress [--full]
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
from wrinkletk.analysis import load_field
from wrinkletk.errors import InputError, SolverError
from wrinkletk.reduced import onset as onset_link
from wrinkletk.reduced.model import ReducedModel
from wrinkletk.results import write_result
from wrinkletk.scene import Scene

import cache


def theory_rows(full: bool):
    rows, bad = [], []
    mus = (1.5, 2, 5, 10, 30, 100, 300, 1000, 3000, 1e4) if full else (1.5, 5, 10, 100, 1000, 1e4)
    Ks = (5, 10, 20, 100, 1000) if full else (5, 20, 1000)
    for ep in ("expanded", "reference"):
        for K in Ks:
            prev = None
            for mu in mus:
                t = time.perf_counter()
                try:
                    e, k, src = onset_link.onset(mu, K, math.inf, ep)
                    lam = 2 * math.pi / k
                    ok = math.isfinite(e) and math.isfinite(lam) and 0 < e < 1 and lam > 0
                    note = "" if ok else "non-finite or out of range"
                    if ok and prev is not None and not e < prev:
                        ok, note = False, f"eps_c not decreasing with mu_ratio ({e:.4g} >= {prev:.4g})"
                    prev = e
                    out = "finite" if ok else "FAIL"
                except (InputError, SolverError) as exc:
                    e = lam = math.nan
                    ok, out, note = False, "error", str(exc)
                rows.append(dict(kind="theory", case=f"onset {ep} K/mu={K:g} mu={mu:g}", energy_per=ep, K_over_mu=K,
                                 mu_ratio=mu, eps_c=e, wavelength=lam, outcome=out, ok=ok, note=note,
                                 seconds=round(time.perf_counter() - t, 2)))
                if not ok:
                    bad.append(rows[-1]["case"] + ": " + note)
    return rows, bad


class Recorder:
    """Progress callback: every accepted step's energy, per stage."""

    def __init__(self):
        self.stages: dict[str, list[float]] = {}

    def __call__(self, label, info, E, res):
        self.stages.setdefault(label, []).append(float(E))

    def worst_rise(self) -> float:
        worst = 0.0
        for E in self.stages.values():
            E = np.asarray(E)
            if len(E) > 1:
                rise = (E[1:] - E[:-1]) / np.maximum(np.abs(E[:-1]), 1e-300)
                worst = max(worst, float(np.max(rise)))
        return worst


def reduced_case(name, mu, factor, *, K=20.0, ep="expanded", noise=0.01, n_lambda=4, ppw=8.0, extra=(),
                 expect="wrinkled", steps_capped=False):
    return dict(name=name, mu=mu, factor=factor, K=K, ep=ep, noise=noise, n_lambda=n_lambda, ppw=ppw,
                extra=list(extra), expect=expect, steps_capped=steps_capped)


def reduced_cases(full: bool):
    ppw = 12.0 if full else 8.0
    nl = 6 if full else 4
    C = []
    for mu in ((1.5, 2, 5, 10, 30, 100, 300, 1000, 3000, 1e4) if full else (1.5, 5, 10, 100, 1000, 1e4)):
        C.append(reduced_case(f"mu_ratio {mu:g}", mu, 1.3, ppw=ppw, n_lambda=nl))
    C.append(reduced_case("mu_ratio 1.5 reference", 1.5, 1.3, ep="reference", ppw=ppw, n_lambda=nl))
    C.append(reduced_case("mu_ratio 1e4 reference", 1e4, 1.3, ep="reference", ppw=ppw, n_lambda=nl))
    for K in ((5, 10, 100, 1000) if full else (5, 1000)):
        for mu in ((10, 1000) if full else (10,)):
            C.append(reduced_case(f"K/mu {K:g} mu {mu:g}", mu, 1.3, K=K, ppw=ppw, n_lambda=nl))
    for a in ((1e-4, 1e-3, 0.1) if full else (1e-4, 0.1)):
        C.append(reduced_case(f"noise {a:g} h above onset", 10, 1.3, noise=a, ppw=ppw, n_lambda=nl))
    C.append(reduced_case("noise 0.1 h below onset", 10, 0.9, noise=0.1, ppw=ppw, n_lambda=nl, expect="flat"))
    C.append(reduced_case("below onset mu 1000", 1000, 0.9, ppw=ppw, n_lambda=nl, expect="flat"))
    for f in ((2, 3, 4, 5) if full else (3, 5)):
        for mu in ((5, 10, 100, 1000) if full else (10, 1000)):
            C.append(reduced_case(f"deep post-buckling {f} eps_c mu {mu:g}", mu, f, ppw=ppw, n_lambda=nl))
    for sy in ((0.1, 0.2, 0.5, 1.0) if full else (0.2, 0.5)):
        C.append(reduced_case(f"sequential stretch_y {sy:g}", 10, 2.0, ppw=ppw, n_lambda=nl,
                              extra=["loading.protocol='sequential'", f"loading.stretch_y={sy}"]))
    C.append(reduced_case("stabilizer 0", 10, 1.5, ppw=ppw, n_lambda=nl, extra=["reduced.stabilizer=0.0"]))
    C.append(reduced_case("stabilizer 100", 10, 1.5, ppw=ppw, n_lambda=nl, extra=["reduced.stabilizer=100.0"]))
    C.append(reduced_case("no acceleration", 10, 1.5, ppw=ppw, n_lambda=nl, extra=["reduced.accelerate=false"]))
    C.append(reduced_case("rtol 1e-8", 10, 1.5, ppw=ppw, n_lambda=nl, extra=["reduced.rtol=1e-8"]))
    C.append(reduced_case("rtol 0.1", 10, 1.5, ppw=ppw, n_lambda=nl, extra=["reduced.rtol=0.1"], expect="any"))
    C.append(reduced_case("max_steps 5", 10, 1.5, ppw=ppw, n_lambda=nl, extra=["reduced.max_steps=5"],
                          expect="any", steps_capped=True))
    C.append(reduced_case("ppw 4 (coarse)", 10, 1.5, ppw=4.0, n_lambda=nl))
    C.append(reduced_case("3 eps_c mu 1.5 reference (eps_p > 1)", 1.5, 3, ep="reference", ppw=ppw, n_lambda=nl,
                          expect="error"))
    if full:
        C.append(reduced_case("ppw 32 (fine)", 10, 1.5, ppw=32.0, n_lambda=nl))
    return C


def neutral_eps(wavelength, mu, K, energy_per) -> float:
    """eps_p at which the flat half-space bilayer becomes unstable to wrinkles of this wavelength (the
    exact neutral curve); a wavelength is one the flat state is unstable to at eps_p iff this < eps_p.
    NaN without a finite positive wavelength."""
    if not (isinstance(wavelength, (int, float)) and math.isfinite(wavelength) and wavelength > 0):
        return math.nan
    return theory.neutral_curve(2 * math.pi / wavelength, mu, K, math.inf, energy_per)


def run_reduced(c, tmp: Path):
    t0, c0 = time.perf_counter(), time.process_time()
    eps_c, k_c, _ = onset_link.onset(c["mu"], c["K"], math.inf, c["ep"])
    lam = 2 * math.pi / k_c
    L = c["n_lambda"] * lam
    eps = c["factor"] * eps_c
    row = dict(kind="reduced", case=c["name"], energy_per=c["ep"], K_over_mu=c["K"], mu_ratio=c["mu"],
               eps_c=eps_c, wavelength=lam, eps_p=eps, noise=c["noise"], box=f"{c['n_lambda']}x{c['n_lambda']} lambda",
               ppw=c["ppw"], extra=" ".join(c["extra"]))
    notes, ok = [], True
    rec = Recorder()
    try:
        sc = Scene.default().with_overrides([
            f"material.mu_ratio={c['mu']}", f"material.K_over_mu={c['K']}", f"material.energy_per='{c['ep']}'",
            f"geometry.Lx={L}", f"geometry.Ly={L}", f"loading.eps_p=[{eps}]", f"imperfection.amplitude={c['noise']}",
            f"reduced.points_per_wavelength={c['ppw']}", "output.plots=false", *c["extra"]])
        res = ReducedModel(sc, progress=rec).run()
        write_result(res, tmp / "run", fields=True, plots=False)
    except (InputError, SolverError) as exc:
        row.update(outcome=f"clean {type(exc).__name__}", message=str(exc).splitlines()[0][:200],
                   ok=c["expect"] in ("error", "any"),
                   seconds=round(time.perf_counter() - t0, 1), cpu_s=round(time.process_time() - c0, 1))
        if not row["ok"]:
            row["note"] = f"expected {c['expect']}, got {type(exc).__name__}"
        else:
            row["note"] = ""
        return row
    if c["expect"] == "error":
        notes.append("expected a clean error, the run went through")
        ok = False
    s = res.summary()["snapshots"]
    fin = s[-1]
    # finiteness: fields on disk, energies, descriptors
    for sn in s:
        try:
            f = load_field(sn["field"])
            if not np.all(np.isfinite(f.w)):
                raise InputError("non-finite w")
        except InputError as exc:
            ok = False
            notes.append(f"field {Path(sn['field']).name}: {exc}")
        if not math.isfinite(sn["energy"]):
            ok = False
            notes.append(f"energy {sn['energy']}")
        for key in ("amplitude_rms", "amplitude_ptp"):
            if not (isinstance(sn[key], (int, float)) and math.isfinite(sn[key])):
                ok = False
                notes.append(f"{key} {sn[key]}")
    rise = rec.worst_rise()
    if rise > 1e-12:
        ok = False
        notes.append(f"energy rose by {rise:.2e} (relative) within a stage")
    stops = [sn.get("stop") for sn in s]
    converged = all(x in ("steady", "flat") for x in stops)
    if not converged and not c["steps_capped"]:
        ok = False
        notes.append(f"not converged: stop {stops}")
    if c["steps_capped"] and stops[-1] != "max_steps":
        ok = False
        notes.append(f"max_steps cap not reported (stop {stops[-1]})")
    pat, rms, wl = fin["pattern"], fin["amplitude_rms"], fin["wavelength"]
    if c["expect"] == "flat" and not (fin.get("stop") == "flat" or rms < 1e-3):
        ok = False
        notes.append(f"expected flat, rms {rms:.3g}")
    if c["expect"] == "wrinkled":
        if not rms > 0.05:
            ok = False
            notes.append(f"expected wrinkles, rms {rms:.3g}")
        elif c["factor"] <= 2.0:
            e_n = neutral_eps(wl, c["mu"], c["K"], c["ep"])
            if not e_n < eps:  # NaN (no wavelength) fails too
                ok = False
                notes.append(f"wavelength {wl} ({wl / lam:.3g} x theory) is not in the unstable band at "
                             f"{c['factor']:g} eps_c (neutral eps_p {e_n:.4g})" if isinstance(wl, float)
                             else f"no wavelength ({wl})")
    outcome = ("converged" if converged else f"stopped ({stops[-1]})") + (f", {pat}" if pat else "")
    row.update(outcome=outcome, message="", stop="/".join(map(str, stops)),
               steps=sum(int(sn.get("steps", 0)) for sn in s), energy=fin["energy"], amplitude_rms=rms,
               wavelength_run=wl, energy_max_rise=rise, ok=ok, note="; ".join(notes),
               seconds=round(time.perf_counter() - t0, 1), cpu_s=round(time.process_time() - c0, 1))
    return row

def fe_case(name, mu, factor, *, K=20.0, noise=0.01, extra=(), expect="wrinkled", boundary="periodic", quick=False):
    return dict(name=name, mu=mu, factor=factor, K=K, noise=noise, extra=list(extra), expect=expect,
                boundary=boundary, quick=quick)


def fe_cases(full: bool):
    C = [
        fe_case("FE mu_ratio 1.5", 1.5, 1.3),
        fe_case("FE mu_ratio 100", 100, 1.3),
        fe_case("FE mu_ratio 1000", 1000, 1.3),
        fe_case("FE mu_ratio 1e4", 1e4, 1.3),
        fe_case("FE K/mu 5", 10, 1.3, K=5.0),
        fe_case("FE K/mu 1000", 10, 1.3, K=1000.0),
        fe_case("FE noise 1e-4 h", 10, 1.3, noise=1e-4),
        fe_case("FE noise 0.1 h", 10, 1.3, noise=0.1, quick=True),
        fe_case("FE below onset (0.9 eps_c)", 10, 0.9, expect="flat"),
        fe_case("FE deep post-buckling 3 eps_c", 10, 3.0),
        fe_case("FE deep post-buckling 5 eps_c", 10, 5.0),
        fe_case("FE sequential stretch_y 0.2", 10, 1.5, boundary="rollers",
                extra=["loading.protocol='sequential'", "loading.stretch_y=0.2"]),
        fe_case("FE sequential stretch_y 0.5", 10, 1.5, boundary="rollers",
                extra=["loading.protocol='sequential'", "loading.stretch_y=0.5"]),
        fe_case("FE max_increment 0.01 eps_c", 10, 1.3, extra=["fe.max_increment=0.01"]),
        # one increment to 1.3 eps_c: the test is the step control (a static equilibrium, finite); the state is
        # path dependent (it can land on the amplified-imperfection branch of a marginal mode), so the mode is
        # reported with its linear stability, not asserted
        fe_case("FE max_increment 10 eps_c", 10, 1.3, extra=["fe.max_increment=10.0"], expect="static", quick=True),
        fe_case("FE no stabilisation", 10, 1.3, extra=["fe.stabilize=0.0"], expect="any"),
        fe_case("FE stabilisation 0.1", 10, 1.3, extra=["fe.stabilize=0.1"]),
        fe_case("FE rtol 1e-12", 10, 1.3, extra=["fe.rtol=1e-12"], expect="any"),
        fe_case("FE 3 eps_c mu 1.5 reference (eps_p > 1)", 1.5, 3.0,
                extra=["material.energy_per='reference'"], expect="error", quick=True),
    ]
    return C if full else [c for c in C if c["quick"]]


def run_fe(c, tmp: Path):
    """One FE stress case on a small strip; the row of the table."""
    from wrinkletk.fe.model import FEModel

    t0, c0 = time.perf_counter(), time.process_time()
    ep = "reference" if any("reference" in e for e in c["extra"]) else "expanded"
    base = Scene.default().with_overrides([f"material.mu_ratio={c['mu']}", f"material.K_over_mu={c['K']}",
                                           f"material.energy_per='{ep}'"])
    lam0 = theory.onset_for_scene(base).wavelength
    base = base.with_overrides([f"geometry.depth={lam0}"])
    on = theory.onset_for_scene(base)
    eps = c["factor"] * on.eps_c
    row = dict(kind="fe", case=c["name"], energy_per=ep, K_over_mu=c["K"], mu_ratio=c["mu"], eps_c=on.eps_c,
               wavelength=on.wavelength, eps_p=eps, noise=c["noise"], box=f"2 x {2 / 6:.3g} lambda strip, {c['boundary']}",
               ppw=6.0, extra=" ".join(c["extra"]))
    notes, ok = [], True
    try:
        sc = base.with_overrides([
            f"geometry.Lx={2 * on.wavelength}", f"geometry.Ly={2 * on.wavelength / 6}", "fe.element='hex20'",
            "fe.elements_per_wavelength=6", f"fe.boundary='{c['boundary']}'", "fe.grading=1.5", "fe.max_aspect=3.0",
            "fe.solver='direct'", f"loading.eps_p=[{eps}]", f"imperfection.amplitude={c['noise']}",
            "output.plots=false", *[e for e in c["extra"] if "energy_per" not in e]])
        s = FEModel(sc, progress=lambda m: None).run(tmp)
    except (InputError, SolverError) as exc:
        ok = c["expect"] in ("error", "any")
        row.update(outcome=f"clean {type(exc).__name__}", message=str(exc).splitlines()[0][:200], ok=ok,
                   note="" if ok else f"expected {c['expect']}, got {type(exc).__name__}",
                   seconds=round(time.perf_counter() - t0, 1), cpu_s=round(time.process_time() - c0, 1),
                   load=round(os.getloadavg()[0], 1))
        return row
    if c["expect"] == "error":
        ok = False
        notes.append("expected a clean error, the run went through")
    snaps = s["snapshots"]
    prof = None
    for sn in snaps:
        with np.load(tmp / sn["field"]) as z:  # a strip has too few y points for load_field's grid checks
            if not all(np.all(np.isfinite(z[k])) for k in ("x", "y", "w")):
                ok = False
                notes.append(f"field {sn['field']}: non-finite values")
            prof = np.asarray(z["w"]).mean(axis=0)  # the strip's profile w(x) (last snapshot kept)
        if not math.isfinite(sn["energy"]):
            ok = False
            notes.append(f"energy {sn['energy']}")
        if not sn.get("static", True):
            ok = False
            notes.append(f"snapshot at eps_p {sn['eps_p']:.4g} not a static equilibrium")
    fin = snaps[-1]
    rms, wl = fin["amplitude_rms"], fin["wavelength"]
    if not math.isfinite(rms):
        ok = False
        notes.append(f"rms {rms}")
    if c["expect"] == "flat" and not rms < 0.05:
        ok = False
        notes.append(f"expected (nearly) flat, rms {rms:.3g}")
    mode = ""
    if c["expect"] in ("wrinkled", "static"):
        if c["expect"] == "wrinkled" and not rms > 0.05:
            ok = False
            notes.append(f"expected wrinkles, rms {rms:.3g}")
        else:
            if not isinstance(wl, float) or not math.isfinite(wl):
                # the field analysis finds no wavelength (e.g. one wave over the strip, or a profile with
                # a strong harmonic); the dominant Fourier mode of the profile below is the check
                notes.append(f"field analysis: no wavelength ({wl}); dominant mode used")
            # the strip quantises k = 2 pi n / Lx; the run's dominant mode (largest Fourier amplitude of the
            # profile w(x); the spectral wavelength is a power-weighted mean |k| that harmonics of a
            # non-sinusoidal post-buckled profile pull up) must be one the flat state is unstable to at this
            # eps_p (exact neutral curve at the same depth), else it is not a wrinkle of this problem
            P = np.abs(np.fft.rfft(prof - prof.mean()))
            n = int(np.argmax(P[1:]) + 1)
            share = float(P[n] ** 2 / np.sum(P[1:] ** 2))
            k = 2 * math.pi * n / sc.geometry.Lx
            e_n = theory.neutral_curve(k, c["mu"], c["K"], sc.geometry.depth, ep)
            mode = (f"n = {n} (k/k_c {k * on.wavelength / (2 * math.pi):.2f}, neutral {e_n / on.eps_c:.3f} eps_c, "
                    f"{100 * share:.0f} % of the power)")
            if c["factor"] <= 2.0 and not e_n < eps:
                if c["expect"] == "static":
                    notes.append(f"reported, not asserted: dominant mode {mode}, linearly stable at "
                                 f"{c['factor']:g} eps_c (a path-dependent static state; amplification of that "
                                 f"mode's imperfection ~ 1/(1 - eps/eps_n) = {1 / (1 - eps / e_n):.0f})")
                else:
                    ok = False
                    notes.append(f"dominant mode {mode} is stable at {c['factor']:g} eps_c")
    row["mode"] = mode
    n_static = sum(bool(sn.get("static", True)) for sn in snaps)
    row.update(outcome=(f"converged ({n_static} static snapshots)" if n_static == len(snaps) else
                        f"NOT converged ({n_static}/{len(snaps)} static snapshots)")
                    # the 2D pattern label means little on a strip 1/3 wavelength wide (it said "flat" for
                    # 0.39 h rms): the state from the rms amplitude, the label in brackets
                    + f", {'wrinkled' if rms > 0.05 else 'flat'} (label {fin['pattern']})",
               message="", stop="static" if n_static == len(snaps) else "not static",
               steps=f"{s['increments']} inc / {s['newton_iterations']} Newton", energy=fin["energy"],
               amplitude_rms=rms, wavelength_run=wl, energy_max_rise=math.nan, ok=ok, note="; ".join(notes),
               seconds=round(time.perf_counter() - t0, 1), cpu_s=round(time.process_time() - c0, 1),
               load=round(os.getloadavg()[0], 1))
    return row


KEYS = ["kind", "case", "energy_per", "K_over_mu", "mu_ratio", "eps_c", "wavelength", "eps_p", "noise", "box", "ppw",
        "extra", "outcome", "message", "stop", "steps", "energy", "amplitude_rms", "wavelength_run", "mode",
        "energy_max_rise", "ok", "note", "seconds", "cpu_s", "load", "source"]
NUMERIC = ("K_over_mu", "mu_ratio", "eps_c", "wavelength", "eps_p", "noise", "ppw", "energy", "amplitude_rms",
           "wavelength_run", "energy_max_rise", "seconds", "cpu_s", "load")


def write_csv(path: Path, rows) -> None:
    from wrinkletk.results import atomic_write
    import io

    buf = io.StringIO()
    wr = csv.DictWriter(buf, fieldnames=KEYS, extrasaction="ignore")
    wr.writeheader()
    for r in rows:
        wr.writerow({k: r.get(k, "") for k in KEYS})
    atomic_write(Path(path), lambda fh: fh.write(buf.getvalue().encode()))


def read_fe_cache(path: Path) -> list[dict]:
    """FE rows of an earlier ``--fe-all`` run (stress_fe.csv), typed back; [] if there is none."""
    if not Path(path).is_file():
        return []
    rows = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            for k in NUMERIC:
                if r.get(k) not in (None, ""):
                    try:
                        r[k] = float(r[k])
                    except ValueError:
                        pass
            r["ok"] = r.get("ok") == "True"
            rows.append(r)
    return rows


def merge_rows(old, new):
    names = {r["case"] for r in new}
    return [r for r in old if r["case"] not in names] + list(new)


def fmt(v):
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="validation/report/stress")
    ap.add_argument("--full", action="store_true", help="wider ranges, larger boxes, finer grids")
    ap.add_argument("--only", help="substring of the case names to run (debugging)")
    ap.add_argument("--no-fe", action="store_true", help="skip the FE cases")
    ap.add_argument("--fe-all", action="store_true",
                    help="run every FE case (also in quick mode) and cache the rows in stress_fe.csv")
    ap.add_argument("--fe-only", action="store_true", help="FE cases only (with --fe-all: fill stress_fe.csv)")
    ap.add_argument("--skip-quick", action="store_true", help="with --fe-all: skip the cases the quick suite runs")
    ap.add_argument("--missing-first", action="store_true",
                    help="with --fe-all: run the cases without a row in stress_fe.csv first")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()
    trows, tbad = ([], []) if a.fe_only else theory_rows(a.full)
    print(f"theory: {sum(r['ok'] for r in trows)}/{len(trows)} finite and monotone", file=sys.stderr)
    rrows = []
    for c in ([] if a.fe_only else reduced_cases(a.full)):
        if a.only and a.only not in c["name"]:
            continue
        with tempfile.TemporaryDirectory() as d:
            r = run_reduced(c, Path(d))
        rrows.append(r)
        print(f"  {r['case']}: {'ok' if r['ok'] else 'FAIL'} {r['outcome']} {r.get('message', '')} {r.get('note', '')} "
              f"({r['seconds']} s)", file=sys.stderr, flush=True)
    frows = []
    fe_csv = cache.seed(cache.folder("stress", "stress_fe.csv"),  # FE rows by case; a copy goes to out
                        Path(__file__).resolve().parent / "report" / "stress" / "stress_fe.csv")
    fe_csv.parent.mkdir(parents=True, exist_ok=True)
    fe_list = [] if a.no_fe else fe_cases(a.full or a.fe_all)
    if a.missing_first:
        cached = {r["case"] for r in read_fe_cache(fe_csv)}
        fe_list.sort(key=lambda c: c["name"] in cached)
    for c in fe_list:
        if (a.only and a.only not in c["name"]) or (a.skip_quick and c["quick"]):
            continue
        with tempfile.TemporaryDirectory() as d:
            r = run_fe(c, Path(d))
        r["source"] = "this run"
        frows.append(r)
        print(f"  {r['case']}: {'ok' if r['ok'] else 'FAIL'} {r['outcome']} {r.get('message', '')} {r.get('note', '')} "
              f"(CPU {r['cpu_s']} s, wall {r['seconds']} s, load {r['load']})", file=sys.stderr, flush=True)
        # keep every finished case in the cache (a killed run loses at most the case in progress)
        write_csv(fe_csv, merge_rows(read_fe_cache(fe_csv), frows))
    if not a.no_fe and not a.fe_all and not a.full:  # quick: the other FE cases from the cache, said so
        have = {r["case"] for r in frows}
        frows += [dict(r, source=f"cached ({fe_csv.name})") for r in read_fe_cache(fe_csv) if r["case"] not in have]
        order = [c["name"] for c in fe_cases(True)]
        frows.sort(key=lambda r: order.index(r["case"]) if r["case"] in order else len(order))
    if fe_csv.is_file():
        shutil.copyfile(fe_csv, out / "stress_fe.csv")
    have = {r["case"] for r in frows}
    fe_missing = [] if a.no_fe or a.only else [c["name"] for c in fe_cases(True) if c["name"] not in have]
    if a.fe_only:
        bad = [f"{r['case']}: {r.get('note', '')}" for r in frows if not r["ok"]]
        print(f"stress: FE {sum(r['ok'] for r in frows)}/{len(frows)} pass (rows in {fe_csv})")
        for b in bad:
            print("FAILED: " + b)
        return 1 if bad else 0
    write_csv(out / "stress.csv", trows + rrows + frows)
    n_ok = sum(r["ok"] for r in rrows)
    L = ["# Numerical stability under stress (issue 6 item 5)", "",
         f"Mode: {'full' if a.full else 'quick'}; {time.perf_counter() - t_all:.0f} s wall, {time.process_time():.0f} s "
         f"process CPU, load average {os.getloadavg()[0]:.1f} at the end. Written by `validation/stress.py`; "
         "all rows in `stress.csv`.", "",
         "## Exact onset theory", "",
         f"{sum(r['ok'] for r in trows)}/{len(trows)} (convention, K/mu, mu_ratio) points give a finite eps_c in (0, 1) "
         "and a finite wavelength, with eps_c strictly decreasing in mu_ratio at fixed K/mu.", ""]
    L += ["| energy_per | K/mu | " + " | ".join(f"mu {m:g}" for m in sorted({r['mu_ratio'] for r in trows})) + " |",
          "|---|---|" + "---|" * len({r['mu_ratio'] for r in trows})]
    for ep in ("expanded", "reference"):
        for K in sorted({r["K_over_mu"] for r in trows}):
            cells = [f"{r['eps_c']:.4g} / {r['wavelength']:.3g}" + ("" if r["ok"] else " FAIL")
                     for r in trows if r["energy_per"] == ep and r["K_over_mu"] == K]
            L.append(f"| {ep} | {K:g} | " + " | ".join(cells) + " |")
    L += ["", "(cells: eps_c / wavelength in h)", "", "## Reduced model", "",
          f"**{n_ok}/{len(rrows)} cases pass.** Each: box of a few theory wavelengths, eps_p = factor x eps_c; "
          "pass = every field file finite, energies finite and non-increasing within every stage, and the expected "
          "outcome (wrinkled above onset, at a wavelength inside the exact neutral curve's unstable band up to 2 eps_c; "
          "deeper the wavelength "
          "is reported, not asserted, as period doubling / localisation is expected there; flat below; converged "
          "unless capped; or a clean error). Pattern labels are not asserted: a 4 x 4 wavelength box is too small "
          "to classify (mostly 'mixed').", "",
          "| case | mu | K/mu | eps_p/eps_c | noise (h) | grid | outcome | steps | rms (h) | wavelength / theory "
          "| max dE/E rise | CPU s | status |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rrows:
        wl = r.get("wavelength_run")
        ratio = f"{wl / r['wavelength']:.3f}" if isinstance(wl, float) and math.isfinite(wl) else "-"
        st = "pass" if r["ok"] else "FAIL: " + r.get("note", "")
        L.append(f"| {r['case']} | {r['mu_ratio']:g} | {r['K_over_mu']:g} | {r['eps_p'] / r['eps_c']:.2f} | "
                 f"{r['noise']:g} | {r['box']}, {r['ppw']:g} ppw | {r['outcome']}"
                 + (f": {r['message']}" if r.get("message") else "")
                 + f" | {r.get('steps', '-')} | {fmt(r.get('amplitude_rms', '-'))} | {ratio} | "
                 f"{fmt(r.get('energy_max_rise', '-'))} | {fmt(r.get('cpu_s', '-'))} | {st} |")
    deep = [r for r in rrows if "deep" in r["case"] and isinstance(r.get("amplitude_rms"), float)]
    if deep:
        big = max(deep, key=lambda r: r["amplitude_rms"])
        slope = 2 * math.pi * math.sqrt(2) * big["amplitude_rms"] / big["wavelength"]
        L += ["", f"Caveat: finite and converged is not the same as physical. Deep in post-buckling the reduced "
              f"(von Karman) model reaches rms {big['amplitude_rms']:.3g} h ({big['case']}), a slope of order "
              f"{slope:.2g}, far beyond the small-slope assumption; its deep post-buckling amplitudes and "
              "wavelengths need the FE model (issue 6 item 3) before they are trusted."]
    nf_ok = sum(r["ok"] for r in frows)
    L += ["", "## FE model", "",
          f"**{nf_ok}/{len(frows)} cases pass** ({sum(1 for r in frows if not r['ok'] and r.get('source', 'this run') != 'this run')} "
          "failing rows are cached from the last `--fe-all` run: shown here, not re-judged by this run's exit code, "
          "which covers the cases run now). Each: a periodic strip 2 lambda_c long (two Hex20 "
          "elements across y, 6 elements per wavelength, depth 1 lambda_c, direct solver; rollers for the sequential "
          "protocol), eps_p = factor x eps_c (exact, this depth), from the seeded top-surface noise. Pass = every "
          "snapshot a static equilibrium with finite fields on disk and finite energy, wrinkled above onset (rms > "
          "0.05 h) in a mode of the strip (k = 2 pi n / Lx) that the flat state is unstable to at that eps_p (exact "
          "neutral curve at the same depth; up to 2 eps_c), so a wavelength away from lambda_c is reported, not "
          "failed, when the strip picked another unstable mode (nearly flat, rms < 0.05 h, below; the "
          "permanent imperfection keeps a small deflection there), or a clean InputError/SolverError with its "
          "message where the case allows it ('any': either outcome is acceptable, the point is no NaN and no "
          "silent garbage; 'static': a static equilibrium with finite fields, the mode reported, not asserted).", "",
          "", "CPU = process CPU time of the case (s); wall time and the 1-min load average at its end in "
          "`stress.csv` (2 cores shared by several sessions). Source: 'this run', or 'cached' = a row of an "
          "earlier `validation/stress.py --fe-all --fe-only` run (stress_fe.csv; the quick suite reruns only the "
          "3 quick FE cases).", "",
          "| case | mu | K/mu | eps_p/eps_c | noise (h) | scene | outcome | increments / Newton | rms (h) | "
          "wavelength / theory | strip mode | CPU s | source | status |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in frows:
        wl = r.get("wavelength_run")
        ratio = f"{wl / r['wavelength']:.3f}" if isinstance(wl, float) and math.isfinite(wl) else "-"
        st = "pass" if r["ok"] else "FAIL: " + r.get("note", "")
        L.append(f"| {r['case']} | {r['mu_ratio']:g} | {r['K_over_mu']:g} | {r['eps_p'] / r['eps_c']:.2f} | "
                 f"{r['noise']:g} | {r['box']}{', ' + r['extra'] if r['extra'] else ''} | {r['outcome']}"
                 + (f": {r['message']}" if r.get("message") else "")
                 + f" | {r.get('steps', '-')} | {fmt(r.get('amplitude_rms', '-'))} | {ratio} | {r.get('mode', '')} | "
                 f"{fmt(r.get('cpu_s', '-'))} | {r.get('source', '')} | {st} |")
    if fe_missing:
        L += ["", f"Not run (no row in {fe_csv.name} yet; `validation/stress.py --fe-all --fe-only` fills it): "
              + ", ".join(fe_missing) + "."]
    (out / "stress.md").write_text("\n".join(L) + "\n")
    # the exit code judges what this run ran; cached FE rows are shown (with their status), not re-judged
    bad = tbad + [f"{r['case']}: {r.get('note', '')}" for r in rrows + frows
                  if not r["ok"] and r.get("source", "this run") == "this run"]
    print(f"stress: theory {sum(r['ok'] for r in trows)}/{len(trows)}, reduced {n_ok}/{len(rrows)}, "
          f"FE {nf_ok}/{len(frows)} pass; "
          f"report {out / 'stress.md'}")
    for b in bad:
        print("FAILED: " + b)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
