"""Design targets: when one noise seed of a map point shows the pattern the designer asks for.

Contract of a target (an extension point, like the classifiers of
:mod:`wrinkletk.analysis.classify`; docs/architecture.md, "Extension points"): a class with

- ``name``: the registry key (the value of the map's ``target``);
- ``rule``: one line saying when a seed counts (written into the recommendation);
- ``hit(m) -> bool``: from the descriptors of one relaxed seed, ``m`` a dict with ``pattern``
  (label of :func:`wrinkletk.analysis.analyze`, None if not analysed), ``psi6`` (global
  ``|<psi6>|`` over the Voronoi cells, None when flat), ``defects_per_100`` (cells with a number
  of sides other than six per 100 counted cells, None without cells) and ``amplitude_rms`` (h).
  It sees numbers only, never a field or a model, and must not raise on None values.

Register it with :func:`register_target`.  Thresholds of the hexagon target (docs/design.md,
"The window"): ``psi6 >= PSI6_MIN`` (0.9: one grain, lattice orientation coherent over the box)
and at most ``DEFECTS_MAX`` = 5 defects per 100 cells, between the paper's nearly perfect
sequential lattice (one 5-7 pair, about 0.5 per 100 cells in the commensurate box of Fig. 5)
and its defect-rich one-step lattice (83 defects, about 20 per 100 cells).
"""

from __future__ import annotations

from typing import Protocol

from ..errors import InputError

PSI6_MIN = 0.9  # global bond-orientational order of a single-grain hexagonal lattice
DEFECTS_MAX = 5.0  # defects (cells with != 6 sides) per 100 cells


class Target(Protocol):
    """What a design target provides (module docstring: the contract)."""

    name: str
    rule: str

    def hit(self, m: dict) -> bool: ...


TARGETS: dict[str, Target] = {}


def register_target(cls: type) -> type:
    """Class decorator: register an instance of the :class:`Target` ``cls`` under ``cls.name``."""
    TARGETS[cls.name] = cls()
    return cls


def get_target(name: str) -> Target:
    """The registered target ``name``; InputError naming the registered ones otherwise."""
    if name not in TARGETS:
        raise InputError(f"target = {name!r}: not a design target; allowed: {', '.join(TARGETS)}")
    return TARGETS[name]


def _at_least(v, lo: float) -> bool:
    return v is not None and v == v and v >= lo


def _at_most(v, hi: float) -> bool:
    return v is not None and v == v and v <= hi


@register_target
class Hexagons:
    """Defect-poor hexagons: label ``hexagons``, psi6 >= PSI6_MIN, defects per 100 cells <= DEFECTS_MAX."""

    name = "hexagons"
    rule = (f"pattern 'hexagons' and psi6 >= {PSI6_MIN:g} and at most {DEFECTS_MAX:g} defects per 100 "
            "Voronoi cells")

    def hit(self, m: dict) -> bool:
        return (m.get("pattern") == "hexagons" and _at_least(m.get("psi6"), PSI6_MIN)
                and _at_most(m.get("defects_per_100"), DEFECTS_MAX))


class PatternLabel:
    """A target that is one pattern label of the classifier (``name``), nothing more."""

    name = ""

    @property
    def rule(self) -> str:
        return f"pattern {self.name!r}"

    def hit(self, m: dict) -> bool:
        return m.get("pattern") == self.name


@register_target
class Stripes(PatternLabel):
    """Straight stripes: label ``stripes`` (one orientation, S_global >= 0.9 in the classifier)."""

    name = "stripes"


@register_target
class Labyrinth(PatternLabel):
    """Labyrinths: label ``labyrinth`` (locally striped, continuously turning)."""

    name = "labyrinth"
