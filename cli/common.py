"""Small helpers shared by the subcommands: JSON on stdout, scene options, output-folder checks."""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from wrinkletk.errors import InputError
from wrinkletk.scene import Scene


def _json_safe(obj: Any) -> Any:
    """Replace non-finite floats by the strings "inf"/"-inf"/"nan" (strict JSON)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return "nan" if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    return obj


def dumps(obj: Any) -> str:
    """Strict JSON text (infinite depth becomes the string "inf")."""
    return json.dumps(_json_safe(obj), indent=2, allow_nan=False)


def print_json(obj: Any) -> None:
    """Print one JSON object on stdout and nothing else."""
    sys.stdout.write(dumps(obj) + "\n")
    sys.stdout.flush()


def number_text(v, fmt: str) -> str:
    return "n/a" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def steps_text(snap: dict) -> str | None:
    """The relaxation steps of a reduced snapshot: on the grid, and on the coarse grid first if any."""
    if snap.get("steps") is None:
        return None
    c = snap.get("coarse") or {}
    return f"{snap['steps']} steps" + (f" after {c['steps']} on the coarse {c['grid'][0]} x {c['grid'][1]} grid"
                                       if c.get("steps") else "")


def print_summary(summary: dict, out=None) -> None:
    """The human summary of a model run on stdout (``screen``, ``fe``): one line per snapshot, then the
    runtime and the written paths."""
    for s in summary["snapshots"]:
        how = ", ".join(x for x in (s.get("stop"), steps_text(s), None if s.get("static", True) else "not static") if x)
        print(f"eps_p = {number_text(s.get('eps_p'), '.5g')}  stretch_y = {number_text(s.get('stretch_y'), 'g')}  "
              f"energy = {number_text(s.get('energy'), '.4g')}  rms = {number_text(s.get('amplitude_rms'), '.3g')} h  "
              f"wavelength = {number_text(s.get('wavelength'), '.4g')} h  pattern = {s.get('pattern')}"
              + (f"  ({how})" if how else ""))
    line = f"runtime {number_text(summary.get('runtime_s'), '.1f')} s"
    parts = []
    if summary.get("relax_s") is not None:
        parts.append(f"relaxation {summary['relax_s']:.1f} s, the rest set-up, analysis and files")
    mesh = summary.get("mesh") or {}
    if mesh.get("dof") is not None:
        parts.append(f"{mesh['dof']:,} unknowns" + (f" of {mesh['node_dof']:,} mesh-node DOF (periodic images share "
                                                    "their node's)" if mesh.get("node_dof") else ""))
    if parts:
        line += f" ({'; '.join(parts)})"
    if out is not None:
        files = [str(f) for f in summary.get("files", [])]
        line += f"; wrote {Path(out) / 'summary.json'}" + (f" and {len(files)} files in {out}" if files else "")
    print(line)
    sys.stdout.flush()


def add_scene_arguments(parser) -> None:
    """SCENE.toml (optional: built-in default) and repeated --set section.key=value."""
    parser.add_argument("scene", nargs="?", metavar="SCENE.toml",
                        help="scene file (default: the built-in default scene)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a scene key, e.g. --set material.mu_ratio=100 (repeatable)")


def scene_from_args(args) -> Scene:
    if args.scene:
        return Scene.load(args.scene, args.overrides)
    return Scene.default().with_overrides(args.overrides)


def check_out(path, option: str = "--out", resume: bool = False, resume_file: str | None = None) -> Path:
    """Check an output folder before any work; returns it as a Path (nothing is created).

    Refused (InputError, exit 2): an empty name; a path that exists and is not a folder; a path
    under an existing file; a place where this user cannot create or write the folder; a folder
    that is not empty (unless ``resume``); with ``resume`` and ``resume_file``, a folder without that
    file.  A new folder is created only later, by the command, when its checks have passed.
    """
    text = "" if path is None else str(path)
    if not text.strip():
        raise InputError(f"{option} = {text!r}: an empty folder name; give the name of a new folder")
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise InputError(f"{option} = {text!r}: exists and is not a folder; give a new folder name")
    existing = out.absolute()
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise InputError(f"{option} = {text!r}: {str(existing)!r} is a file, so no folder can be made under it")
    try:  # can this user create a folder there?  (a probe, removed at once: os.access is blind for root)
        os.rmdir(tempfile.mkdtemp(prefix=".wrinkletk-probe-", dir=existing))
    except OSError as exc:
        where = "folder" if existing == out.absolute() else f"parent folder {str(existing)!r}"
        raise InputError(f"{option} = {text!r}: cannot write into the {where} ({exc.strerror or exc})") from None
    if resume:
        if resume_file and not (out / resume_file).is_file():
            raise InputError(f"--resume: no {resume_file} in {text!r}")
    elif out.is_dir() and any(out.iterdir()):
        raise InputError(f"{option} = {text!r}: folder is not empty (use a new folder"
                         + (", or --resume)" if resume_file else "; nothing is overwritten)"))
    return out


MIN_SIDE = 1e-3  # shortest box side (units of h) that a grid spacing of a model can still divide


def check_box(scene) -> list[str]:
    """Refuse a box that cannot hold one theory wavelength along its longer side (its result would be
    'flat', or a label, for a box that has no room for a wrinkle); returns the warnings of a box that
    holds fewer than two wavelengths along a side (printed on stderr by :func:`warn_box`)."""
    from wrinkletk.theory import onset_for_scene

    g = scene.geometry
    Lx, Ly = float(g.Lx), float(g.Ly)
    for name, L in (("Lx", Lx), ("Ly", Ly)):
        if L < MIN_SIDE:
            raise InputError(f"geometry.{name} = {L:g}: shorter than {MIN_SIDE:g} h; no grid or mesh resolves it "
                             "(lengths are in units of the film thickness h)")
    lam = onset_for_scene(scene).wavelength
    if max(Lx, Ly) < lam:
        raise InputError(f"geometry.Lx = {Lx:g}, geometry.Ly = {Ly:g}: the box cannot hold one wrinkle "
                         f"wavelength ({lam:.4g} h at onset for mu_ratio {scene.material.mu_ratio:g}); make the "
                         f"longer side at least {lam:.4g} h (several wavelengths for a pattern)")
    from wrinkletk.results import small_box

    return small_box(Lx, Ly, lam)[0]


def warn_box(scene, prog: str) -> None:
    """:func:`check_box`, its warnings on stderr (one line each)."""
    for note in check_box(scene):
        print(f"{prog}: warning: {note}", file=sys.stderr, flush=True)
