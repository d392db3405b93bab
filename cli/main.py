"""Entry point of the ``wrinkletk`` command (docs/architecture.md, "Command line").

Each subcommand lives in its own module ``cmd_<name>.py`` exposing
``register(subparsers)``, which adds its parser and sets ``func`` to a function
``run(args) -> int``.  Exit codes: 0 success, 2 bad input (:class:`InputError`,
argparse errors), 1 solver failure (:class:`SolverError`) or an operating-system error
while reading or writing (disk full, file too large, permissions): one line, no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from wrinkletk import __version__
from wrinkletk.errors import InputError, SolverError

# Subcommand modules, in the order shown by --help.  A module that is not there
# yet is skipped, so the command line grows with the library.
COMMANDS = ["demo", "theory", "screen", "fe", "analyze", "sweep", "design", "bench", "scene", "validate"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wrinkletk",
        description="Wrinkle patterns of stiff films on soft substrates: onset theory, "
        "spectral screening, 3D finite elements, pattern analysis.",
    )
    parser.add_argument("--version", action="version", version=f"wrinkletk {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"wrinkletk_cli.cmd_{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"wrinkletk_cli.cmd_{name}":
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"wrinkletk {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except SolverError as exc:
        print(f"wrinkletk {args.command}: solver failed: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # disk full, file too large, permissions: writers are atomic, say what failed
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        print(f"wrinkletk {args.command}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"wrinkletk {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
