"""The ``decpomdp`` command: thin; each subcommand lives in ``decpomdp.commands``.

Every subcommand module defines ``register(subparsers)``, which adds its parser
and sets ``func`` to a function ``(args) -> int``. Errors the library raises on
bad input (:class:`~decpomdp.errors.DecPOMDPError` and its subclasses) and
``OSError`` from files become one line on stderr and exit code 2. Anything else
is a bug in decpomdp: it is shown with its traceback and a request to report
it, exit code 1.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
import traceback

from decpomdp import __version__
from decpomdp.errors import DecPOMDPError

__all__ = ["main", "build_parser", "BUG_REPORT"]

#: The line printed under the traceback of an unexpected error.
BUG_REPORT = (
    "this is a bug in decpomdp (an unexpected error, or bad input it failed to name): "
    "please report it with the command line and the traceback above"
)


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
    except (DecPOMDPError, OSError) as error:
        print(f"decpomdp {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"decpomdp {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception:
        traceback.print_exc(file=sys.stderr)
        print(f"decpomdp {args.command}: internal error: {BUG_REPORT}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
