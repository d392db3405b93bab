"""FE results to mark on a design map, read from a cross-model table when one is given.

The table is the CSV of ``validation/cross_models.py`` (columns ``mu_ratio``, ``eps_over_c``,
``cell_fe`` and/or ``pattern_fe``): FE runs of small periodic boxes that check the cell shape of
the reduced model's states (docs/design.md, "FE confirmation").  The FE cell (the triad balance)
is preferred to the Voronoi label, which rests on two sites in those boxes.  Nothing here runs FE.
"""

from __future__ import annotations

import csv
from pathlib import Path


def read_fe_points(path: str | Path | None) -> list[dict]:
    """[{mu_ratio, eps_over_c, pattern}] of the table's rows; [] if there is no such file or it lacks
    the columns (an FE table is optional)."""
    if path is None or not Path(path).is_file():
        return []
    out = []
    try:
        with open(path, newline="") as fh:
            for row in csv.DictReader(fh):
                pattern = row.get("cell_fe") or row.get("pattern_fe")
                try:
                    mu, x = float(row["mu_ratio"]), float(row["eps_over_c"])
                except (KeyError, TypeError, ValueError):
                    continue
                if pattern:
                    out.append({"mu_ratio": mu, "eps_over_c": x, "pattern": pattern})
    except (OSError, csv.Error, UnicodeDecodeError):
        return []
    return out
