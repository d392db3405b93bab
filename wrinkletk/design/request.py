"""What a design map is asked for (:class:`Request`), checked before anything runs, and the scene
of every map point (:func:`point_scene`).

A point is (mu_ratio, protocol, stretch fraction, x = eps_p/eps_c, seed).  Its scene is the base
scene with:

- ``material.mu_ratio``; ``loading.eps_p = [x eps_c]``, eps_c the exact onset of the material
  (:func:`wrinkletk.theory.onset`, the base scene's K/mu, depth and energy convention);
- a periodic box commensurate with a hexagonal lattice at the onset wave number with one wave
  vector along x: ``Lx = n lambda_c``, ``Ly = m 2 lambda_c / sqrt(3)``, m = round(n sqrt(3)/2)
  (n = ``wavelengths``), so that a perfect lattice fits and no defect is forced by the box's
  topology (docs/design.md, "Box");
- ``imperfection.seed``;
- sequential: ``loading.stretch_y = f s_max(x)`` with f the stretch fraction and s_max the largest
  y-stretch under which the film stays compressed beyond onset along x (the stripe stage):
  under a mean strain E_yy = s the x membrane force of the flat film is
  N_xx = N0(eps_p) - Ebar nu s (Ebar, nu the film's plane-stress constants,
  :func:`wrinkletk.membrane.film_constants`; N0 the exact homogeneous prestress), and stripes
  across x need N_xx > N0(eps_c), so s_max = (N0(eps_p) - N0(eps_c)) / (Ebar nu); the y force
  falls below onset for s > nu s_max, so fractions in (nu, 1) give stripes along one direction
  only (docs/physics.md, "Loading protocols").  At or below onset (s_max <= 0) there is no stripe
  stage: the sequential point is the one-step point.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from ..errors import InputError
from .targets import get_target

PROTOCOLS = ("monotonic", "sequential")  # one-step and sequential loading (loading.protocol)
CONTROLLED = ("material.mu_ratio", "loading.protocol", "loading.eps_p", "loading.stretch_y", "geometry.Lx",
              "geometry.Ly", "imperfection.seed")  # keys every map point sets itself
# what the map changes in the base scene unless the caller sets it: the defect-count tolerance
# (docs/physics.md, "Reduced model"; psi6 and defects need it) and no field files or pictures per run
BASE_DEFAULTS = ("reduced.rtol=1e-6", "output.fields=false", "output.plots=false")


@dataclass(frozen=True)
class Request:
    """A design map: materials, target, protocols, the x = eps_p/eps_c grid, seeds, refinement.

    ``mu_ratios``: mu_f/mu_s values (the map's columns); ``x_grid``: the starting eps_p/eps_c
    values (increasing), refined near every edge by bisection to ``tol``; ``seeds``: noise seeds
    per point (0..seeds-1); a point is in the window when more than half of its seeds hit the
    target; ``stretch_fractions``: the candidate sequential stretches as fractions of s_max (module
    docstring), the best chosen per material on the starting grid; ``wavelengths``: box side n in
    onset wavelengths."""

    mu_ratios: tuple = (5.0, 10.0, 100.0)
    target: str = "hexagons"
    protocols: tuple = PROTOCOLS
    x_grid: tuple = (0.9, 1.02, 1.1, 1.25, 1.5)
    seeds: int = 3
    stretch_fractions: tuple = (0.6, 0.8)
    wavelengths: int = 8
    tol: float = 0.02
    max_rounds: int = field(default=8)

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


def _bad(name: str, value, allowed: str) -> InputError:
    return InputError(f"{name} = {value!r}: {allowed}")


def check_request(req: Request, base) -> None:
    """InputError (naming the item, its value and what is allowed) for anything the map refuses;
    builds the scene of the most demanding point of every material, so a bad combination with the
    base scene is refused before anything runs."""
    from ..scene import check_key

    get_target(req.target)
    if not req.mu_ratios:
        raise _bad("mu_ratios", [], "give at least one mu_f/mu_s value")
    for mu in req.mu_ratios:
        check_key("material.mu_ratio", mu)
    if not req.protocols or any(p not in PROTOCOLS for p in req.protocols) or len(set(req.protocols)) < len(req.protocols):
        raise _bad("protocols", list(req.protocols), f"one or both of {', '.join(PROTOCOLS)}, each once")
    xs = [float(x) for x in req.x_grid]
    if len(xs) < 2 or any(not (0.0 < x <= 10.0) for x in xs) or any(b <= a for a, b in zip(xs, xs[1:])):
        raise _bad("x_grid", xs, "at least two strictly increasing eps_p/eps_c values in (0, 10]")
    if not (isinstance(req.seeds, int) and 1 <= req.seeds <= 100):
        raise _bad("seeds", req.seeds, "an integer from 1 to 100")
    if "sequential" in req.protocols and (not req.stretch_fractions
                                          or any(not (0.0 < f <= 1.0) for f in req.stretch_fractions)):
        raise _bad("stretch_fractions", list(req.stretch_fractions), "one or more fractions of the stripe-stage "
                   "stretch limit in (0, 1]")
    if not (isinstance(req.wavelengths, int) and 4 <= req.wavelengths <= 64):
        raise _bad("wavelengths", req.wavelengths, "an integer from 4 to 64 (box side in onset wavelengths; "
                   "psi6 and defect densities need several)")
    if not (0.0 < req.tol <= min(b - a for a, b in zip(xs, xs[1:]))):
        raise _bad("tol", req.tol, "an edge tolerance in eps_p/eps_c, > 0 and at most the smallest x_grid step")
    if not (isinstance(req.max_rounds, int) and 0 <= req.max_rounds <= 30):
        raise _bad("max_rounds", req.max_rounds, "an integer from 0 to 30")
    for mu in req.mu_ratios:
        for proto in req.protocols:
            frac = max(req.stretch_fractions) if proto == "sequential" else None
            point_scene(base, float(mu), proto, frac, xs[-1], req.seeds - 1, req.wavelengths)


def onset_of(base, mu: float):
    """The exact onset (:class:`wrinkletk.theory.Onset`) of the base scene's material at ``mu``."""
    from ..theory import onset

    m = base.material
    return onset(mu, m.K_over_mu, base.geometry.depth, m.energy_per)


def stretch_limit(base, mu: float, x: float) -> float:
    """s_max at eps_p = x eps_c (module docstring); <= 0 at or below onset."""
    from ..membrane import film_constants
    from ..theory import homogeneous_state

    m = base.material
    on = onset_of(base, mu)

    def n0(eps):
        return -float(homogeneous_state(eps, mu, m.K_over_mu, energy_per=m.energy_per).P11)

    eps_p = x * on.eps_c
    ebar, nu, _ = film_constants(mu, m.K_over_mu, eps_p, m.energy_per)
    return (n0(eps_p) - n0(on.eps_c)) / (ebar * nu)


def box(base, mu: float, wavelengths: int) -> tuple[float, float]:
    """(Lx, Ly) of the commensurate box (module docstring)."""
    lam = onset_of(base, mu).wavelength
    rows = max(1, round(wavelengths * math.sqrt(3.0) / 2.0))
    return wavelengths * lam, rows * 2.0 * lam / math.sqrt(3.0)


def point_scene(base, mu: float, protocol: str, fraction: float | None, x: float, seed: int, wavelengths: int):
    """(scene, stretch_y) of one map point; at or below onset a sequential point is the one-step one
    (stretch 0).  InputError if the scene is refused (e.g. a stretch_y beyond its range)."""
    from ..sweep import format_override

    on = onset_of(base, mu)
    lx, ly = box(base, mu, wavelengths)
    stretch = 0.0
    if protocol == "sequential":
        stretch = float(fraction) * stretch_limit(base, mu, x)
        if stretch <= 0.0:
            protocol, stretch = "monotonic", 0.0
    sets = {"material.mu_ratio": mu, "loading.protocol": protocol, "loading.eps_p": [x * on.eps_c],
            "loading.stretch_y": stretch, "geometry.Lx": lx, "geometry.Ly": ly, "imperfection.seed": int(seed)}
    try:
        scene = base.with_overrides([format_override(k, v) for k, v in sets.items()])
    except InputError as exc:
        raise InputError(f"design point mu_ratio {mu:g}, {protocol}, eps_p/eps_c {x:g}: {exc}") from None
    return scene, stretch
