"""The rows of ``design_points.csv``: one per point and seed (made by the runner) and one per point
with the spread over its seeds (:func:`spread_row`); columns in docs/design.md, "Outputs"."""

from __future__ import annotations

import math
from collections import Counter


def _mean_std(vals: list) -> tuple[float | None, float | None]:
    v = [float(x) for x in vals if x is not None and x == x]
    if not v:
        return None, None
    m = sum(v) / len(v)
    return m, (math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1)) if len(v) > 1 else 0.0)


def spread_row(line, x: float) -> dict:
    """The per-point row: seeds, hits, mean and spread of psi6 / defect density / amplitude."""
    rows = line.seeds[x]
    ok = [r for r in rows if r["status"] == "ok"]
    out = {k: rows[0][k] for k in ("mu_ratio", "eps_c", "protocol", "stretch_fraction", "stretch_y",
                                   "eps_over_c", "eps_p")}
    out.update({"kind": "spread", "seeds": len(rows), "ok": len(ok), "hits": sum(bool(r["hit"]) for r in ok),
                "hit_fraction": (sum(bool(r["hit"]) for r in ok) / len(ok)) if ok else None})
    for key in ("psi6", "defects_per_100", "amplitude_rms"):
        out[f"{key}_mean"], out[f"{key}_std"] = _mean_std([r[key] for r in ok])
    pats = Counter(str(r["pattern"]) for r in ok)
    out["pattern"] = pats.most_common(1)[0][0] if pats else None
    out["patterns"] = " ".join(f"{p}:{n}" for p, n in sorted(pats.items()))
    out["in_window"] = line.known[x]
    return out


def csv_rows(lines) -> list[dict]:
    """Seed rows then the spread row of every point, line by line in x order."""
    out = []
    for ln in lines:
        for x in sorted(ln.seeds):
            out += ln.seeds[x]
            out.append(spread_row(ln, x))
    return out
