"""wrinkletk.design: a design map, the window of eps_p/eps_c where a target pattern is stable.

For a set of modulus ratios, both loading protocols (one-step, sequential with a stretch the
map chooses) and several noise seeds, the reduced model is run on small periodic boxes over a
grid of eps_p/eps_c, refined near the window's edges by bisection; every run goes through the
sweep machinery (:func:`wrinkletk.sweep.run_sweep`: process pool or Dask, journal, resume).
The library half of ``wrinkletk design``: no argv, no printing.  docs/design.md.

Modules, one job each: targets (what counts as the target, a registry), bisect (edges and
windows of a yes/no line), request (the request, its checks, the scene of a point), runner (the
rounds), outputs (CSV rows, recommendation, files), plot (the picture), fe (FE points to mark).

    from wrinkletk.design import Request, run_design, write_outputs
    result = run_design(Request(mu_ratios=(5.0, 10.0)), base_scene(), "map", workers=1)
    write_outputs(result, "map")
"""

from .fe import read_fe_points
from .outputs import CSV_NAME, JSON_NAME, PNG_NAME, write_outputs
from .request import BASE_DEFAULTS, CONTROLLED, PROTOCOLS, Request, check_request, point_scene, stretch_limit
from .runner import DEFINITION, run_design
from .targets import TARGETS, get_target


def base_scene(path=None, overrides=()):
    """The base scene of a map: a scene file (or the defaults) with :data:`BASE_DEFAULTS` where the
    caller's ``overrides`` do not set those keys, then the overrides; InputError for an override
    of a key every point sets itself (:data:`CONTROLLED`)."""
    from ..errors import InputError
    from ..scene import Scene, parse_override

    names = [parse_override(o)[0] + "." + parse_override(o)[1] for o in overrides]
    for n, o in zip(names, overrides):
        if n in CONTROLLED:
            raise InputError(f"{o!r}: {n} is set by the design map for every point ({', '.join(CONTROLLED)}); "
                             "choose the materials, protocols and eps_p/eps_c range of the map instead")
    sets = [d for d in BASE_DEFAULTS if d.split("=")[0] not in names] + list(overrides)
    return Scene.load(path, sets) if path else Scene.default().with_overrides(sets)


__all__ = ["BASE_DEFAULTS", "CONTROLLED", "CSV_NAME", "DEFINITION", "JSON_NAME", "PNG_NAME", "PROTOCOLS",
           "Request", "TARGETS", "base_scene", "check_request", "get_target", "point_scene", "read_fe_points",
           "run_design", "stretch_limit", "write_outputs"]
