"""Design map (issue 18 item 2): where the hexagon window's edges sit at mu 5, 10, 100, 1000.

Runs the default request of ``wrinkletk design`` (:class:`wrinkletk.design.Request`: mu 5, 10,
100, both protocols, 3 seeds, 8-wavelength commensurate boxes, edges to 0.02 eps_c) and the same
request at mu 1000, one worker, and writes into --out:

- ``design_edges.csv``: per material and protocol the lower and upper edge (eps_p/eps_c and
  eps_p, with the uncertainty of the last bisection bracket), the window width, the chosen stretch;
- ``design_map.md``: the edges table, the comparison of the mu 5 upper edge with the paper's
  Fig. 4 (hexagons at eps_p 0.13, broken up by 0.17), and what the map shows of the issue's
  three expectations (the window narrows as mu grows, closes at large expansion, sequential loading
  widens it), stated from the numbers, not asserted;
- ``design_map.png``: the map of all four materials (FE points of report/cross/cross_models.csv marked); ``default_recommendation.json`` and
  ``design_points.csv`` of the maps.

The maps' run folders are kept in ``validation/.cache/design/`` (``--work``; cache.py) and resumed:
a finished map is reused and reruns nothing; a map made for another request is rebuilt.  The wall
time of the default request is measured when it runs from scratch (kept in its ``timing.json``).

Acceptance (exit 1): every run finished, and the mu 5 upper edge of the one-step window lies in
the paper's Fig. 4 bracket (eps_p 0.13 .. 0.17).

    python validation/design_map.py --out validation/report/design
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import cache  # noqa: E402

from wrinkletk.design import Request, base_scene, read_fe_points, run_design, write_outputs  # noqa: E402
from wrinkletk.design.plot import design_map  # noqa: E402
from wrinkletk.errors import InputError  # noqa: E402

FIG4 = (0.13, 0.17)  # paper Fig. 4, mu 5: hexagons at eps_p 0.13, segmented labyrinth at 0.17


def run_map(req: Request, work: Path, workers: int, say) -> tuple[dict, float | None]:
    """The map of ``req`` in ``work`` (resumed when it is this request's), and the wall time of a
    run from scratch (None if it was resumed)."""
    base = base_scene()
    fresh = not (work / "design.json").is_file()
    t0 = time.perf_counter()
    try:
        res = run_design(req, base, work, workers=workers, resume=not fresh, notify=say)
    except InputError as exc:  # a map of other inputs: rebuild
        say(f"{work}: {exc}; rebuilt")
        shutil.rmtree(work)
        fresh, t0 = True, time.perf_counter()
        res = run_design(req, base, work, workers=workers, notify=say)
    wall = time.perf_counter() - t0
    timing = work / "timing.json"
    if fresh:
        timing.write_text(json.dumps({"wall_s": wall, "runs": res["recommendation"]["runs"],
                                      "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}) + "\n")
    write_outputs(res, work, fe_points=[])
    return res, (json.loads(timing.read_text()) if timing.is_file() else None)


def edge_rows(rec: dict) -> list[dict]:
    rows = []
    for m in rec["materials"]:
        for name in ("one_step", "sequential"):
            w = m.get(name)
            if w is None:
                continue
            row = {"mu_ratio": m["mu_ratio"], "eps_c": m["eps_c"], "protocol": name, "found": w["found"],
                   "stretch_fraction": w.get("fraction")}
            for side in ("lower", "upper"):
                e = (w.get(side) or {}) if w["found"] else {}
                row[f"{side}_eps_over_c"] = e.get("eps_over_c")
                row[f"{side}_uncertainty"] = e.get("uncertainty")
                row[f"{side}_open"] = e.get("open")
                row[f"{side}_eps_p"] = None if e.get("eps_over_c") is None else e["eps_over_c"] * m["eps_c"]
            row["width"] = w.get("width")
            rows.append(row)
    return rows


def fmt(v, f=".3f"):
    return "-" if v is None else format(v, f)


def side_text(r, side):
    if r[f"{side}_eps_over_c"] is None:
        return "-"
    if r[f"{side}_open"]:
        return f"open (>= {r[f'{side}_eps_over_c']:.3f})" if side == "upper" else f"open (<= {r[f'{side}_eps_over_c']:.3f})"
    return f"{r[f'{side}_eps_over_c']:.3f} +- {r[f'{side}_uncertainty']:.3f} (eps_p {r[f'{side}_eps_p']:.4g})"


def findings(rows: list[dict]) -> list[str]:
    """The issue's three expectations, stated from the table."""
    one = {r["mu_ratio"]: r for r in rows if r["protocol"] == "one_step"}
    seq = {r["mu_ratio"]: r for r in rows if r["protocol"] == "sequential"}
    mus = sorted(one)
    widths = [one[m]["width"] or 0.0 for m in mus]
    out = [f"- Window width (one-step, eps_p/eps_c) by mu {', '.join(f'{m:g}' for m in mus)}: "
           f"{', '.join(fmt(w) for w in widths)}: "
           + ("narrows (never grows) as mu grows." if all(b <= a + 1e-12 for a, b in zip(widths, widths[1:]))
              else "does NOT narrow monotonically with mu.")]
    closed = [m for m in mus if one[m]["found"] and not one[m]["upper_open"]]
    out.append(f"- Closes at large expansion (an upper edge inside the mapped range): at mu "
               f"{', '.join(f'{m:g}' for m in closed) or 'none'}"
               + ("" if len(closed) == len([m for m in mus if one[m]["found"]]) else "; open at the others") + ".")
    def width(r):
        return r["width"] or 0.0

    both = [m for m in mus if m in seq]
    none = [m for m in both if not one[m]["found"] and not seq[m]["found"]]
    wider = [m for m in both if width(seq[m]) > width(one[m]) + 1e-12]
    same = [m for m in both if m not in none and abs(width(seq[m]) - width(one[m])) <= 1e-12]
    narrower = [m for m in both if m not in none + wider + same]
    out.append(f"- Sequential loading widens the window at mu {_mus(wider)}; same width at {_mus(same)}; "
               f"narrower at {_mus(narrower)}; no window with either protocol at {_mus(none)}.")
    return out


def _mus(ms) -> str:
    return ", ".join(f"{m:g}" for m in ms) or "none"


def after_release(points: list[dict], rows: list[dict]) -> str:
    """What the sequential seeds above their window's upper edge (or all, without a window) end as."""
    edge = {r["mu_ratio"]: (r["upper_eps_over_c"] if r["found"] else 1.0) for r in rows if r["protocol"] == "sequential"}
    seen = {}
    for p in points:
        mu = float(p["mu_ratio"])
        if (p["kind"] == "seed" and p["protocol"] == "sequential" and mu in edge and p["status"] == "ok"
                and float(p["eps_over_c"]) > edge[mu]):
            seen[p["pattern"]] = seen.get(p["pattern"], 0) + 1
    n = sum(seen.values())
    return (f"- Sequential seeds above their window (all candidate stretches): {n}, ending as "
            + ", ".join(f"{k} {v}" for k, v in sorted(seen.items(), key=lambda kv: -kv[1])) + ".")


def fig4_check(rows: list[dict]) -> tuple[bool, str]:
    r = next((r for r in rows if r["mu_ratio"] == 5.0 and r["protocol"] == "one_step"), None)
    if r is None or r["upper_eps_p"] is None or r["upper_open"]:
        return False, "mu 5: no closed upper edge of the one-step window"
    e, u = r["upper_eps_p"], r["upper_uncertainty"] * r["eps_c"]
    ok = FIG4[0] <= e <= FIG4[1]
    return ok, (f"mu 5 upper edge (one-step) at eps_p {e:.4f} +- {u:.4f} ({r['upper_eps_over_c']:.3f} eps_c): "
                + ("inside" if ok else "OUTSIDE") + f" the paper's Fig. 4 bracket: hexagons at {FIG4[0]} "
                f"({FIG4[0] / r['eps_c']:.3f} eps_c), broken up at {FIG4[1]} ({FIG4[1] / r['eps_c']:.3f} eps_c)")


def write_md(path: Path, rows, timing, rec, fig4, failed, points) -> None:
    req = rec["request"]
    lines = ["# Design map: the hexagon window (issue 18 item 2)", "",
             f"Written by `validation/design_map.py`. Target: {rec['target']} ({rec['rule']}); a point is in the "
             f"window when {rec['in_window']}. Request (the default of `wrinkletk design`): grid "
             f"{req['x_grid']} eps_c, {req['seeds']} seeds, boxes of {req['wavelengths']} onset wavelengths "
             f"(commensurate with the hexagonal lattice), edges bisected to {req['tol']} eps_c, sequential stretch "
             f"fractions {req['stretch_fractions']} of the stripe-stage limit; mu 1000 in a second map with the same "
             "request. Reduced model, rtol 1e-6, K/mu 20, half-space, energy per expanded volume. Method: docs/design.md.",
             ""]
    if timing:
        lines += [f"Default request (mu 5, 10, 100): {timing['runs']} runs, {timing['wall_s']:.0f} s wall with one "
                  f"worker process (measured {timing['date']}, 2-core machine shared with other work).", ""]
    lines += ["| mu_f/mu_s | eps_c | protocol | lower edge (eps_p/eps_c) | upper edge (eps_p/eps_c) | width | stretch fraction |",
              "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['mu_ratio']:g} | {r['eps_c']:.4g} | {r['protocol']} | "
                     + (f"{side_text(r, 'lower')} | {side_text(r, 'upper')} | {fmt(r['width'])}" if r["found"]
                        else "no window | no window | -") + f" | {fmt(r['stretch_fraction'], 'g')} |")
    lines += ["", "## Fig. 4 (mu 5)", "", ("**match**: " if fig4[0] else "**MISMATCH**: ") + fig4[1] + ".", "",
              "## What the map shows", "", *findings(rows), after_release(points, rows), "",
              "Reading (not computed): the reduced model's paper-size Fig. 4 run (240 h box, the label alone; "
              "report/paper/paper_table.md) loses its hexagons between eps_p 0.15 and 0.16; the window here "
              "also asks for psi6 >= 0.9 and few defects in an 8-wavelength box, a stricter verdict. After the "
              "release, the stripes of the sequential stage 1 stay stripes above about 1.1 eps_c instead of "
              "turning into hexagons, so the sequential window closes earlier; below that, in these "
              "commensurate boxes the one-step runs are already defect free, leaving nothing to heal (the "
              "paper's Fig. 5 contrast is in a 22-wavelength box at 1.045 eps_c).", "",
              f"Failed runs: {failed}.", ""]
    path.write_text("\n".join(lines))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="validation/report/design")
    ap.add_argument("--work", default=str(cache.folder("design")), help="run folders (resumed)")
    ap.add_argument("--workers", type=int, default=1)
    a = ap.parse_args(argv)
    out, work = Path(a.out), Path(a.work)
    out.mkdir(parents=True, exist_ok=True)
    work.mkdir(parents=True, exist_ok=True)

    def say(text):
        print(text, file=sys.stderr, flush=True)

    default, timing = run_map(Request(), work / "default", a.workers, say)
    big, _ = run_map(Request(mu_ratios=(1000.0,)), work / "mu1000", a.workers, say)
    rec = dict(default["recommendation"])
    rec["materials"] = default["recommendation"]["materials"] + big["recommendation"]["materials"]
    rows = edge_rows(rec)
    with open(out / "design_edges.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    merged = {"refined": default["refined"] + big["refined"], "recommendation": rec}
    design_map(merged, out / "design_map.png", fe_points=read_fe_points(HERE / "report" / "cross" / "cross_models.csv"))
    shutil.copy(work / "default" / "recommendation.json", out / "default_recommendation.json")
    points = [r for src in ("default", "mu1000") for r in csv.DictReader(open(work / src / "design_points.csv"))]
    fields = list(dict.fromkeys(k for r in points for k in r))
    with open(out / "design_points.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(points)
    failed = default["failed"] + big["failed"]
    fig4 = fig4_check(rows)
    write_md(out / "design_map.md", rows, timing, rec, fig4, failed, points)
    print((out / "design_map.md").read_text())
    return 0 if (fig4[0] and not failed) else 1


if __name__ == "__main__":
    sys.exit(main())
