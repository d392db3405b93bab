"""``wrinkletk scene {defaults,check FILE}``: print the default scene, check a scene file."""

from __future__ import annotations

import sys

from wrinkletk.scene import Scene


def register(sub) -> None:
    p = sub.add_parser("scene", help="print the default scene or check a scene file",
                       description="Scene files: 'defaults' prints a complete commented TOML scene; "
                       "'check FILE' validates a file and prints the resolved scene.")
    ssub = p.add_subparsers(dest="scene_command", metavar="ACTION", required=True)
    d = ssub.add_parser("defaults", help="print the complete default scene as commented TOML")
    d.set_defaults(func=run_defaults)
    c = ssub.add_parser("check", help="validate a scene file and print the resolved scene")
    c.add_argument("file", metavar="SCENE.toml")
    c.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene key before checking (repeatable)")
    c.add_argument("--quiet", action="store_true", help="print nothing on success")
    c.set_defaults(func=run_check)


def run_defaults(args) -> int:
    sys.stdout.write(Scene.default().to_toml())
    return 0


def run_check(args) -> int:
    scene = Scene.load(args.file, args.overrides)
    if not args.quiet:
        print(f"# {args.file}: valid scene; resolved with every default filled in:", file=sys.stderr)
        sys.stdout.write(scene.to_toml(comments=False))
    return 0
