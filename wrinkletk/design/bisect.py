"""Window edges by bisection: where a yes/no verdict along one axis changes, to a tolerance.

A *line* is one material and protocol of the design map; along it the verdict v(x) ("the target
is stable at x = eps_p/eps_c") is known at a set of points.  Every pair of neighbouring known
points with different verdicts brackets an edge; a bracket wider than ``tol`` is halved (its
midpoint evaluated next), so after n rounds a bracket of width w0 is w0 / 2^n wide.  The edge is
reported at the bracket's midpoint with the uncertainty of half its width (the edge lies in the
bracket if v changes once inside it; a window narrower than the starting grid spacing can be
missed: docs/design.md, "The window").

Pure functions on ``{x: verdict}`` dicts; :func:`bisect_edges` drives them for a Python
function (one batch of points per round; the design map does the same with model sweeps).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable


@dataclass(frozen=True)
class Edge:
    """A change of the verdict between ``lo`` and ``hi``: ``kind`` "lower" (no -> yes with growing
    x) or "upper" (yes -> no)."""

    kind: str
    lo: float
    hi: float

    @property
    def x(self) -> float:
        return 0.5 * (self.lo + self.hi)

    @property
    def uncertainty(self) -> float:
        return 0.5 * (self.hi - self.lo)

    def to_dict(self) -> dict:
        return {"kind": self.kind, "x": self.x, "uncertainty": self.uncertainty, "bracket": [self.lo, self.hi]}


def edges(known: dict[float, bool]) -> list[Edge]:
    """Every change of the verdict between neighbouring known points, in x order."""
    xs = sorted(known)
    return [Edge("lower" if known[b] else "upper", a, b) for a, b in zip(xs, xs[1:]) if known[a] != known[b]]


def next_points(known: dict[float, bool], tol: float) -> list[float]:
    """Midpoints of the brackets wider than ``tol`` (the points to evaluate next)."""
    return [e.x for e in edges(known) if e.hi - e.lo > tol]


@dataclass(frozen=True)
class Window:
    """A run of consecutive known points with the verdict yes: ``first``/``last`` known yes points,
    ``lower``/``upper`` the edges around it (None: the run reaches that end of the known range,
    the window is open there)."""

    first: float
    last: float
    lower: Edge | None
    upper: Edge | None

    @property
    def span(self) -> tuple[float, float]:
        """(lower, upper) edge estimates; an open side is the outermost yes point."""
        return (self.lower.x if self.lower else self.first, self.upper.x if self.upper else self.last)

    @property
    def width(self) -> float:
        lo, hi = self.span
        return hi - lo


def windows(known: dict[float, bool]) -> list[Window]:
    """The runs of yes in x order, with their edges."""
    xs = sorted(known)
    out, start = [], None
    for i, x in enumerate(xs):
        if known[x] and start is None:
            start = i
        if start is not None and (i == len(xs) - 1 or not known[xs[i + 1]]):
            lower = Edge("lower", xs[start - 1], xs[start]) if start > 0 else None
            upper = Edge("upper", x, xs[i + 1]) if i < len(xs) - 1 else None
            out.append(Window(xs[start], x, lower, upper))
            start = None
    return out


def main_window(known: dict[float, bool]) -> Window | None:
    """The widest window (the first of equal ones); None if the verdict is never yes."""
    ws = windows(known)
    return max(ws, key=lambda w: w.width) if ws else None


def bisect_edges(xs: Iterable[float], verdict: Callable[[float], bool], tol: float,
                 max_rounds: int = 60) -> tuple[dict[float, bool], int]:
    """Evaluate ``verdict`` on the grid ``xs``, then halve every bracket wider than ``tol`` until
    none is; returns ({x: verdict}, rounds of refinement)."""
    known = {float(x): bool(verdict(float(x))) for x in xs}
    rounds = 0
    while rounds < max_rounds:
        todo = next_points(known, tol)
        if not todo:
            break
        known.update({x: bool(verdict(x)) for x in todo})
        rounds += 1
    return known, rounds
