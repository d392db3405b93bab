"""What a design map reports: the rows of the points CSV, the recommendation, the files.

Files in the map's folder (docs/design.md, "Outputs"; docs/architecture.md, "File contracts"):

- ``design_points.csv``: one row per point and seed (``kind = seed``: pattern, psi6, defects,
  cells, defects per 100 cells, amplitude, hit) and one per point (``kind = spread``: the number
  of seeds, how many hit, the mean and standard deviation over the seeds of psi6, defects per 100
  cells and rms amplitude, the patterns seen, ``in_window``);
- ``recommendation.json``: per material the window of each protocol (lower and upper edge in
  eps_p/eps_c and eps_p with the uncertainty of the last bisection bracket; an open side says
  so), the chosen sequential stretch with the candidates' scores, whether sequential loading
  widens the window, and an operating point (the middle of the widest window);
- ``design_map.png``: :func:`wrinkletk.design.plot.design_map`.
"""

from __future__ import annotations

from pathlib import Path

from . import bisect
from .request import box, onset_of, stretch_limit
from .rows import csv_rows, spread_row
from .targets import DEFECTS_MAX, PSI6_MIN, get_target

CSV_NAME = "design_points.csv"
JSON_NAME = "recommendation.json"
PNG_NAME = "design_map.png"


def _edge(edge: bisect.Edge | None, line, eps_c: float, outer: float) -> dict:
    if edge is None:
        return {"open": True, "eps_over_c": outer, "note": "the window reaches the end of the mapped range here"}
    frac = [spread_row(line, edge.lo)["hit_fraction"], spread_row(line, edge.hi)["hit_fraction"]]
    return {"open": False, "eps_over_c": edge.x, "uncertainty": edge.uncertainty, "bracket": [edge.lo, edge.hi],
            "eps_p": edge.x * eps_c, "eps_p_uncertainty": edge.uncertainty * eps_c, "hit_fraction": frac}


def window_of(line, eps_c: float) -> dict:
    """The main window of a line (:func:`.bisect.main_window`) as a dict."""
    w = bisect.main_window(line.known)
    xs = sorted(line.known)
    if w is None:
        return {"found": False, "note": f"no mapped point in [{xs[0]:g}, {xs[-1]:g}] eps_c hits the target "
                "(a window narrower than the starting grid spacing would be missed)"}
    lo, hi = w.span
    return {"found": True, "lower": _edge(w.lower, line, eps_c, w.first), "upper": _edge(w.upper, line, eps_c, w.last),
            "width": w.width, "eps_over_c": [lo, hi], "eps_p": [lo * eps_c, hi * eps_c],
            "other_windows": len(bisect.windows(line.known)) - 1}


def material_entry(run, mu: float) -> dict:
    """The recommendation of one material (module docstring)."""
    on = onset_of(run.base, mu)
    lx, ly = box(run.base, mu, run.req.wavelengths)
    entry = {"mu_ratio": mu, "eps_c": on.eps_c, "wavelength": on.wavelength, "box": [lx, ly]}
    best = None
    for ln in (ln for ln in run.refined if ln.mu == mu):
        w = window_of(ln, on.eps_c)
        name = "one_step" if ln.protocol == "monotonic" else "sequential"
        if ln.protocol == "sequential":
            w.update(run.chosen[mu])
            w["stretch_rule"] = "stretch_y = fraction x s_max(eps_p), the stripe-stage limit"
            if w["found"]:
                w["stretch_y"] = [ln.fraction * max(stretch_limit(run.base, mu, x), 0.0) for x in w["eps_over_c"]]
        entry[name] = w
        if w["found"] and (best is None or w["width"] > best[1]["width"]):
            best = (ln, w)
    if "one_step" in entry and "sequential" in entry:
        a, b = entry["one_step"], entry["sequential"]
        entry["sequential_widens"] = (b.get("width", 0.0) if b["found"] else 0.0) > (a.get("width", 0.0) if a["found"] else 0.0)
    if best is not None:
        ln, w = best
        x = 0.5 * sum(w["eps_over_c"])
        entry["operating_point"] = {"protocol": ln.protocol, "eps_over_c": x, "eps_p": x * on.eps_c,
                                    "stretch_y": (ln.fraction * max(stretch_limit(run.base, mu, x), 0.0)
                                                  if ln.protocol == "sequential" else 0.0)}
    return entry


def recommendation(run) -> dict:
    t = get_target(run.req.target)
    return {"target": t.name, "rule": t.rule, "in_window": "more than half of the seeds that ran hit the target",
            "thresholds": {"psi6_min": PSI6_MIN, "defects_per_100_max": DEFECTS_MAX} if t.name == "hexagons" else {},
            "request": run.req.to_dict(), "runs": run.points, "ran_now": run.ran, "rounds": run.rounds,
            "materials": [material_entry(run, float(mu)) for mu in run.req.mu_ratios]}


def result_of(run) -> dict:
    """What :func:`write_outputs` writes: the CSV rows, the recommendation, the lines for the plot."""
    return {"rows": csv_rows(run.lines), "recommendation": recommendation(run), "lines": run.lines,
            "refined": run.refined, "failed": sum(r["status"] != "ok" for ln in run.lines
                                                   for xs in ln.seeds.values() for r in xs)}


def write_outputs(result: dict, out: str | Path, fe_points: list[dict] | None = None) -> dict:
    """Write the CSV, the JSON and the PNG into ``out``; returns {csv, json, png} paths (str)."""
    from ..fileio import write_json
    from ..sweep import write_csv
    from .plot import design_map

    out = Path(out)
    csv_path = write_csv(result["rows"], out / CSV_NAME)
    json_path = write_json(out / JSON_NAME, result["recommendation"])
    png = design_map(result, out / PNG_NAME, fe_points=fe_points)
    return {"csv": str(csv_path), "json": str(json_path), "png": str(png)}
