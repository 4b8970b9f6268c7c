"""The ``decpomdp`` command: thin; each subcommand lives in ``decpomdp.commands``.

Every subcommand module defines ``register(subparsers)``, which adds its parser
and sets ``func`` to a function ``(args) -> int``. Errors the library raises on
bad input become one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from decpomdp import __version__
from decpomdp.errors import DecPOMDPError

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand found in ``decpomdp.commands``."""
    import decpomdp.commands as commands

    parser = argparse.ArgumentParser(
        prog="decpomdp",
        description="Dec-POMDP models, learning (Melo 2008), planning and evaluation.",
    )
    parser.add_argument("--version", action="version", version=f"decpomdp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if not info.name.startswith("_"):
            importlib.import_module(f"decpomdp.commands.{info.name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (DecPOMDPError, ValueError, OSError) as error:
        print(f"decpomdp {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"decpomdp {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
