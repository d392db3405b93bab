"""Load paths: the loading protocols of a scene, one class each, shared by both models.

A load path maps the pseudo time t of a run to the load (:class:`LoadState`): the film
expansion eps_p and the imposed engineering y-stretch s of the structure (its boundary state:
the walls y = 0, Ly are displaced to u_y = s Y, or on a periodic FE box the mean strain
<du_y/dY> = s is imposed through the periodic jump; x is always confined, the bottom on
rollers).  docs/physics.md, "Loading protocols"; docs/architecture.md, "Extension points".

Contract of a load path (subclass :class:`LoadPath`, register it in :data:`LOAD_PATHS` under the
value of ``loading.protocol``; a new protocol is one class here and a test):

- ``__init__(eps_p, stretch_y)``: the scene's ``loading.eps_p`` (increasing snapshot loads) and
  ``loading.stretch_y``;
- :meth:`LoadPath.check` (classmethod): the one-line message of a scene the protocol refuses, or None;
- :meth:`LoadPath.at`: (eps_p, stretch_y) at pseudo time t (the FE model's continuous path);
- :meth:`LoadPath.steps`: the analysis steps of the FE march (pseudo-time targets of the
  snapshots, start, period of the stabilisation, largest increment);
- :meth:`LoadPath.stages`: the quasi-static load sequence of the reduced model (each stage a
  list of loads relaxed in turn, a snapshot after the last);
- ``stretches``: whether any load has a y-stretch (the FE periodic box then needs the jump).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class LoadState:
    """The load at one pseudo time: film expansion and imposed y-stretch (boundary state)."""

    eps_p: float
    stretch_y: float = 0.0


@dataclass(frozen=True)
class Step:
    """One analysis step of the FE march: pseudo-time ``targets`` (a snapshot at each, the last
    ends the step), the start ``t0``, the ``period`` of the viscous stabilisation (its
    calibration time scale) and the largest increment ``d_max`` in t."""

    targets: tuple
    t0: float
    period: float
    d_max: float


@dataclass(frozen=True)
class Stage:
    """Loads the reduced model relaxes in turn, with a snapshot after the last.

    ``reseed``: re-add an ``initial`` imperfection at the start of the stage always (True) or
    only if the previous snapshot was flat (False)."""

    loads: tuple
    labels: tuple
    reseed: bool = False


def _label(ls: LoadState) -> str:
    return f"eps_p={ls.eps_p:g}" + (f" stretch_y={ls.stretch_y:g}" if ls.stretch_y else "")


class LoadPath:
    """Base class of the protocols (module docstring: the contract)."""

    name = ""
    stretches = False

    def __init__(self, eps_p, stretch_y: float = 0.0):
        self.eps_p = tuple(float(e) for e in eps_p)
        self.stretch_y = float(stretch_y)

    @classmethod
    def check(cls, eps_p, stretch_y: float, fmt=repr) -> str | None:
        """The message of a [loading] this protocol refuses (values shown with ``fmt``), or None."""
        return None

    def at(self, t: float) -> LoadState:
        raise NotImplementedError

    def steps(self, d_max: float) -> list[Step]:
        raise NotImplementedError

    def stages(self, release_steps: int = 1) -> list[Stage]:
        raise NotImplementedError


class Monotonic(LoadPath):
    """``monotonic``: t = eps_p from 0 to the last of ``loading.eps_p`` under full confinement
    (stretch 0); a snapshot at every listed eps_p."""

    name = "monotonic"

    @classmethod
    def check(cls, eps_p, stretch_y: float, fmt=repr) -> str | None:
        if stretch_y != 0.0:
            return (f"loading.stretch_y = {fmt(stretch_y)}: only used by protocol = \"sequential\"; "
                    "set it to 0 or choose the sequential protocol")
        return None

    def at(self, t: float) -> LoadState:
        return LoadState(float(t), 0.0)

    def steps(self, d_max: float) -> list[Step]:
        return [Step(self.eps_p, 0.0, self.eps_p[-1], d_max)]

    def stages(self, release_steps: int = 1) -> list[Stage]:
        return [Stage((LoadState(e),), (_label(LoadState(e)),)) for e in self.eps_p]


class Sequential(LoadPath):
    """``sequential`` (paper Sec. 3, Fig. 5), eps_f the last of ``loading.eps_p``.

    FE path: step 1, t = eps_p in (0, eps_f], the y walls move outward with the expansion,
    s(t) = stretch_y t / eps_f (the y confinement released, stripes normal to y form), snapshots
    at the listed eps_p; step 2, t in (eps_f, eps_f + 1]: eps_p = eps_f held, the walls return,
    s = stretch_y (eps_f + 1 - t), one more snapshot at s = 0 (equibiaxial again).

    Reduced stages: stage 1 holds s = stretch_y at every listed eps_p (quasi-static: each load
    relaxed to a steady state, a snapshot each); the release relaxes ``release_steps`` equal
    steps of s back to 0 at eps_f and records the final equibiaxial snapshot; the imperfection
    is re-added when the release starts (``reseed``)."""

    name = "sequential"
    stretches = True

    @classmethod
    def check(cls, eps_p, stretch_y: float, fmt=repr) -> str | None:
        if not stretch_y > 0.0:
            return (f"loading.stretch_y = {fmt(stretch_y)}: protocol = \"sequential\" needs a "
                    "stretch_y > 0 (e.g. 0.1)")
        return None

    def at(self, t: float) -> LoadState:
        eps_f = self.eps_p[-1]
        if t <= eps_f:
            return LoadState(float(t), self.stretch_y * t / eps_f)
        return LoadState(eps_f, self.stretch_y * max(0.0, eps_f + 1.0 - t))

    def steps(self, d_max: float) -> list[Step]:
        e = self.eps_p[-1]
        return [Step(self.eps_p, 0.0, e, d_max), Step((e + 1.0,), e, 1.0, 0.1)]

    def stages(self, release_steps: int = 1) -> list[Stage]:
        hold = [Stage((LoadState(e, self.stretch_y),), (_label(LoadState(e, self.stretch_y)),)) for e in self.eps_p]
        n, e, sy = int(release_steps), self.eps_p[-1], self.stretch_y
        rel = tuple(LoadState(e, sy * (1.0 - j / n)) for j in range(1, n + 1))
        return hold + [Stage(rel, tuple(f"release stretch_y={ls.stretch_y:g}" for ls in rel), reseed=True)]


LOAD_PATHS: dict[str, type[LoadPath]] = {cls.name: cls for cls in (Monotonic, Sequential)}


def load_path(loading) -> LoadPath:
    """The load path of a scene's [loading] section (``protocol``, ``eps_p``, ``stretch_y``)."""
    return LOAD_PATHS[loading.protocol](loading.eps_p, loading.stretch_y)
