"""The paper, side by side (issue 6 item 2): paper's results, exact onset, reduced model outcomes.

Gathers the paper's scenes and results (PHYSICS.md Sec. 2), the exact onset in both energy conventions
(``wrinkletk.reduced.onset.onset``; the paper states no onset value, so the conventions are judged by
whether the paper's wrinkled states lie above the onset), and the reduced model's outcomes from the
full-size runs in validation/report-full/reduced/**/summary.json (``wrinkletk validate --full``; a
missing run is said so, never filled in). FE column: the paper's states at the size this machine
allows (12 M DOF in the paper; here Hex20 boxes of 7-10k DOF with the direct solver), the periodic
boxes of ``validation/cross_models.py`` (same code; depth 0.75 wavelength, roller bottom, 1 % h
noise): 2 cells = 1.15 x 2 theory wavelengths (the smallest that holds a hexagonal lattice), for
Fig. 5 transposed (2 x 1.15 wavelengths, triad k1 along x, so that x-stripes fit at k_c). Fig. 3b and 3c from
the cross-model runs (cross_models' cache fe_mu100 and fe_mu10, their 1.05 eps_c snapshots: 0.01736 and
0.0805, the paper's 0.0173 and 0.08 within 0.6 %); the runs of ``FE_BOXES`` (``--fe-run`` runs the
missing ones, cached in validation/.cache/paper/{name}/ (validation/cache.py), reused when the scene matches
to a relative 1e-6): Fig. 4a/4b (mu 5, 0.13 and
0.17, 5 Hex20 per wavelength), Fig. 5 (mu 10
assumed, 0.08, transposed 2-cell box: one-step monotonic vs sequential with a y-stretch of 0.008 held during
the expansion and then released, as ``validation/reduced_paper.py``).  Fig. 3a (mu 1000, 0.004):
the cross-model box (cross_models' fe_mu1000, 5 Hex20 per wavelength, +10 % stiff in eps_c),
flagged; the accurate box (9 per wavelength, the coarsest with a strip onset error <= 2 %:
``cross_models.fe_mesh_onset``, {out}/fe_mesh_onset.csv) was measured not to fit in ~15 min CPU
(``FE_BOXES_TOO_SLOW``, its measured cost in the verdict).  Per FE row: eps_p over the exact
onset at the box's depth and over the strip onset of the box's own mesh; the cell from the triad
balance (``wrinkletk.analysis.triad_cell``).  The FE onset (``wrinkletk.fe.onset.fe_onset``, periodic
plane-strain strips, Hex20, 10 elements per wavelength, depth 3 wavelengths; cached in
validation/.cache/paper/fe_onset.csv, written to {out}/fe_onset.csv) next to the exact one.  Writes paper_table.md and paper_table.csv into --out.

Acceptance (exit 1 on failure): the exact onset is finite for every row, the convention verdict is
computed from it (the paper's Fig. 4a and Fig. 5 hexagons at eps_p 0.13 / 0.08 must lie above eps_c in
the convention we call reproducing), every reduced summary that exists parses. Mismatches with the paper
are reported, not failed: they are findings.

    .venv/bin/python validation/paper_table.py [--fe-run] --out validation/report/paper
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

from wrinkletk.analysis import triad_cell
from wrinkletk.reduced import onset as onset_link

import cache

HERE = Path(__file__).resolve().parent
FULL = HERE / "report-full" / "reduced"
CROSS = HERE / "report" / "cross"  # cross_models' report: its fe_mesh_onset.csv
BOX_CACHE = cache.folder("paper")  # FE_BOXES runs and fe_onset.csv (validation/cache.py)
FE_ONSET_MU = (5.0, 10.0, 100.0, 1000.0)

# FE source per row: (cache folder: "cross:" in cross_models.FE_CACHE, "out:" a FE_BOXES name in BOX_CACHE;
# snapshot: the eps_p it is taken nearest to, or its index)
FE_ROWS = {# mu 1000: the cross box at 5 Hex20 per wavelength (+10 % stiff); the accurate mesh did not fit (FE_NOTE)
           "Fig. 3a": ("cross:fe_mu1000", 0.004),
           # cross-model mu 100 box: its 1.05 eps_c snapshot (0.017359) is the paper's 0.0173 within 0.3 %
           "Fig. 3b": ("cross:fe_mu100", 0.0173),
           "Fig. 3c": ("cross:fe_mu10", 0.08), "Fig. 4a": ("out:fe_fig4", 0.13), "Fig. 4b": ("out:fe_fig4", 0.17),
           "Fig. 5 two-step": ("out:fe_fig5_sequential", -1), "Fig. 5 one-step": ("out:fe_fig5_one_step", -1),
           "_fig5_s004": ("out:fe_fig5_sequential_s004", -1)}  # not a table row: a line under the mismatches

# scene, mu, size, paper's eps_p, paper's result, reduced summary (relative to FULL), snapshot index
ROWS = [
    dict(scene="Fig. 3a", mu=1000, size="800 x 800", eps=0.004,
         paper="random labyrinth-like, no clear hexagons or squares first",
         run="reduced_paper/fig3_mu1000", snap=-1),
    dict(scene="Fig. 3b", mu=100, size="800 x 800", eps=None, paper="mixed hexagons and squares, labyrinths starting "
         "(short range near onset)", run="reduced_paper/fig3_mu100", snap=-1),
    dict(scene="Fig. 3c", mu=10, size="800 x 800", eps=None, paper="hexagon dominated, with 5-7 defects",
         run="reduced_paper/fig3_mu10", snap=-1),
    dict(scene="Fig. 4a", mu=5, size="240 x 240", eps=0.13, paper="hexagons", run="reduced_paper/fig4", snap=0.13),
    dict(scene="Fig. 4b", mu=5, size="240 x 240", eps=0.17, paper="segmented labyrinth; localisation starts at "
         "heptagons", run="reduced_paper/fig4", snap=0.17),
    dict(scene="Fig. 5 two-step", mu=None, size="not stated", eps=0.08, paper="sequential: one 5-7 pair",
         run="reduced_paper/fig5_sequential", snap=-1),
    dict(scene="Fig. 5 one-step", mu=None, size="not stated", eps=0.08, paper="one-step: 42 pentagons + 41 heptagons",
         run="reduced_paper/fig5_one_step", snap=-1),
]

# what we say about each row once the numbers are in (kept next to the data so it is reviewed with it)
VERDICT = {
    "Fig. 3a": lambda s: ("match" if s["pattern"] == "labyrinth" else f"MISMATCH: {s['pattern']}",
                          "labyrinth with many 5/7 cells, as the paper"),
    "Fig. 3b": lambda s: ("match" if s["pattern"] in ("mixed", "squares") else f"MISMATCH: {s['pattern']}",
                          f"the paper sees hexagons and squares mixed; ours has {s['counts']['4']} 4-cells and "
                          f"{s['counts']['8']} 8-cells of {sum(s['counts'].values())}: squares essentially absent"),
    "Fig. 3c": lambda s: ("match" if s["pattern"] == "hexagons" else f"MISMATCH: {s['pattern']}",
                          "hexagon dominated with 5-7 dislocations, as the paper"),
    "Fig. 4a": lambda s: ("match" if s["pattern"] == "hexagons" else f"MISMATCH: {s['pattern']}", ""),
    "Fig. 4b": lambda s: ("partial" if s["pattern"] in ("mixed", "labyrinth") else f"MISMATCH: {s['pattern']}",
                          "hexagons break up into a mixed/labyrinth state between 0.15 and 0.16 (paper: between "
                          "0.13 and 0.17); localisation is not captured: a small-slope FvK model cannot localise"),
    "Fig. 5 two-step": lambda s: ("match (0 vs 1 pair)" if s["defects"] <= 2 else f"MISMATCH: {s['defects']}",
                                  "sequential loading heals the lattice; ours is defect free, the paper keeps one pair"),
    "Fig. 5 one-step": lambda s: ("MISMATCH in count" if abs(s["defects"] - 83) > 20 else "match",
                                  "same qualitative contrast; fewer defects than the paper's 83, in a periodic box of "
                                  "a different (unstated in the paper) size and ratio mu 10 (assumed), so 5 = 7 by "
                                  "topology there while a roller domain need not balance (42 vs 41)"),
}


def fe_verdict(scene, fe, over_c_mesh=None) -> str:
    """What the small FE box says about the paper's state (2 cells: the cell shape from the triad balance,
    ``wrinkletk.analysis.triad_cell``; the Voronoi label rests on 2 sites); FE_NOTE's caveat appended."""
    v = _fe_verdict(scene, fe)
    if scene in FE_NOTE:
        exact = onset_link.onset(float(fe["mu"]), 20.0, math.inf, "expanded")[0]
        v += "; " + FE_NOTE[scene].format(mesh=f"{over_c_mesh:.3f}" if over_c_mesh else "?",
                                          exact=f"{0.004 / exact:.3f}" if scene == "Fig. 3a" else "?")
    if fe.get("static") is False:
        v += ("; NOT a static equilibrium (the static Newton solve after the capped relaxation, "
              "cross_models.SETTLE_STEPS, failed): an unconverged state")
    return v


# rows whose FE run was measured not to fit (a reason with the measured cost; empty: every row's run fits)
NOT_RUN: dict = {}

NO_SQUARES = ("the box's only Fourier modes at the critical wave number are one hexagonal triad, so square cells "
              "cannot form")


def _fe_verdict(scene, fe) -> str:
    if fe["pattern"] == "flat" or not fe.get("amplitude_rms", 0) > 0.05:
        return f"MISMATCH: flat (rms {fe.get('amplitude_rms', 0):.3g} h)"
    cell = fe.get("cell")
    if scene in ("Fig. 3c", "Fig. 4a"):
        return f"match ({cell}, {fe.get('polarity')})" if cell == "hexagons" else f"MISMATCH: {cell}"
    if scene == "Fig. 4b":
        return (f"partial: hexagons persist in a 2-cell box ({fe.get('polarity')}; no room for a segmented labyrinth)"
                if cell == "hexagons" else f"{cell}, not a labyrinth (a 2-cell box has no room for one)")
    if scene == "Fig. 3a":
        return (f"consistent: {cell}, no hexagons or squares, as the paper's first state; the labyrinth itself "
                "needs tens of wavelengths" if cell in ("stripes", "rhombic") else f"MISMATCH: {cell}")
    if scene == "Fig. 3b":
        return {"hexagons": f"partial: hexagons ({fe.get('polarity')}); {NO_SQUARES}",
                "rhombic": f"inconclusive: rhombic, between hexagons and stripes; {NO_SQUARES}",
                }.get(cell, f"MISMATCH: {cell}; {NO_SQUARES}")
    if scene == "Fig. 5 two-step":
        st = fe.get("stretched") or []
        before = (f"{st[-1]['cell']} (balance {st[-1]['balance']:.2f}, rms {st[-1]['rms']:.2g} h) under stretch_y "
                  f"{st[-1]['stretch_y']:g}" if st else "no snapshot before the release")
        if bool(st) and st[-1]["cell"] == "stripes" and cell == "hexagons":
            head = "match (mechanism): stripes, then hexagons"
        elif cell == "hexagons":
            head = "partial: hexagons after the release, but NO stripe stage"
        else:
            head = "MISMATCH (mechanism)"
        return (f"{head}: {before}, {cell} ({fe.get('polarity')}) after the release; the paper's defect count "
                "(one 5-7 pair) needs a large box")
    if scene == "Fig. 5 one-step":
        return ((f"match (cell: hexagons, {fe.get('polarity')})" if cell == "hexagons" else f"MISMATCH: {cell}")
                + "; the paper's 83 defects need a large box: a 2-cell periodic box holds one lattice or none")
    return str(cell)


def fig5_lines(rows, boxes, out: Path) -> list:
    """Mismatch lines of the FE Fig. 5 pair: whether the two-step state after the release is the one-step's
    equilibrium (energy and triad amplitudes), and the extra sequential run at the smaller stretch."""
    r = {row["scene"]: row for row in rows if "fe_pattern" in row and row["scene"].startswith("Fig. 5")}
    L = []
    if len(r) == 2:
        a, b = r["Fig. 5 two-step"], r["Fig. 5 one-step"]
        de = abs(a["fe_energy"] / b["fe_energy"] - 1)
        dt = max(abs(x - y) for x, y in zip(a["fe_triad"], b["fe_triad"])) / max(b["fe_triad"])
        L.append(f"- FE Fig. 5: after the release the two-step box and the one-step box have energies equal to "
                 f"{de:.1e} (relative) and triad amplitudes equal to {dt:.1e} (of the largest): "
                 + ("the same equilibrium. " if de < 1e-8 and dt < 1e-6 else "different states. ")
                 + "A 2-cell periodic box holds one hexagonal lattice (or none), so the paper's contrast, one 5-7 "
                 "pair against 83 defects, cannot show in it; only the path can.")
    s = boxes.get("fe_fig5_sequential_s004")
    if s:
        fe, _ = fe_entry("_fig5_s004", boxes)
        st = fe["stretched"][-1] if fe["stretched"] else None
        two = r.get("Fig. 5 two-step")
        st2 = (two or {}).get("fe_stretched") or []
        if st:
            stiff = (f"the box's mesh is {100 * (fe['eps_p'] / fe['eps_c_box'] / om - 1):.1f} % stiff, so "
                     f"{fe['eps_p']:g} is {om:.3f} x its own onset" if (om := fe_over_c_mesh(fe, out)) else
                     "the box's mesh is stiff")
            L.append(f"- FE Fig. 5, the sequential run at stretch_y {st['stretch_y']:g} ({stiff}, and the stretch "
                     "that keeps the x-stripes unstable is smaller than the reduced model's ~1 %): under the stretch "
                     f"{st['cell']} (balance {st['balance']:.2f}, rms {st['rms']:.2g} h), after the release "
                     f"{fe['cell']} ({fe['balance']:.2f}); {fe.get('cpu_s') or 0:.0f} s CPU."
                     + (f" With stretch_y {st2[-1]['stretch_y']:g} (the table row): {st2[-1]['cell']} (balance "
                        f"{st2[-1]['balance']:.2f}, rms {st2[-1]['rms']:.2g} h). "
                        + ("Neither stretch gives the paper's stripe stage in this FE box."
                           if "stripes" not in (st["cell"], st2[-1]["cell"]) else "") if st2 else ""))
    return L


def fe_over_c_mesh(fe, out: Path, cross: Path = CROSS):
    """eps_p / the FE strip onset of this box's mesh (``cross_models.fe_mesh_onset``, read from
    out/fe_mesh_onset.csv, cross/fe_mesh_onset.csv or cross_models' cache; None when not measured): how far
    above its own onset the FE box is (the mesh is stiff: this is below eps_p / eps_c exact)."""
    for path in (out / "fe_mesh_onset.csv", cross / "fe_mesh_onset.csv", cache.folder("cross", "fe_mesh_onset.csv")):
        if path.is_file():
            with open(path, newline="") as fh:
                for r in csv.DictReader(fh):
                    if (float(r["mu"]) == float(fe["mu"]) and float(r["epw"]) == float(fe["epw"])
                            and cache.same_inputs(float(r["eps_c_theory"]), float(fe["eps_c_box"]))):
                        return fe["eps_p"] / float(r["eps_c_fe"])
    return None


def snapshot_of(summary, which):
    snaps = summary["snapshots"]
    if isinstance(which, float):
        return min(snaps, key=lambda s: abs(s["eps_p"] - which))
    return snaps[which]


def fe_onsets(out: Path, run: bool, cache_dir: Path = BOX_CACHE) -> dict:
    """FE onset (strips, Hex20, 10 el./wavelength) per mu_ratio: cached in cache_dir/fe_onset.csv (keyed on
    mu_ratio), computed if missing and ``run``, written to out/fe_onset.csv for the report; {mu: row}."""
    path = cache.seed(cache_dir / "fe_onset.csv", HERE / "report" / "paper" / "fe_onset.csv")
    have = {}
    if path.is_file():
        with open(path) as fh:
            for r in csv.DictReader(fh):
                have[float(r["mu_ratio"])] = {k: float(v) for k, v in r.items()}
    missing = [mu for mu in FE_ONSET_MU if mu not in have]
    if missing and run:
        from wrinkletk.fe.onset import fe_onset

        for mu in missing:
            t0 = time.perf_counter()
            d = fe_onset(mu, elements_per_wavelength=10, depth_wavelengths=3.0, rule="hex20", film_layers=3)
            have[mu] = dict(mu_ratio=mu, eps_c_fe=d["eps_c_fe"], eps_c_theory=d["eps_c_theory"],
                            wavelength_fe=d["wavelength_fe"], wavelength_theory=d["wavelength_theory"],
                            seconds=time.perf_counter() - t0)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_rows(path, have)
    if have:
        write_rows(out / "fe_onset.csv", have)
    return have


def write_rows(path: Path, have: dict) -> None:
    """The FE onset rows {mu: row} as CSV, sorted by mu."""
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(next(iter(have.values()))))
        w.writeheader()
        for mu in sorted(have):
            w.writerow(have[mu])


# FE box runs of this table, cached in BOX_CACHE/{name}/ (run with --fe-run): the cross_models box
# (cross_models.box_scene) at the paper's eps_p; epw = Hex20 per wavelength, cells = 2 (1.15 x 2 wavelengths, triad
# k1 along y) or 4 (2 x 2.31 wavelengths, k1 along x), transpose = swap Lx and Ly (2 cells: 2 x 1.15 wavelengths,
# k1 along x, so stripes along x fit at k_c), extra = scene overrides.
FE_BOXES = {
    "fe_fig4": dict(mu=5.0, eps=(0.13, 0.17), epw=5.0, cells=2, extra=()),
    # Fig. 5 (mu 10 assumed, as the reduced runs): one-step vs sequential (y-stretch 0.008 held during the expansion,
    # then released; validation/reduced_paper.py explains the bound on stretch_y) on the transposed 2-cell box, where
    # the stripes the y-stretch favours (wave vector along x) are a box mode at k_c.  (The 4-cell box, 17,655 DOF,
    # took 40 s CPU per load increment: the two runs would not fit in ~15 min CPU.)
    "fe_fig5_one_step": dict(mu=10.0, eps=(0.08,), epw=5.0, cells=2, transpose=True, extra=()),
    "fe_fig5_sequential": dict(mu=10.0, eps=(0.08,), epw=5.0, cells=2, transpose=True,
                               extra=("loading.protocol='sequential'", "loading.stretch_y=0.008")),
    # the FE mesh is 1.4 % stiff (strip onset), so 0.08 is 1.029 x its own onset, not 1.045: the bound on stretch_y
    # scales to ~0.65 %; half the reduced model's stretch
    "fe_fig5_sequential_s004": dict(mu=10.0, eps=(0.08,), epw=5.0, cells=2, transpose=True,
                                    extra=("loading.protocol='sequential'", "loading.stretch_y=0.004")),
}


# Runs measured NOT to fit in ~15 min CPU here (not run by --fe-run; fe_box_scene builds their scenes, e.g. for a
# run elsewhere: CrossFE(fe_box_scene(name)).run(folder)).  mu 1000: 5 Hex20 per wavelength is +10 % stiff in eps_c
# (report/cross/fe_mesh_onset.csv); 9 is the coarsest with a strip onset error <= 2 % (measured, {out}/fe_mesh_onset.csv:
# 8 -> +2.1 %, 9 -> +1.4 %, 10 -> +0.9 %): 36,318 mesh DOF.
FE_BOXES_TOO_SLOW = {
    "fe_fig3a": dict(scene="Fig. 3a", mu=1000.0, eps=(0.004,), epw=9.0, cells=2, extra=(), cost=(
        "a box at 9 Hex20 per wavelength (strip onset +1.4 %; 8: +2.1 %, 10: +0.9 %), 36,318 mesh DOF, was measured "
        "not to fit in ~15 min CPU: direct solver (symmetric LU) 6 load increments (12 Newton iterations) and 10 "
        "Psi-tc relaxation steps at 0.004 in 14.3 min CPU, still unconverged (static residual 5.2), stopped; CG + "
        "p-multigrid (fe.solver = 'pmg') 6 increments (18 Newton its) and 35 relaxation steps in 15.0 min CPU, "
        "residual still 5.6 (the shift oscillating), stopped by the CPU limit (load 5-7 on 2 cores)")),
}


# caveats added to a row's FE verdict
FE_NOTE = {"Fig. 3a": "COARSE MESH: 5 Hex20 per wavelength, +10 % stiff in eps_c (report/cross/fe_mesh_onset.csv), "
                      "so the box is only {mesh} x its own onset against the paper's {exact} x; the accurate box "
                      "(9 per wavelength) did not fit: its measured cost under the mismatches"}


def fe_box_scene(name: str):
    """The scene of FE_BOXES[name]: the cross_models box at the paper's eps_p (exact onset of the half-space,
    expanded, sets the factors; eps_p is then set to the paper's values exactly)."""
    sys.path.insert(0, str(HERE))
    import cross_models as cm

    b = FE_BOXES.get(name) or FE_BOXES_TOO_SLOW[name]
    base_ec = onset_link.onset(b["mu"], 20.0, math.inf, "expanded")[0]
    sc, ec, lam = cm.box_scene(b["mu"], factors=tuple(e / base_ec for e in b["eps"]), epw=b["epw"],
                               cells=b["cells"], extra=b["extra"])
    sc = sc.with_overrides([f"loading.eps_p={list(b['eps'])}"])
    if b.get("transpose"):
        sc = sc.with_overrides([f"geometry.Lx={sc.geometry.Ly}", f"geometry.Ly={sc.geometry.Lx}"])
    return sc


def fe_box(cache_dir: Path, name: str, run: bool):
    """Summary of the FE box run FE_BOXES[name], cached in cache_dir/name (reused when the scene matches,
    ``cross_models.cached_fe``; run only with ``run``, else None)."""
    sys.path.insert(0, str(HERE))
    import cross_models as cm

    sc = fe_box_scene(name)
    folder = cache_dir / name
    s = cm.cached_fe(sc, folder)  # same scene and settle rule as cross_models' caches
    if s is not None:
        return s
    if not run:
        return None
    return cm.fe_run(sc, folder, True, lambda m: print(m, file=sys.stderr, flush=True))


def fe_fig4(cache_dir: Path, run: bool):
    """The mu 5 FE box run with snapshots at the paper's 0.13 and 0.17 (cached in cache_dir/fe_fig4)."""
    return fe_box(cache_dir, "fe_fig4", run)


def fe_entry(row_scene, boxes: dict, cross: Path | None = None,
             box_cache: Path = BOX_CACHE) -> tuple[dict | None, Path | None]:
    """The FE snapshot of a table row (FE_ROWS) with its triad cell and polarity; boxes = {FE_BOXES name:
    summary or None} (their fields in box_cache/name); cross = the folder of cross_models' FE runs (default
    its cache, ``cross_models.FE_CACHE``); (None, None) when the row has no FE source or its run is not cached."""
    src = FE_ROWS.get(row_scene)
    if src is None:
        return None, None
    where, which = src
    kind, name = where.split(":")
    sys.path.insert(0, str(HERE))
    import cross_models as cm

    if kind == "cross":
        p = (cross or cm.FE_CACHE) / name / "summary.json"
        summ = json.loads(p.read_text()) if p.is_file() else None
        folder = p.parent
    else:
        summ, folder = boxes.get(name), box_cache / name
    if not summ:
        return None, None
    snap = (min(summ["snapshots"], key=lambda s: abs(s["eps_p"] - which)) if isinstance(which, float)
            else summ["snapshots"][which])
    from wrinkletk.analysis import load_field

    g = summ["scene"]["geometry"]
    lam = cm.box_scene(float(summ["scene"]["material"]["mu_ratio"]))[2]
    f = load_field(folder / snap["field"])
    c = triad_cell(f.w, g["Lx"], g["Ly"], lam)
    snap = {**snap, "polarity": cm.describe_field(f.w, f.x, f.y)["polarity"]}
    every = [{"eps_p": s["eps_p"], "stretch_y": s.get("stretch_y", 0.0), "field": s["field"],
              "rms": s.get("amplitude_rms"), **triad_cell(load_field(folder / s["field"]).w, g["Lx"], g["Ly"], lam)}
             for s in summ["snapshots"]]
    stretched = [e for e in every if e["stretch_y"] > 0]  # sequential: the state before the release
    others = [e for e in every if e["field"] != snap["field"]]  # the same box at its other loads
    return {**snap, "mesh": summ["mesh"], "runtime_s": summ["runtime_s"], "cpu_s": summ.get("cpu_s"),
            "epw": summ["scene"]["fe"]["elements_per_wavelength"], "mu": summ["scene"]["material"]["mu_ratio"], "protocol": summ["scene"]["loading"]["protocol"],
            "Lx": g["Lx"], "Ly": g["Ly"], "depth": g["depth"], "cell": c["cell"], "balance": c["balance"],
            "triad": c["triad"], "stretched": stretched, "others": others, "eps_c_box": summ["onset"]["eps_c"]}, folder


def field_name(path: Path) -> str:
    """A cached FE field as the report names it, relative to the cache root (validation/cache.py:
    validation/.cache or $WRINKLETK_VALIDATION_CACHE), so that the report does not depend on where the
    cache lives."""
    base = cache.root()
    return "cache:" + str(path.relative_to(base)) if path.is_relative_to(base) else str(path)


def fe_convention_line(rows, fe_on) -> str:
    """The FE's own word on the convention: it uses the energy per expanded volume (ABAQUS *Expansion*, as the
    paper); where the paper's state is wrinkled in the FE box, the sentence says so, with eps_p / eps_c^FE."""
    out = []
    for row in rows:
        if "fe_pattern" in row and row["scene"] in ("Fig. 3c", "Fig. 4a"):
            mu = 10.0 if row["scene"] == "Fig. 3c" else 5.0
            sys.path.insert(0, str(HERE))
            import cross_models as cm

            rel = f", {row['fe_eps_p'] / cm.box_scene(mu)[1]:.3f} x the exact onset at the box's depth"
            out.append(f"{row['scene']} at eps_p {row['fe_eps_p']:.3g}{rel}: rms {row['fe_rms']:.3g} h, "
                       f"{row['fe_cell']}")
    if not out:
        return "No FE box result to add."
    return ("The FE model (energy per expanded volume, as ABAQUS *Expansion*) wrinkles at the paper's eps_p: "
            + "; ".join(out) + ". In the reference convention the exact half-space onset at mu 5 "
            f"({onset_link.onset(5.0, 20.0, math.inf, 'reference')[0]:.3f}) lies above 0.13 (no FE run in that "
            "convention here).")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="validation/report/paper")
    ap.add_argument("--runs", default=str(FULL), help="folder of the full-size reduced runs")
    ap.add_argument("--fe-run", action="store_true", help="run the FE results that are not cached (else: said so)")
    ap.add_argument("--cross", default=str(CROSS), help="report folder of validation/cross_models.py (its "
                    "fe_mesh_onset.csv; its FE runs are read from its cache)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = Path(a.runs)
    bad, rows = [], []
    fe_on = fe_onsets(out, a.fe_run)
    boxes = {name: fe_box(BOX_CACHE, name, a.fe_run) for name in FE_BOXES}
    for r in ROWS:
        mu = r["mu"] or 10.0
        on = {ep: onset_link.onset(mu, 20.0, math.inf, ep) for ep in ("reference", "expanded")}
        for ep, (e, k, _) in on.items():
            if not (math.isfinite(e) and 0 < e < 1 and math.isfinite(k)):
                bad.append(f"{r['scene']}: onset {ep} not finite")
        row = dict(scene=r["scene"], mu_ratio=r["mu"] or "10 (assumed)", size=r["size"], paper=r["paper"],
                   eps_c_reference=on["reference"][0], eps_c_expanded=on["expanded"][0],
                   wavelength_expanded=2 * math.pi / on["expanded"][1])
        p = runs / r["run"] / "summary.json"
        if p.is_file():
            try:
                summ = json.loads(p.read_text())
            except ValueError as exc:
                bad.append(f"{p}: not valid JSON ({exc})")
                summ = None
        else:
            summ = None
        if summ:
            s = snapshot_of(summ, r["snap"])
            eps = s["eps_p"]
            v, why = VERDICT[r["scene"]](s)
            png = Path(s["field"]).with_suffix(".png").name
            png_path = p.parent / png
            row.update(eps_p=eps, eps_over_c_reference=eps / on["reference"][0],
                       eps_over_c_expanded=eps / on["expanded"][0], L=summ["scene"]["geometry"]["Lx"],
                       energy_per=summ["scene"]["material"]["energy_per"], pattern=s["pattern"],
                       counts=" ".join(f"{n}:{c}" for n, c in s["counts"].items()), defects=s["defects"],
                       wavelength=s["wavelength"], verdict=v, why=why,
                       png=os.path.relpath(png_path, out) if png_path.is_file() else "")
        else:
            eps = r["eps"]
            row.update(eps_p=eps, verdict="not run",
                       why=f"no {p.relative_to(HERE.parent) if p.is_relative_to(HERE.parent) else p}; run "
                           "`wrinkletk validate --full --only reduced_paper`")
            if eps:
                row.update(eps_over_c_reference=eps / on["reference"][0], eps_over_c_expanded=eps / on["expanded"][0])
        fe, folder = fe_entry(r["scene"], boxes)
        if fe:
            row.update(fe_eps_p=fe["eps_p"], fe_pattern=fe["pattern"], fe_counts=" ".join(
                f"{n}:{c}" for n, c in (fe.get("counts") or {}).items() if c), fe_defects=fe.get("defects"),
                fe_wavelength=fe.get("wavelength"), fe_rms=fe.get("amplitude_rms"),
                fe_size=f"{fe['Lx']:.3g} x {fe['Ly']:.3g} x {fe['depth']:.3g} h, {fe['epw']:g} Hex20/wavelength, "
                        f"{fe['mesh']['dof']} DOF",
                fe_over_c=fe["eps_p"] / fe["eps_c_box"], fe_over_c_mesh=fe_over_c_mesh(fe, out, Path(a.cross)),
                fe_others="; ".join(f"{e['eps_p'] / fe['eps_c_box']:.2f} eps_c"
                                    + (f" ({e['eps_p'] / fe['eps_p'] * om:.3f} x its mesh's onset)" if (
                                        om := fe_over_c_mesh(fe, out, Path(a.cross))) else "") + ": "
                                    f"{e['cell'] if (e['rms'] or 0) > 0.05 else 'flat'} (rms {e['rms']:.2g} h)"
                                    for e in fe["others"] if not e["stretch_y"] > 0),
                fe_energy=fe.get("energy"), fe_triad=fe["triad"], fe_stretched=fe["stretched"],
                fe_cell=fe["cell"], fe_balance=fe["balance"], fe_polarity=fe.get("polarity"),
                fe_cpu=fe.get("cpu_s"),
                fe_static=fe.get("static"),
                fe_field=field_name(folder / fe["field"]) if fe.get("field") else "")
            row["fe_verdict"] = fe_verdict(r["scene"], fe, row.get("fe_over_c_mesh"))
        else:
            src = FE_ROWS.get(r["scene"], ("", None))[0]
            row["fe_verdict"] = "not run: " + (
                NOT_RUN.get(r["scene"]) or (f"no cached FE result {src.split(':')[1]} (validation/cross_models.py "
                                             "writes it)" if src.startswith("cross:") else
                                             f"no cached FE result {src.split(':')[1]}/ (`--fe-run` runs it)"
                                             if src else "no FE source for this row"))
        rows.append(row)
    # convention verdict: the paper's hexagons at eps_p 0.13 (mu 5) and 0.08 (mu 10, assumed) must be wrinkled
    conv = {}
    for ep in ("reference", "expanded"):
        conv[ep] = all(0.13 > onset_link.onset(5, 20, math.inf, ep)[0] for _ in [0]) and \
            0.08 > onset_link.onset(10, 20, math.inf, ep)[0]
    reproducing = [ep for ep, ok in conv.items() if ok]
    keys = ["scene", "mu_ratio", "size", "eps_p", "paper", "eps_c_reference", "eps_c_expanded", "eps_over_c_reference",
            "eps_over_c_expanded", "wavelength_expanded", "L", "energy_per", "pattern", "counts", "defects",
            "wavelength", "verdict", "why", "png", "fe_eps_p", "fe_size",
            "fe_over_c", "fe_over_c_mesh", "fe_cell", "fe_balance", "fe_others", "fe_polarity", "fe_cpu", "fe_pattern", "fe_counts", "fe_defects", "fe_wavelength", "fe_rms", "fe_static", "fe_verdict", "fe_field"]
    with open(out / "paper_table.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for row in rows:
            w.writerow({k: row.get(k, "") for k in keys})

    def f(v, d=4):
        return f"{v:.{d}g}" if isinstance(v, float) else ("" if v is None else str(v))

    L = ["# The paper side by side (issue 6 item 2)", "",
         "Paper: results as described in its Section 3 (PHYSICS.md Sec. 2; the paper gives no onset value). "
         "Exact onset: `wrinkletk.reduced.onset.onset`, K/mu = 20, half-space. Reduced: full-size runs of "
         "`validation/reduced_paper.py` (report-full, energy per expanded volume, exact-onset linear part, cubic "
         "term C3 from theory); **protocol** (issue 6, `report/reduced/stopping_rule.md`): every load stage relaxed "
         "to reduced.rtol = 1e-6, capped at reduced.max_steps = 20,000 steps per stage and grid (the run's rtol is "
         "in its summary); in brackets the count of the earlier run at the screen default rtol 1e-4 "
         "(`paper_table_rtol1e-4.csv`), which stops while the defects still anneal. FE: at the size this machine "
         "allows (the FE table below; the paper's mesh had 12 M DOF).", "",
         "| scene | mu_f/mu_s | size (h) | eps_p | eps_p/eps_c reference / expanded | paper | reduced model | "
         "counts 4:5:6:7:8, defects | wavelength (theory) | verdict | picture |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    ref = {}  # defect counts of the rtol 1e-4 run (the screen default), for the bracket
    ref_csv = HERE / "report" / "paper" / "paper_table_rtol1e-4.csv"
    if ref_csv.is_file():
        with open(ref_csv, newline="") as fh:
            ref = {r["scene"]: r.get("defects", "") for r in csv.DictReader(fh)}
    for row in rows:
        bracket = f" (rtol 1e-4: {ref[row['scene']]})" if ref.get(row["scene"]) not in (None, "") else ""
        ratio = (f"{row['eps_over_c_reference']:.3f} / {row['eps_over_c_expanded']:.3f}"
                 if "eps_over_c_reference" in row else "-")
        pic = f"[png]({row['png']})" if row.get("png") else ""
        L.append(f"| {row['scene']} | {row['mu_ratio']} | {row.get('L', row['size'])} | {f(row.get('eps_p'))} | {ratio} | "
                 f"{row['paper']} | {row.get('pattern', '-')} | {row.get('counts', '-')}, {row.get('defects', '-')}{bracket} | "
                 f"{f(row.get('wavelength'))} ({row['wavelength_expanded']:.3g}) | **{row['verdict']}**"
                 f"{': ' + row['why'] if row.get('why') else ''} | {pic} |")
    L += ["", "## FE column (small periodic boxes; the size this machine allows)", "",
          "Box (`validation/cross_models.py` builds it): periodic, 2 hexagonal cells = 1.15 x 2 theory wavelengths "
          "(triad k1 along y) or, for Fig. 5, the same box transposed, 2 x 1.15 wavelengths (k1 along x, so the "
          "stripes along x that the y-stretch favours fit at k_c); depth 0.75 wavelength with a roller bottom, Hex20 (5 per wavelength; at mu 1000 5 is "
          "10 % stiff in eps_c, and 9 did not fit: see Fig. 3a), 3 through the film, direct solver, 1 % h permanent top-surface noise. Such a box "
          "can show the cell shape (hexagon vs stripe) but not the paper's defects, labyrinths or their "
          "segmentation: those need tens of wavelengths (the paper: 12 M DOF).", "",
          "eps_p/eps_c: over the exact onset at the box's depth / over the strip onset of the box's own mesh "
          "(`cross_models.fe_mesh_onset`, `fe_mesh_onset.csv` here and in report/cross; the mesh is stiff, so the "
          "FE box is less far above its own onset). Fig. 5 two-step: the cell before the release is in the verdict. Cell = the shape from the balance of the box's three triad "
          "modes (hexagons when the weakest is >= 0.5 x the strongest, stripes when the second is < 0.25 x the "
          "strongest, else rhombic; `cross_models.triad_cell`); the Voronoi 'pattern' label rests on 2 sites here. "
          "FE run time = process CPU time of the run (the wall time is in its summary.json; 2 shared cores).", "",
          "| scene | mu_f/mu_s | FE eps_p | eps_p/eps_c exact / FE mesh | FE box (h), mesh, DOF | cell (triad balance), "
          "polarity | Voronoi pattern | wavelength | rms (h) | static | FE CPU s | verdict | field |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        if "fe_pattern" in row:
            cpu = f(row.get("fe_cpu"), 3) if row.get("fe_cpu") is not None else "-"
            om = f"{row['fe_over_c_mesh']:.3f}" if row.get("fe_over_c_mesh") else "not measured"
            L.append(f"| {row['scene']} | {row['mu_ratio']} | {row['fe_eps_p']:.4g} | {row['fe_over_c']:.3f} / {om} | "
                     f"{row['fe_size']} | {row['fe_cell']} ({row['fe_balance']:.2f}), {row['fe_polarity']} | "
                     f"{row['fe_pattern']} | {f(row['fe_wavelength'])} | {f(row['fe_rms'], 3)} | {row['fe_static']} | "
                     f"{cpu} | **{row['fe_verdict']}** | {row['fe_field']} |")
        else:
            L.append(f"| {row['scene']} | {row['mu_ratio']} | - | - | - | - | - | - | - | - | - | {row['fe_verdict']} | |")
    red_on = {}
    rp = HERE / "report" / "reduced" / "reduced_onset.csv"
    if rp.is_file():
        with open(rp) as fh:
            for r in csv.DictReader(fh):
                red_on[(r["energy_per"], float(r["mu_ratio"]))] = r
    L += ["", "## Onset values (the paper gives none)", "",
          "Exact: `wrinkletk.reduced.onset.onset`, K/mu = 20, half-space, both conventions. Reduced: the onset "
          "measured on the reduced model's linear operator (`report/reduced/reduced_onset.csv`, written by "
          "`reduced_onset.py`; exact by construction, the error shown is measured) and, for scale, the classical "
          "thin-film FvK formula's error. FE: periodic plane-strain strips, Hex20, 10 elements per wavelength, "
          "3 film layers, depth 3 wavelengths, roller bottom (`wrinkletk.fe.onset.fe_onset`, cached in "
          "`fe_onset.csv`), against the exact theory at the same depth, energy per expanded volume.", "",
          "| mu_f/mu_s | exact eps_c expanded / reference | exact wavelength (h) | reduced: rel. error / thin-film FvK "
          "error | FE eps_c (3-wavelength depth) | exact, same depth | FE rel. diff. | FE wavelength (h) | rel. diff. |",
          "|---|---|---|---|---|---|---|---|---|"]
    for mu in FE_ONSET_MU:
        ee, ke, _ = onset_link.onset(mu, 20.0, math.inf, "expanded")
        er = onset_link.onset(mu, 20.0, math.inf, "reference")[0]
        rr = red_on.get(("expanded", mu))
        red = (f"{float(rr['eps_c_err_exact']):+.1e} / {float(rr['eps_c_err_fvk']):+.1%}" if rr else
               "not in report/reduced (run reduced_onset)")
        o = fe_on.get(mu)
        head = f"| {mu:g} | {ee:.5g} / {er:.5g} | {2 * math.pi / ke:.4g} | {red} "
        if o is None:
            L.append(head + "| not run (`--fe-run`) | | | | |")
            continue
        L.append(head + f"| {o['eps_c_fe']:.5g} | {o['eps_c_theory']:.5g} | {o['eps_c_fe'] / o['eps_c_theory'] - 1:+.2e} "
                 f"| {o['wavelength_fe']:.4g} | {o['wavelength_fe'] / o['wavelength_theory'] - 1:+.2e} |")
        if not (math.isfinite(o["eps_c_fe"]) and abs(o["eps_c_fe"] / o["eps_c_theory"] - 1) < 0.02):
            bad.append(f"FE onset at mu {mu:g}: {o['eps_c_fe']} vs exact {o['eps_c_theory']} (>= 2 %)")
    L += ["", "## Which energy convention reproduces the paper's eps_p", "",
          f"Exact onset at mu 5: reference {onset_link.onset(5, 20, math.inf, 'reference')[0]:.4f}, expanded "
          f"{onset_link.onset(5, 20, math.inf, 'expanded')[0]:.4f}; at mu 10: reference "
          f"{onset_link.onset(10, 20, math.inf, 'reference')[0]:.4f}, expanded "
          f"{onset_link.onset(10, 20, math.inf, 'expanded')[0]:.4f}. The paper shows hexagons at eps_p = 0.13 (mu 5, "
          "Fig. 4a) and 0.08 (Fig. 5, ratio not stated, taken as 10 in its hexagon regime). With the energy per "
          "reference volume (paper Eq. 1 as written) both states lie BELOW the onset (0.81 and 0.88 eps_c): the film "
          "would stay flat. With the energy per expanded volume (ABAQUS *Expansion*, film moduli x (1+eps_p)^3) they "
          "lie 8 % and 5 % above it, where near-onset hexagons are expected. "
          f"Convention(s) consistent with the paper: **{', '.join(reproducing) or 'none'}**. "
          "At mu 1000 (Fig. 3a) the two conventions differ by 0.7 % and cannot be told apart. "
          + fe_convention_line(rows, fe_on) + "", "",
          "## Mismatches, honestly", "",
          "- Fig. 3b: the paper's hexagon/square mixture is not reproduced; the reduced model gives a labyrinth with "
          "almost no square cells. Its cubic term favours hexagons only in a window that shrinks as "
          "(mu_s/mu_f)^(2/3) (PHYSICS.md Sec. 5). Its quartic (FvK) energy does rank relaxed squares below "
          "stripes near threshold (and below hexagons at mu 1000), but runs from noise coarsen into labyrinths "
          "instead of square domains at this overstress (1.047 eps_c).",
          "- Fig. 4b: no localisation (the FvK model has no mechanism for it); the break-up of hexagons is seen "
          "between 0.15 and 0.16, inside the paper's 0.13-0.17 bracket.",
          "- Fig. 5: the paper's box size and modulus ratio are not stated; ours are assumptions (mu 10, a periodic box "
          "commensurate with the hexagonal lattice), so the one-step defect count (50 vs 83) is not comparable "
          "number for number; the qualitative result (sequential heals, one-step leaves many 5-7 pairs) matches.",
          "- The defect counts are on periodic domains (5 and 7 counts equal by topology); the paper's roller "
          "domains need not balance.",
          "- FE: a 2-cell box checks the cell shape of the paper's states (hexagons vs stripes; Figs. 3a-3c, "
          "4a, 4b) and, for Fig. 5, the mechanism (stripes under the y-stretch, hexagons after the release); defect "
          "counts, labyrinths (Figs. 3a, 3b), square domains (Fig. 3b: the 2-cell box cannot hold squares), the "
          "segmented labyrinth of Fig. 4b and the Fig. 5 defect contrast need boxes of tens of wavelengths, beyond "
          "the direct solver here (the iterative path past onset is open, issue 5). Reduced vs FE on the same small "
          "box: `report/cross/cross_models.md`."]
    for row in rows:
        v = row.get("fe_verdict", "")
        if "fe_pattern" in row and not v.startswith("match"):
            om = (f", {row['fe_over_c_mesh']:.3f} x the strip onset of its own mesh" if row.get("fe_over_c_mesh")
                  else "")
            L.append(f"- FE {row['scene']} (eps_p {row['fe_eps_p']:.4g} = {row['fe_over_c']:.3f} eps_c{om}; "
                     f"{row['fe_size']}): {v}; the paper: {row['paper']}."
                     + (f" The same FE box at its other loads: {row['fe_others']}." if row.get("fe_others") else ""))
    L += [f"- FE {b['scene']} at {b['epw']:g} Hex20 per wavelength (not run; mu_f/mu_s {b['mu']:g}, eps_p "
          f"{', '.join(f'{e:g}' for e in b['eps'])}): {b['cost']}."
          for name, b in FE_BOXES_TOO_SLOW.items()]
    L += fig5_lines(rows, boxes, out)
    (out / "paper_table.md").write_text("\n".join(L) + "\n")
    if "expanded" not in reproducing or "reference" in reproducing:
        bad.append(f"convention verdict changed: consistent conventions {reproducing} (expected only 'expanded'); "
                   "revisit the text of paper_table.md")
    print(f"paper table: {len(rows)} rows, {sum(1 for r in rows if r['verdict'] == 'not run')} not run; "
          f"conventions consistent with the paper: {reproducing}; report {out / 'paper_table.md'}")
    for b in bad:
        print("FAILED: " + b)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
