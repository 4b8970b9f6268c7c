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


def command_names() -> list[str]:
    """The subcommands: the public modules of ``decpomdp.commands``, sorted."""
    import decpomdp.commands as commands

    return sorted(m.name for m in pkgutil.iter_modules(commands.__path__)
                  if not m.name.startswith("_"))


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser with every subcommand found in ``decpomdp.commands``.

    ``only``: register that subcommand alone (``main`` does so when the command line names
    one, so that a command imports its own dependencies and no other's: ``decpomdp plan``
    does not load the learners); its parser and help are the same as in the full one.
    """

    parser = argparse.ArgumentParser(
        prog="decpomdp",
        description="Dec-POMDP models, learning (Melo 2008), planning and evaluation.",
    )
    parser.add_argument("--version", action="version", version=f"decpomdp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in command_names():
        if only is None or name == only:
            importlib.import_module(f"decpomdp.commands.{name}").register(sub)
    return parser


def _named_command(argv: list[str]) -> str | None:
    """The subcommand ``argv`` names (its first argument), when it is one."""
    first = argv[0] if argv else None
    return first if first in command_names() else None


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(only=_named_command(argv))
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
