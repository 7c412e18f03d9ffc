"""The one entry point, ``fomav``: each command lives in :mod:`fomav.commands`."""

from __future__ import annotations

import argparse
import importlib
import sys

from fomav import __version__
from fomav.errors import EXIT_USAGE, UserError

# Command modules, each exposing ``register(subparsers)``; a module's parser sets
# ``func(args) -> int``. Imported lazily-by-name so one broken command cannot
# stop the others from working.
COMMAND_MODULES = (
    "fomav.commands.scenario",
    "fomav.commands.sweep",
    "fomav.commands.tune",
    "fomav.commands.results",
    "fomav.commands.sitl",
    "fomav.commands.sim",
    "fomav.commands.fc",
    "fomav.commands.log",
    "fomav.commands.replay",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fomav", description=__doc__)
    parser.add_argument("--version", action="version", version=f"fomav {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:  # not written yet
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"fomav: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("fomav: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
