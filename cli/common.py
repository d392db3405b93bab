"""Small helpers shared by the subcommands: JSON on stdout, scene options, output-folder checks."""

from __future__ import annotations

import json
import math
import os
import sys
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
    if not os.access(existing, os.W_OK | os.X_OK):
        where = "folder" if existing == out.absolute() else f"parent folder {str(existing)!r}"
        raise InputError(f"{option} = {text!r}: no permission to write into the {where}")
    if resume:
        if resume_file and not (out / resume_file).is_file():
            raise InputError(f"--resume: no {resume_file} in {text!r}")
    elif out.is_dir() and any(out.iterdir()):
        raise InputError(f"{option} = {text!r}: folder is not empty (use a new folder"
                         + (", or --resume)" if resume_file else "; nothing is overwritten)"))
    return out
