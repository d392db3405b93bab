"""The design map picture: modulus ratio x eps_p/eps_c, one panel per protocol.

Points coloured by the pattern most seeds show (:data:`wrinkletk.plotting.PATTERN_COLOURS`),
large with a black edge where the point is in the window, small where not; the window of every
material shaded between its lower and upper edge, the edges drawn with their uncertainty (error
bars); the exact onset eps_p = eps_c(mu) as the line at 1; FE results (one-step panel), when
given, as stars coloured by the FE pattern.
"""

from __future__ import annotations

from pathlib import Path

from . import bisect
from .rows import spread_row


def _panel(ax, lines, title: str, fe_points=None) -> set:
    from ..plotting import PATTERN_COLOURS

    seen = set()
    for ln in lines:
        w = bisect.main_window(ln.known)
        if w is not None:
            lo, hi = w.span
            ax.fill_between([ln.mu / 1.25, ln.mu * 1.25], lo, hi, color="#fde0a0", alpha=0.8, lw=0, zorder=0)
            for e in (w.lower, w.upper):
                if e is not None:
                    ax.errorbar([ln.mu], [e.x], yerr=[e.uncertainty], fmt="_", color="k", ms=14, capsize=4, zorder=3)
        for x in sorted(ln.known):
            r = spread_row(ln, x)
            p = r["pattern"]
            seen.add(p)
            ax.scatter([ln.mu], [x], s=70 if ln.known[x] else 22, c=PATTERN_COLOURS.get(p, "#000000"),
                       edgecolors="k", linewidths=1.4 if ln.known[x] else 0.4, zorder=2)
    for fp in fe_points or ():
        ax.scatter([fp["mu_ratio"]], [fp["eps_over_c"]], marker="*", s=170, c=PATTERN_COLOURS.get(fp["pattern"], "#000"),
                   edgecolors="k", linewidths=0.8, zorder=4)
    ax.axhline(1.0, color="k", ls="--", lw=1.0, zorder=1)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    return seen


def design_map(result: dict, path: str | Path, fe_points: list[dict] | None = None) -> Path:
    """Write the picture (module docstring) to ``path``; ``fe_points``: [{mu_ratio, eps_over_c, pattern}]."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from ..plotting import PATTERN_COLOURS, _save, axis_label

    rec = result["recommendation"]
    groups = [("monotonic", "one-step loading"), ("sequential", "sequential loading (stretch chosen per material)")]
    groups = [(p, t) for p, t in groups if any(ln.protocol == p for ln in result["refined"])]
    fig, axes = plt.subplots(1, len(groups), figsize=(4.6 * len(groups) + 1.6, 4.6), sharey=True, squeeze=False)
    mus = sorted({ln.mu for ln in result["refined"]})
    seen = set()
    for ax, (proto, title) in zip(axes[0], groups):
        lines = [ln for ln in result["refined"] if ln.protocol == proto]
        seen |= _panel(ax, lines, title, fe_points if proto == "monotonic" else None)
        if mus[-1] / mus[0] >= 10:
            ax.set_xscale("log")
        ax.set_xlim(mus[0] / 1.6, mus[-1] * 1.6)
        ax.set_xticks(mus)
        ax.set_xticklabels([f"{m:g}" for m in mus])
        ax.set_xlabel(axis_label("mu_ratio"))
    axes[0][0].set_ylabel(axis_label("eps_over_epsc"))
    handles = [Patch(color=PATTERN_COLOURS.get(p, "#000"), label=str(p)) for p in sorted(seen, key=str)]
    handles += [Patch(color="#fde0a0", label=f"window: {rec['target']}"),
                Line2D([], [], color="k", ls="--", label=r"exact onset $\varepsilon_p = \varepsilon_c(\mu)$")]
    if fe_points:
        handles.append(Line2D([], [], marker="*", color="w", markeredgecolor="k", markersize=12,
                              label="FE run (its pattern)"))
    axes[0][-1].legend(handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0)
    fig.suptitle(f"design map: {rec['target']} ({rec['rule']}); large points in the window", fontsize=9)
    return _save(fig, Path(path), 110)
