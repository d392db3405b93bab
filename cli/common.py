"""Small helpers shared by the subcommands: JSON on stdout, scene options."""

from __future__ import annotations

import json
import math
import sys
from typing import Any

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
