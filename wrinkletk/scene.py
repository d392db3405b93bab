"""Scenes: TOML files describing one wrinkling problem, with complete defaults.

A scene has the sections of docs/architecture.md ("Scene file"): ``geometry``, ``material``,
``loading``, ``imperfection``, ``reduced``, ``fe`` and ``output``.  Every key has a
default, a type and an allowed range, listed once in :data:`SCHEMA`; loading a
file fills in the defaults, applies ``--set section.key=value`` overrides and
validates every key.  Unknown keys are an error with a did-you-mean suggestion.
Lengths are in units of the film thickness h.

>>> s = Scene.default().with_overrides(["material.mu_ratio=100"])
>>> s.material.mu_ratio
100.0
"""

from __future__ import annotations

import copy
import difflib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping


from .errors import InputError
from .loadpath import LOAD_PATHS


class SceneError(InputError):
    """A scene key has a bad value (message names the key, the value and what is allowed)."""


@dataclass(frozen=True)
class Key:
    """Specification of one scene key.

    kind: "float", "int", "bool", "str", "float_list" or "float_or_auto".
    lo/hi: bounds (inclusive unless lo_open/hi_open); allow_inf: ``inf`` allowed
    as a value even beyond ``hi``; choices: allowed strings.
    """

    kind: str
    default: Any
    doc: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    allow_inf: bool = False
    choices: tuple[str, ...] | None = None
    increasing: bool = False  # float_list: strictly increasing
    fixed: Any = None  # the only allowed value (e.g. h = 1)


# Section name -> (section docstring, {key: Key}).  Later issues extend the
# reduced/fe/output blocks; keep one block per section.
SCHEMA: dict[str, tuple[str, dict[str, Key]]] = {
    "geometry": (
        "Domain size in units of the film thickness h.",
        {
            "Lx": Key("float", 120.0, "in-plane size along x (units of h)", lo=0.0, lo_open=True),
            "Ly": Key("float", 120.0, "in-plane size along y (units of h)", lo=0.0, lo_open=True),
            "h": Key("float", 1.0, "film thickness; all lengths are in units of h, so h = 1", fixed=1.0),
            "depth": Key(
                "float", math.inf,
                "substrate depth H (units of h); inf = semi-infinite (the FE model then "
                "uses fe.depth_wavelengths)",
                lo=0.0, lo_open=True, allow_inf=True,
            ),
        },
    ),
    "material": (
        "Neo-Hookean film on a neo-Hookean substrate (paper Eq. 1-2).",
        {
            "mu_ratio": Key("float", 10.0, "film/substrate shear modulus ratio mu_f/mu_s", lo=1.0, lo_open=True, hi=1e6),
            "K_over_mu": Key("float", 20.0, "bulk/shear modulus ratio K/mu of both layers (20 -> nu = 0.475; "
                             "the lower bound 1e-3 is nu = -0.998, below it the onset solve underflows)",
                             lo=1e-3, hi=1e6),
            # Default "expanded": the paper's ABAQUS "Expansion" weights the film energy by
            # (1+eps_p)^3; with "reference" the paper's eps_p = 0.13 (Fig. 4, mu_ratio 5) and
            # 0.08 (Fig. 5, mu_ratio 10) would lie below the exact onset (0.160, 0.091).
            "energy_per": Key("str", "expanded",
                              "film energy per unit 'expanded' volume (ABAQUS Expansion, film moduli x "
                              "(1+eps_p)^3; reproduces the paper) or per unit 'reference' volume (paper "
                              "Eq. 1 as written)",
                              choices=("expanded", "reference")),
        },
    ),
    "loading": (
        "Confined isotropic film expansion eps_p (paper Eq. 2).",
        {
            "protocol": Key("str", "monotonic",
                            "'monotonic': eps_p ramp under full confinement; 'sequential': y-stretch "
                            "held during the expansion, then released back to equibiaxial",
                            choices=tuple(LOAD_PATHS)),
            "eps_p": Key("float_list", [0.08],
                         "film expansion values at which snapshots are recorded (the last is final)",
                         lo=0.0, lo_open=True, hi=1.0, increasing=True),
            "stretch_y": Key("float", 0.0,
                             "sequential only: engineering y-stretch of the structure held during the "
                             "expansion (e.g. 0.1 = 10 %), then released", lo=0.0, hi=1.0),
        },
    ),
    "imperfection": (
        "Gaussian white noise on the top-surface height (seeded).",
        {
            "amplitude": Key("float", 0.01, "standard deviation of the noise (units of h)", lo=0.0, hi=1.0),
            "seed": Key("int", 0, "random seed of the noise", lo=0, hi=2**32 - 1),
            "kind": Key("str", "initial",
                        "reduced model: 'initial' (the noise is the initial deflection only) or 'permanent' "
                        "(a stress-free initial shape w0 in the energy, as the FE mesh's geometric "
                        "imperfection; see wrinkletk.reduced.energy)",
                        choices=("initial", "permanent")),
        },
    ),
    "reduced": (
        "Spectral FvK reduced model: resolution and time stepping.",
        {
            "points_per_wavelength": Key("float", 16.0,
                                         "grid points per theory wavelength (FFT-friendly sizes are chosen "
                                         "at or above this; default 16 (issue 3), reached fast by the coarse-to-fine "
                                         "start of reduced.coarse_ppw; see wrinkletk.reduced.model)", lo=2.0, hi=256.0),
            "coarse_ppw": Key("float", 6.0,
                              "coarse-to-fine start: every load stage is first relaxed on a grid of this many "
                              "points per wavelength, prolonged spectrally and finished on the model grid "
                              "(0 or >= points_per_wavelength: off; see wrinkletk.reduced.model)",
                              lo=0.0, hi=256.0),
            "rtol": Key("float", 1e-4,
                        "steady-state tolerance: relative residual |G|/|A w| and relative energy change per step. "
                        "The default 1e-4 converges the pattern label and the wavelength (within 0.3 % of the "
                        "1e-6 state on paper-size boxes, 2.6 % on a 10-wavelength box) but NOT the defect count or "
                        "psi6, which keep annealing (Fig. 3c: 391 defects at 1e-4, 242 at 1e-6 after 15x the steps); "
                        "for defect counts use 1e-6, the protocol of the paper comparisons "
                        "(validation/report/reduced/stopping_rule.md)", lo=0.0, lo_open=True, hi=1.0),
            "max_steps": Key("int", 20000, "maximum number of time steps per load stage", lo=1, hi=10**9),
            "cubic": Key("str", "auto",
                         "symmetry-breaking cubic term: 'auto' (coefficient C3 from wrinkletk.reduced.cubic), "
                         "'off', or 'value' (use reduced.C3)", choices=("auto", "off", "value")),
            "C3": Key("float", 0.2, "cubic coefficient used when reduced.cubic = 'value' "
                      "(E3 = C3 mu_s k_c^2 a1 a2 a3 for a triad; > 0 favours hexagonal dents)",
                      lo=-10.0, hi=10.0),
            "exact_onset": Key("bool", True,
                               "make the linear part consistent with the exact finite-strain onset "
                               "(false: plain FvK with the exact substrate kernel)"),
            "stabilizer": Key("float", 0.5,
                              "implicit stabiliser s of the time stepper (s N0 k^2, N0 the film prestress)", lo=0.0, hi=100.0),
            "accelerate": Key("bool", True,
                              "heavy-ball momentum with adaptive restart (same steady states, energy still "
                              "non-increasing, fewer steps; the path is no longer the gradient flow)"),
            "scheme": Key("str", "lbfgs",
                          "steady-state solver of each load stage: 'lbfgs' (L-BFGS preconditioned by a shifted "
                          "spectral operator, with a second-order check at the stop so that it does not stop on a "
                          "saddle) or 'semi_implicit' (the stabilised semi-implicit gradient flow, momentum per "
                          "reduced.accelerate; it can stop on a saddle at rtol 1e-4).  Same stop rule and fixed "
                          "points, energy non-increasing; lbfgs takes 2x fewer CPU seconds at rtol 1e-4 and 6x at "
                          "1e-6 (wrinkletk.reduced.stepping, validation/report/reduced/schemes.md)",
                          choices=("semi_implicit", "lbfgs")),
            "release_steps": Key("int", 4, "sequential only: steps in which stretch_y is released", lo=1, hi=10**6),
            "threads": Key("int", 0, "FFT threads (0 = auto: 1, fastest on the shared 2-core machine; set 2 on an idle one)", lo=0, hi=1024),
        },
    ),
    "fe": (
        "3D finite-strain neo-Hookean finite elements.",
        {
            "element": Key("str", "hex20", "'hex20' (C3D20, 27 points) or 'hex8' (F-bar, quick runs)",
                           choices=("hex20", "hex8")),
            "film_layers": Key("int", 3, "elements through the film thickness", lo=1, hi=64),
            "elements_per_wavelength": Key("float", 10.0, "in-plane elements per theory wavelength",
                                           lo=2.0, hi=200.0),
            "boundary": Key("str", "rollers", "side walls: 'rollers' or 'periodic'", choices=("rollers", "periodic")),
            "depth_wavelengths": Key("float", 1.5,
                                     "substrate depth in theory wavelengths when geometry.depth = inf "
                                     "(the wrinkle field decays like exp(-2 pi z / lambda): 8e-5 at 1.5)",
                                     lo=0.5, hi=1000.0),
            "rtol": Key("float", 1e-8, "Newton tolerance on the relative residual", lo=0.0, lo_open=True, hi=1.0),
            "grading": Key("float", 1.5, "growth ratio of the substrate layer thickness downwards "
                           "(first layer = film layer thickness)", lo=1.0, hi=3.0),
            "max_aspect": Key("float", 3.0, "largest substrate layer thickness in units of the in-plane "
                              "element size", lo=0.01, hi=100.0),
            "solver": Key("str", "auto", "linear solver: 'direct' (sparse LU), 'amg' (CG + smoothed "
                          "aggregation, rigid-body modes), 'pmg' (CG + p-multigrid Hex20 -> Hex8 + smoothed "
                          "aggregation; hex20 only) or 'auto' (direct below 12000 DOF, else pmg for hex20, "
                          "amg for hex8)",
                          choices=("auto", "direct", "amg", "pmg")),
            "backend": Key("str", "pyamg", "linear-solver backend: 'pyamg' (the scipy / pyamg solvers of "
                           "fe.solver, one process) or 'petsc' (PETSc CG + GAMG with the rigid-body modes, "
                           "one process or `mpirun -n N wrinkletk fe`; fe.solver 'auto' or 'amg'; needs petsc4py "
                           "and mpi4py, see docs/petsc.md)", choices=("pyamg", "petsc")),
            "petsc_pc": Key("str", "gamg", "preconditioner of fe.backend 'petsc': 'gamg' (PETSc smoothed "
                            "aggregation, one process or MPI) or 'pmg' (the p-multigrid of fe.solver 'pmg' as a "
                            "PETSc shell preconditioner; hex20, one process only)", choices=("gamg", "pmg")),
            "stabilize": Key("float", 2e-4, "viscous stabilisation: dissipated-energy fraction (ABAQUS "
                             "default 2e-4); 0 = off", lo=0.0, hi=0.1),
            "max_dissipation_ratio": Key("float", 0.05, "largest allowed dissipated/strain energy ratio "
                                         "(c is halved above it)", lo=0.0, lo_open=True, hi=1.0),
            "max_increment": Key("float", 0.1, "largest load increment as a fraction of the theory eps_c, from 0.8 "
                                 "eps_c on (below it easy increments grow freely: the flat branch is unique there)",
                                 lo=1e-4, hi=10.0),
            "well_posed": Key("bool", True, "cut a stabilised increment after its first linear solve when that "
                              "solve proves K + (c/dt) M* indefinite at the predictor (c/dt below -lambda_min: the "
                              "viscous step is ill posed, docs/physics.md, 'FE model'), instead of after "
                              "Newton's last iteration (validation/report/fe/fe_at_scale.md, section 15)"),
            "smoother": Key("str", "line", "fine-level smoother of the p-multigrid (fe.solver 'pmg'): 'line' "
                            "(Chebyshev of the blocks of whole vertical node lines: iteration counts flat in "
                            "size and modulus ratio) or 'node' (Chebyshev of the 3x3 nodal blocks)",
                            choices=("line", "node")),
            "modified_newton": Key("bool", True, "on an indefinite tangent (past the onset) Newton steps along "
                                   "the modified direction (K + sigma M*)^-1 (-R) with an SPD shift (a descent "
                                   "direction: the iteration goes to a minimum); false: the exact Newton step "
                                   "by shifted MINRES (validation/report/fe/fe_at_scale.md, section 12)"),
            "settle_steps": Key("int", 100, "at most this many pseudo-transient relaxation steps (one linear "
                                "solve each) to a static equilibrium at every snapshot; a snapshot that "
                                "is not static by then is flagged static = false", lo=0, hi=10**6),
            "inertia": Key("bool", False, "count negative eigenvalues of the tangent after every increment "
                           "(direct solver only; reports unstable states exactly)"),
        },
    ),
    "output": (
        "What to compute and write (only what is asked for is computed).",
        {
            "fields": Key("bool", True, "write the top-surface field npz of every snapshot"),
            "plots": Key("bool", True, "write a PNG of every snapshot"),
            "von_mises": Key("bool", False, "also compute the surface von Mises stress"),
            "vtu": Key("bool", False, "FE only: write VTU files for ParaView"),
        },
    ),
}


def _all_keys() -> list[str]:
    return [f"{sec}.{k}" for sec, (_, keys) in SCHEMA.items() for k in keys]


def _suggest(name: str, candidates: Iterable[str]) -> str:
    candidates = list(candidates)
    same_case = [c for c in candidates if c.lower() == name.lower()]
    close = same_case or difflib.get_close_matches(name, candidates, n=1, cutoff=0.5)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _fmt(value: Any) -> str:
    """A value as the user would write it in TOML."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        if math.isnan(value):
            return "nan"
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return repr(value)


def _range_text(spec: Key) -> str:
    if spec.fixed is not None:
        return f"must be {_fmt(spec.fixed)}"
    parts = []
    if spec.lo is not None:
        parts.append(("> " if spec.lo_open else ">= ") + _fmt(spec.lo if spec.kind != "int" else int(spec.lo)))
    if spec.hi is not None:
        parts.append(("< " if spec.hi_open else "<= ") + _fmt(spec.hi if spec.kind != "int" else int(spec.hi)))
    text = " and ".join(parts)
    if spec.allow_inf:
        text = (text + " or inf") if text else "inf"
    return text


def _check_number(name: str, value: Any, spec: Key, shown: Any | None = None) -> float | int:
    shown = value if shown is None else shown
    if spec.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer() and math.isfinite(value):
                value = int(value)
            else:
                raise SceneError(f"{name} = {_fmt(shown)}: must be an integer ({_range_text(spec)})")
    else:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SceneError(f"{name} = {_fmt(shown)}: must be a number ({_range_text(spec)})")
        value = float(value)
        if math.isnan(value):
            raise SceneError(f"{name} = nan: must be a number ({_range_text(spec)})")
        if math.isinf(value):
            if spec.allow_inf and value > 0:
                return value
            allowed = _range_text(spec)
            raise SceneError(f"{name} = {_fmt(shown)}: infinite values are not allowed ({allowed})")
    if spec.fixed is not None and value != spec.fixed:
        raise SceneError(f"{name} = {_fmt(shown)}: {_range_text(spec)}")
    bad = False
    if spec.lo is not None:
        bad |= value <= spec.lo if spec.lo_open else value < spec.lo
    if spec.hi is not None:
        bad |= value >= spec.hi if spec.hi_open else value > spec.hi
    if bad:
        raise SceneError(f"{name} = {_fmt(shown)}: out of range (allowed: {_range_text(spec)})")
    return value


def _check_value(name: str, value: Any, spec: Key) -> Any:
    """Validate and normalise one value against its spec; raise SceneError."""
    if spec.kind in ("float", "int"):
        return _check_number(name, value, spec)
    if spec.kind == "bool":
        if not isinstance(value, bool):
            raise SceneError(f"{name} = {_fmt(value)}: must be true or false")
        return value
    if spec.kind == "str":
        if not isinstance(value, str):
            raise SceneError(f"{name} = {_fmt(value)}: must be one of {', '.join(map(repr, spec.choices))}")
        if spec.choices and value not in spec.choices:
            hint = _suggest(value, spec.choices)
            raise SceneError(
                f"{name} = {_fmt(value)}: must be one of {', '.join(repr(c) for c in spec.choices)}{hint}"
            )
        return value
    if spec.kind == "float_list":
        items = value if isinstance(value, (list, tuple)) else [value]
        if len(items) == 0:
            raise SceneError(f"{name} = []: needs at least one value ({_range_text(spec)})")
        out = []
        for v in items:
            try:
                out.append(float(_check_number(name, v, spec, shown=value)))
            except SceneError as exc:
                raise SceneError(str(exc).replace(": ", f": element {_fmt(v)} ", 1)) from None
        if spec.increasing and any(b <= a for a, b in zip(out, out[1:])):
            raise SceneError(f"{name} = {_fmt(value)}: values must be strictly increasing")
        return out
    raise AssertionError(f"unknown kind {spec.kind}")  # pragma: no cover


class Section:
    """Read-only attribute view of one scene section."""

    __slots__ = ("_name", "_data")

    def __init__(self, name: str, data: Mapping[str, Any]):
        object.__setattr__(self, "_name", name)
        object.__setattr__(self, "_data", dict(data))

    def __getattr__(self, key: str) -> Any:
        try:
            return self._data[key]
        except KeyError:
            raise AttributeError(f"scene section [{self._name}] has no key '{key}'"
                                 f"{_suggest(key, self._data)}") from None

    def __setattr__(self, key: str, value: Any) -> None:
        raise AttributeError("scenes are immutable; use Scene.with_overrides")

    def __repr__(self) -> str:
        return f"Section({self._name!r}, {self._data!r})"


@dataclass(frozen=True)
class Scene:
    """A complete, validated scene.  Build with :meth:`default`, :meth:`load` or :meth:`from_dict`."""

    data: dict[str, dict[str, Any]] = field(repr=True)
    source: str = "<defaults>"

    # -- construction ---------------------------------------------------
    @classmethod
    def default(cls) -> "Scene":
        return cls.from_dict({})

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any], source: str = "<dict>") -> "Scene":
        """Fill defaults into ``raw`` (nested sections) and validate every key."""
        if not isinstance(raw, Mapping):
            raise SceneError(f"{source}: a scene must be a table of sections")
        data: dict[str, dict[str, Any]] = {
            sec: {k: copy.deepcopy(spec.default) for k, spec in keys.items()} for sec, (_, keys) in SCHEMA.items()
        }
        for sec, body in raw.items():
            if sec not in SCHEMA:
                raise SceneError(f"unknown section [{sec}]{_suggest(sec, SCHEMA)}; "
                                 f"allowed sections: {', '.join(SCHEMA)}")
            if not isinstance(body, Mapping):
                raise SceneError(f"{sec} = {_fmt(body)}: must be a table ([{sec}] with keys)")
            keys = SCHEMA[sec][1]
            for k, v in body.items():
                if k not in keys:
                    full = f"{sec}.{k}"
                    hint = _suggest(full, _all_keys()) or _suggest(k, keys)
                    raise SceneError(f"unknown key '{full}'{hint}")
                data[sec][k] = _check_value(f"{sec}.{k}", v, keys[k])
        scene = cls(data=data, source=source)
        scene._check_consistency()
        return scene

    @classmethod
    def load(cls, path: str | Path, overrides: Iterable[str] = ()) -> "Scene":
        """Load a TOML scene file, apply ``section.key=value`` overrides, validate."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise SceneError(f"scene file '{path}' does not exist") from None
        except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
            raise SceneError(f"scene file '{path}' cannot be read: {exc}") from None
        try:
            raw = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise SceneError(f"scene file '{path}' is not valid TOML: {exc}") from None
        raw = _apply_overrides(raw, overrides)
        return cls.from_dict(raw, source=str(path))

    def with_overrides(self, overrides: Iterable[str]) -> "Scene":
        """A new scene with ``section.key=value`` overrides applied (values parsed as TOML)."""
        raw = _apply_overrides(copy.deepcopy(self.data), overrides)
        return Scene.from_dict(raw, source=self.source)

    def replace(self, **values: Any) -> "Scene":
        """A new scene with keys given as ``section__key=value`` (Python-side overrides)."""
        raw = copy.deepcopy(self.data)
        for name, v in values.items():
            sec, _, key = name.partition("__")
            raw.setdefault(sec, {})[key] = v
        return Scene.from_dict(raw, source=self.source)

    # -- access ---------------------------------------------------------
    def __getattr__(self, sec: str) -> Section:
        if sec in SCHEMA:
            return Section(sec, self.data[sec])
        raise AttributeError(f"scene has no section '{sec}'{_suggest(sec, SCHEMA)}")

    def get(self, dotted: str) -> Any:
        sec, _, key = dotted.partition(".")
        if sec not in SCHEMA or key not in SCHEMA[sec][1]:
            raise SceneError(f"unknown key '{dotted}'{_suggest(dotted, _all_keys())}")
        return self.data[sec][key]

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Plain nested dict (JSON-safe except for inf, which json writes as Infinity)."""
        return copy.deepcopy(self.data)

    def with_section_defaults(self, section: str) -> "Scene":
        """This scene with ``section`` at today's defaults (e.g. the reduced section of a stored FE
        run's scene, which the FE model does not read and may predate a change of a default)."""
        if section not in SCHEMA:
            raise SceneError(f"unknown section '{section}'{_suggest(section, SCHEMA)}")
        d = self.to_dict()
        d[section] = {}
        return Scene.from_dict(d, source=self.source)

    def inputs(self, model: str) -> dict[str, dict[str, Any]]:
        """:meth:`to_dict` restricted to the sections ``model`` reads (:func:`model_inputs`)."""
        return model_inputs(self.to_dict(), model)

    def to_toml(self, comments: bool = True) -> str:
        """The scene as TOML; loads back to an identical scene."""
        lines = []
        if comments:
            lines += [
                "# wrinkletk scene (lengths in units of the film thickness h, stresses in units of mu_s).",
                "# Every key is optional: missing keys take the defaults shown here.",
                "",
            ]
        for sec, (doc, keys) in SCHEMA.items():
            if comments:
                lines.append(f"# {doc}")
            lines.append(f"[{sec}]")
            for k, spec in keys.items():
                value = self.data[sec][k]
                line = f"{k} = {_fmt(value)}"
                if comments:
                    allowed = ""
                    if spec.choices:
                        allowed = "; one of " + ", ".join(f'"{c}"' for c in spec.choices)
                    elif spec.kind in ("float", "int", "float_list") and spec.fixed is None:
                        allowed = f"; {_range_text(spec)}" if _range_text(spec) else ""
                    line = f"{line:<36} # {spec.doc}{allowed}"
                lines.append(line)
            lines.append("")
        return "\n".join(lines)

    # -- cross-key rules ------------------------------------------------
    def _check_consistency(self) -> None:
        lo = self.data["loading"]
        msg = LOAD_PATHS[lo["protocol"]].check(lo["eps_p"], lo["stretch_y"], fmt=_fmt)
        if msg is not None:
            raise SceneError(msg)


# the sections each model reads; the other model's own section is not among them
MODEL_SECTIONS = {"fe": tuple(sec for sec in SCHEMA if sec != "reduced"),
                  "reduced": tuple(sec for sec in SCHEMA if sec != "fe")}


def model_inputs(scene_dict: Mapping[str, Any], model: str) -> dict[str, Any]:
    """The sections of a scene dict that ``model`` ("fe" or "reduced") reads (:data:`MODEL_SECTIONS`).
    A resumed run and a cached result are compared on these only, so that a key of the other model
    (e.g. a changed default of ``reduced.scheme``) does not make an FE checkpoint unusable."""
    if model not in MODEL_SECTIONS:
        raise ValueError(f"model {model!r}: must be one of {', '.join(MODEL_SECTIONS)}")
    return {sec: v for sec, v in scene_dict.items() if sec in MODEL_SECTIONS[model]}


def parse_override(text: str) -> tuple[str, str, Any]:
    """Split ``section.key=value``; the value is parsed as TOML, else taken as a string."""
    name, sep, raw = text.partition("=")
    name = name.strip()
    if not sep or "." not in name:
        raise SceneError(f"--set {text!r}: expected section.key=value (e.g. material.mu_ratio=100)")
    sec, _, key = name.partition(".")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return sec, key, value


def _apply_overrides(raw: dict, overrides: Iterable[str]) -> dict:
    for text in overrides:
        sec, key, value = parse_override(text)
        if sec not in SCHEMA:
            raise SceneError(f"--set {text!r}: unknown section '{sec}'{_suggest(sec + '.' + key, _all_keys())}")
        if key not in SCHEMA[sec][1]:
            raise SceneError(f"--set {text!r}: unknown key '{sec}.{key}'{_suggest(sec + '.' + key, _all_keys())}")
        raw.setdefault(sec, {})[key] = value
    return raw


def check_key(dotted: str, value: Any) -> Any:
    """Validate one value against the schema of ``section.key``; return it normalised."""
    sec, _, key = dotted.partition(".")
    if sec not in SCHEMA or key not in SCHEMA[sec][1]:
        raise SceneError(f"unknown key '{dotted}'{_suggest(dotted, _all_keys())}")
    return _check_value(dotted, value, SCHEMA[sec][1][key])
