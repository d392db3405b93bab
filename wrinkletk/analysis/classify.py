"""Pattern classifier: one of flat, stripes, hexagons, squares, labyrinth, herringbone, mixed.

The decision is a short tree on numbers computed elsewhere (every number is returned with
the label, so a surprising label can be traced):

1. ``flat``: no pattern, i.e. the RMS height is at most ``flat_rms`` (default 0.02 h,
   twice the default imperfection amplitude of a scene; checked for height fields only) or the
   radially averaged spectrum has no peak (``contrast`` < 10; white noise gives ~1-3).
2. Striped or spotty, from the local stripe order (structure tensor, order.py):
   ``stripe_fraction`` >= 0.7 -> striped, <= 0.3 -> spots, in between -> ``mixed``.
3. Striped: ``S_global`` >= 0.9 -> ``stripes`` (one orientation);
   else the local directors decide between straight arms of two orientations
   (``two_orientations`` >= 0.8, the weight within +-15 deg of the two strongest director
   modes: ``herringbone``) and continuously turning stripes (``labyrinth``; uniform
   directors give 0.39, the Swift-Hohenberg labyrinths measured 0.48-0.62, zigzags of
   15-45 deg arms 0.99-1.0).  Two grains of straight stripes also pass as herringbone.
   (The spectral ``peak_fraction`` is not used: for a labyrinth in a box of 20 lambda
   the 8 strongest peaks already hold ~0.5 of the power.)
4. Spots: ``hexagons`` if the lattice is six-fold (``psi6_local`` >= 0.7 and at least half
   of the cells six-sided), ``squares`` if it is four-fold (``psi4_local`` >= 0.7 and at
   least half of the cells four-sided after the short-ridge filter), else ``mixed``.
   Local (not global) psi is used so that a polycrystal of hexagons is still hexagons.
   The Euler characteristic of the caps (``chi(+1)``, about one per site) must also show
   isolated spots (chi(+1) lambda^2 >= 0.3); otherwise ``mixed``.

The cut values are ours (no published wrinkling criteria were found; docs/physics.md,
"Pattern analysis"); the synthetic cases of tests/test_analysis_classify.py sit far from them
(see docs/analysis.md for the measured numbers).
"""

from __future__ import annotations

import math
from typing import Protocol

from ..errors import InputError

PATTERNS = ("flat", "stripes", "hexagons", "squares", "labyrinth", "herringbone", "mixed")

CONTRAST_MIN = 10.0
STRIPED = 0.7
SPOTS = 0.3
S_STRIPES = 0.9
TWO_ORIENTATIONS = 0.8
PSI_MIN = 0.7
FRACTION_MIN = 0.5
CHI_SPOTS = 0.3


def _ok(v: float | None, lo: float) -> bool:
    return v is not None and not math.isnan(v) and v >= lo


def flat_reason(m: dict, flat_rms: float | None) -> str | None:
    """Why the field is ``flat`` (rule 1), or None if it has a pattern."""
    if m["amplitude_rms"] == 0:
        return "constant field"
    if flat_rms is not None and m["amplitude_rms"] <= flat_rms:
        return f"amplitude_rms {m['amplitude_rms']:.3g} <= flat_rms {flat_rms:g}"
    if not m["contrast"] >= CONTRAST_MIN:
        return f"spectral contrast {m['contrast']:.3g} < {CONTRAST_MIN:g}: no dominant wavelength"
    return None


def classify(m: dict, flat_rms: float | None) -> tuple[str, str]:
    """(pattern, reason) from the metrics dict ``m`` (keys as produced by analyze())."""
    why = flat_reason(m, flat_rms)
    if why is not None:
        return "flat", why
    sf = m["stripe_fraction"]
    if sf >= STRIPED:
        if m["S_global"] >= S_STRIPES:
            return "stripes", f"stripe_fraction {sf:.2f} >= {STRIPED}, S_global {m['S_global']:.2f} >= {S_STRIPES}"
        two = m["two_orientations"]
        head = f"stripe_fraction {sf:.2f} >= {STRIPED}, S_global {m['S_global']:.2f} < {S_STRIPES}, "
        if two >= TWO_ORIENTATIONS:
            return "herringbone", head + f"two_orientations {two:.2f} >= {TWO_ORIENTATIONS}"
        return "labyrinth", head + f"two_orientations {two:.2f} < {TWO_ORIENTATIONS}"
    if sf > SPOTS:
        return "mixed", f"stripe_fraction {sf:.2f} between {SPOTS} and {STRIPED}: stripes and spots"
    if not _ok(m.get("chi(+1)"), CHI_SPOTS):
        return "mixed", f"stripe_fraction {sf:.2f} <= {SPOTS} but chi(+1) {m.get('chi(+1)')} < {CHI_SPOTS}"
    if _ok(m["psi6_local"], PSI_MIN) and _ok(m["f6"], FRACTION_MIN):
        return "hexagons", (f"stripe_fraction {sf:.2f} <= {SPOTS}, psi6_local {m['psi6_local']:.2f} >= "
                            f"{PSI_MIN}, f6 {m['f6']:.2f} >= {FRACTION_MIN}")
    if _ok(m["psi4_local"], PSI_MIN) and _ok(m["f4"], FRACTION_MIN):
        return "squares", (f"stripe_fraction {sf:.2f} <= {SPOTS}, psi4_local {m['psi4_local']:.2f} >= "
                           f"{PSI_MIN}, f4 {m['f4']:.2f} >= {FRACTION_MIN}")
    return "mixed", (f"spots without six- or four-fold order: psi6_local {m['psi6_local']:.2f}, "
                     f"psi4_local {m['psi4_local']:.2f}, f6 {m['f6']:.2f}, f4 {m['f4']:.2f}")


class Classifier(Protocol):
    """The contract of a pattern classifier (an extension point; docs/architecture.md, "Extension
    points").  ``name``: the registry key (``analyze(..., classifier=name)``); ``patterns``: the
    labels it can return; ``classify(metrics, flat_rms) -> (pattern, reason)``: a label and a
    one-line reason from the metrics dict that :func:`.core.analyze` computes (amplitude_rms,
    contrast, peak_fraction, the spectral harmonics, stripe_fraction, S_global, two_orientations,
    psi6_local/global, psi4_local, f6, f4, chi(+1), ...; every value may be nan), ``flat_rms`` the
    RMS height at or below which a height field is flat (None: never by amplitude).  It sees
    numbers only, never a field or a model."""

    name: str
    patterns: tuple[str, ...]

    def classify(self, metrics: dict, flat_rms: float | None) -> tuple[str, str]: ...


CLASSIFIERS: dict[str, Classifier] = {}


def register_classifier(cls: type) -> type:
    """Class decorator: register an instance of the :class:`Classifier` ``cls`` under ``cls.name``."""
    CLASSIFIERS[cls.name] = cls()
    return cls


def get_classifier(name: str) -> Classifier:
    """The registered classifier ``name``; InputError naming the registered ones otherwise."""
    if name not in CLASSIFIERS:
        raise InputError(f"classifier: {name!r} is not allowed; allowed: {', '.join(CLASSIFIERS)}")
    return CLASSIFIERS[name]


@register_classifier
class DecisionTree:
    """The default: the decision tree of this module's docstring (:func:`classify`)."""

    name = "tree"
    patterns = PATTERNS

    def classify(self, metrics: dict, flat_rms: float | None) -> tuple[str, str]:
        return classify(metrics, flat_rms)
