"""Shared pieces of the subcommands: their parsers, problem arguments, JSON output, config options.

``add_command`` adds a subcommand's parser: its line in ``decpomdp --help``, the paragraph
atop its own ``--help`` and the function that runs it.

``add_config_options`` builds argparse options from a config dataclass (one
``--field-name`` per field, its help from the field's ``doc`` metadata), and
``config_from_args`` builds the dataclass back, so the CLI and the Python API
never drift.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import typing
from collections.abc import Callable
from typing import Any

from decpomdp._json import to_jsonable

__all__ = [
    "add_command",
    "add_problem_argument",
    "add_config_options",
    "config_from_args",
    "print_json",
    "to_jsonable",
    "positive_int",
    "non_negative_int",
    "probability",
    "use_progress",
]


def add_command(
    sub: argparse._SubParsersAction,
    name: str,
    run: Callable[[argparse.Namespace], int],
    help: str,
    description: str,
) -> argparse.ArgumentParser:
    """The parser of subcommand ``name``, which runs ``run(args)`` (its exit code).

    ``help`` is the command's line in ``decpomdp --help`` (and in README's table);
    ``description`` is the paragraph atop ``decpomdp NAME --help``, written as prose across
    lines: its runs of whitespace become single spaces (argparse refills it anyway).
    """
    parser = sub.add_parser(name, help=help, description=" ".join(description.split()))
    parser.set_defaults(func=run)
    return parser


def add_problem_argument(parser: argparse.ArgumentParser) -> None:
    """The positional PROBLEM: a bundled name or a path to a model file."""
    parser.add_argument(
        "problem",
        metavar="PROBLEM",
        help="bundled problem name (see `decpomdp info --list`) or path to a "
        ".dpomdp, .dpomdp.gz or .toi-dpomdp file",
    )


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text}")
    return value


def non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text}")
    return value


def probability(text: str) -> float:
    """argparse type: a number in [0, 1]."""
    value = float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text}")
    return value


def use_progress(quiet: bool) -> bool:
    """Show progress bars unless ``--quiet`` or stderr is not a terminal."""
    return not quiet and sys.stderr.isatty()


def print_json(obj: Any) -> None:
    """Print one JSON object on stdout."""
    print(json.dumps(to_jsonable(obj), indent=2, sort_keys=False))


def _option(name: str) -> str:
    return "--" + name.replace("_", "-")


def add_config_options(
    parser: argparse.ArgumentParser, cls: type, exclude: tuple[str, ...] = ()
) -> None:
    """Add one option per field of dataclass ``cls`` (default ``None`` = the dataclass default).

    A field's help comes from ``field(metadata={"doc": ...})``; ``Literal`` fields
    get ``choices``, ``bool`` fields a ``--name/--no-name`` pair.
    """
    hints = typing.get_type_hints(cls)
    group = parser.add_argument_group(f"{cls.__name__} options")
    for f in dataclasses.fields(cls):
        if f.name in exclude or not f.init:
            continue
        hint = hints[f.name]
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc,operator]
        doc = f.metadata.get("doc", "")
        # argparse expands %-formats in help: a literal % in a field's doc must be doubled
        help_text = f"{doc} (default: {default})".replace("%", "%%")
        origin = typing.get_origin(hint)
        if hint is bool:
            group.add_argument(
                _option(f.name),
                dest=f.name,
                action=argparse.BooleanOptionalAction,
                default=None,
                help=help_text,
            )
        elif origin is typing.Literal:
            group.add_argument(
                _option(f.name),
                dest=f.name,
                choices=typing.get_args(hint),
                default=None,
                help=help_text,
            )
        else:
            base = hint
            if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
                args = [a for a in typing.get_args(hint) if a is not type(None)]
                base = args[0]
            group.add_argument(
                _option(f.name),
                dest=f.name,
                type=base,
                default=None,
                metavar=base.__name__.upper(),
                help=help_text,
            )


def config_from_args(cls: type, args: argparse.Namespace, **overrides: Any) -> Any:
    """Instantiate ``cls`` from parsed options: ``None`` keeps the dataclass default."""
    values = {
        f.name: getattr(args, f.name)
        for f in dataclasses.fields(cls)
        if f.init and getattr(args, f.name, None) is not None
    }
    values.update({k: v for k, v in overrides.items() if v is not None})
    return cls(**values)


#: Something being built at least this large is announced on stderr (unless --quiet).
LARGE_BUILD = 256 * 2**20


class PlannerProgress:
    """A planner's ``progress`` reports on stderr: a tqdm status line (on a terminal, without
    ``--quiet``) and, even off a terminal, one line for anything large being built.

    Reports are dicts: ``{"building": what, "text": ..., "bytes": ...}`` says what is being
    built (a large one gets a line of its own, ``"<command>: <text>"``); ``"done"`` moves the
    bar; every other key is shown beside it.
    """

    def __init__(self, command: str, desc: str, quiet: bool, bar: bool | None = None):
        self.command, self.quiet, self.bar = command, quiet, None
        if use_progress(quiet) if bar is None else bar:
            from tqdm import tqdm

            self.bar = tqdm(desc=desc, leave=False, dynamic_ncols=True)

    def update(self, info: dict[str, Any]) -> None:
        """Show one report."""
        if "building" in info:
            self._building(info)
            return
        if self.bar is None:
            return
        if "done" in info:
            self.bar.n = info["done"]
        self.bar.set_postfix(
            {k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in info.items()
             if k != "done"},
            refresh=True,
        )

    def _building(self, info: dict[str, Any]) -> None:
        text = str(info.get("text") or info["building"])
        if int(info.get("bytes") or 0) >= LARGE_BUILD and not self.quiet:
            line = f"{self.command}: {text}"
            if self.bar is not None:
                self.bar.write(line, file=sys.stderr)
            else:
                print(line, file=sys.stderr, flush=True)
        if self.bar is not None:
            self.bar.set_postfix_str(text, refresh=True)

    def close(self) -> None:
        """Remove the bar (it is not left on the terminal)."""
        if self.bar is not None:
            self.bar.close()
