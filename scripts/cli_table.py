"""The README's command-line table, generated from the argparse parsers.

The table lists every subcommand of ``decpomdp`` with every option it takes, read from
the parser that :func:`decpomdp.cli.build_parser` builds (the one ``decpomdp --help``
prints), so the README cannot fall behind the code: ``tests/test_readme_cli.py``
checks that the README's table equals :func:`cli_table`.

Usage::

    python scripts/cli_table.py            # print the table
    python scripts/cli_table.py --write    # rewrite it in README.md, between the markers
    python scripts/cli_table.py --check    # exit 1 if README.md's table is out of date

One row per subcommand: its positional arguments and its general options, and the
parser's one-line help. Each further argument group of a subcommand (the
``LearnerConfig`` fields of ``learn``, the ``ProtocolConfig`` fields of ``reproduce``, ...)
gets a row of its own below it, so that no row is hundreds of characters long.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from decpomdp import _blocks

#: The lines between which README.md holds the generated table.
START, END = _blocks.markers("cli-table")

README = Path(__file__).resolve().parent.parent / "README.md"
#: The SPEC page whose sections the "SPEC n" citations of the help texts link to.
SPEC = README.parent / "docs" / "spec.md"


def spec_anchors(spec: Path = SPEC) -> dict[str, str]:
    """``{"10": "10-planners-one-vocabulary", ...}``: each numbered section's heading id.

    The ids are those MkDocs (Python-Markdown's ``toc``) and GitHub give a heading:
    lowercase, punctuation dropped, spaces to dashes. Empty when the page is missing.
    """
    if not spec.is_file():
        return {}
    anchors = {}
    for line in spec.read_text(encoding="utf-8").splitlines():
        match = re.match(r"##\s+(\d+)\.\s", line)
        if match:
            slug = re.sub(r"[^\w\s-]", "", line[2:].strip().lower())
            anchors[match.group(1)] = re.sub(r"[-\s]+", "-", slug).strip("-")
    return anchors


def _link_spec(text: str, anchors: dict[str, str]) -> str:
    # "SPEC 9" in a help text becomes a link to its section, like every citation in README
    def link(match: re.Match) -> str:
        anchor = anchors.get(match.group(1))
        return f"[{match.group(0)}](docs/spec.md#{anchor})" if anchor else match.group(0)

    return re.sub(r"SPEC (\d+)(?:-\d+)?", link, text)


def _escape(text: str) -> str:
    # A "|" ends a Markdown table cell even inside a code span; "\|" does not.
    return text.replace("|", "\\|")


def _value(action: argparse.Action, formatter: argparse.HelpFormatter, default: str) -> str:
    """The placeholder of an action's value, as in ``--help`` but with choices as ``a|b``."""
    if action.metavar is None and action.choices is not None:
        return "|".join(str(choice) for choice in action.choices)
    return formatter._format_args(action, default)  # argparse's own nargs rendering


def _usage(action: argparse.Action, formatter: argparse.HelpFormatter) -> str:
    """One argument as the synopsis shows it: ``PROBLEM``, ``[FILE]``, ``[--steps STEPS]``."""
    if not action.option_strings:
        text = _value(action, formatter, action.dest.upper())
        # nargs="?" and "*" already come bracketed from argparse
        return text
    if isinstance(action, argparse.BooleanOptionalAction):
        text = "|".join(action.option_strings)
    elif action.nargs == 0:
        text = action.option_strings[-1]
    else:
        default = action.dest.upper()
        text = f"{action.option_strings[-1]} {_value(action, formatter, default)}"
    return text if action.required else f"[{text}]"


def _subcommands(parser: argparse.ArgumentParser) -> list[tuple[str, str, argparse.ArgumentParser]]:
    """``(name, one-line help, parser)`` of every subcommand, in alphabetical order."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {choice.dest: choice.help or "" for choice in action._choices_actions}
            return sorted((name, helps.get(name, ""), sub) for name, sub in action.choices.items())
    raise ValueError("the parser has no subcommands")


def _shown(group: argparse._ArgumentGroup) -> list[argparse.Action]:
    return [a for a in group._group_actions
            if not isinstance(a, argparse._HelpAction) and a.help != argparse.SUPPRESS]


def _group_summary(group: argparse._ArgumentGroup) -> str:
    """What a group's row says: its description, else its title.

    ``add_config_options`` (decpomdp.commands._common) titles a group of one flag per
    dataclass field ``"<Class> options"``; that reads better as what it is.
    """
    if group.description:
        return group.description
    title = group.title or ""
    stem, _, suffix = title.rpartition(" ")
    if suffix == "options" and stem.isidentifier():
        return f"one flag per `{stem}` field"
    return title


def cli_table(parser: argparse.ArgumentParser | None = None) -> str:
    """The Markdown table of every subcommand and option of ``parser`` (default: decpomdp's).

    Returns
    -------
    table : the lines of the table, ending with a newline, without the markers.
    """
    if parser is None:
        from decpomdp.cli import build_parser

        parser = build_parser()
    prog = parser.prog
    anchors = spec_anchors()
    rows = ["| command | what it does |", "|---|---|"]
    for name, help_text, sub in _subcommands(parser):
        formatter = sub._get_formatter()
        groups = [g for g in sub._action_groups if _shown(g)]
        general = [g for g in groups if g.title in ("positional arguments", "options")]
        # positionals first, as one types them: decpomdp plan PROBLEM [--horizon ...]
        main = [a for g in general for a in _shown(g) if not a.option_strings]
        main += [a for g in general for a in _shown(g) if a.option_strings]
        synopsis = " ".join([prog, name] + [_usage(a, formatter) for a in main])
        rows.append(f"| `{_escape(synopsis)}` | {_link_spec(_escape(help_text), anchors)} |")
        for group in groups:
            if group in general:
                continue
            options = " ".join(_usage(a, formatter) for a in _shown(group))
            rows.append(f"| `{prog} {name}` continued: `{_escape(options)}` | "
                        f"{_link_spec(_escape(_group_summary(group)), anchors)} |")
    return "\n".join(rows) + "\n"


def replace_table(text: str, table: str) -> str:
    """``text`` with the part between :data:`START` and :data:`END` replaced by ``table``."""
    return _blocks.replace_block(text, "cli-table", table, where="README.md")


def readme_table(text: str) -> str:
    """The table between the markers of ``text`` (what :func:`cli_table` must equal)."""
    return _blocks.block(text, "cli-table", where="README.md") + "\n"


def main(argv: list[str] | None = None) -> int:
    cli = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    what = cli.add_mutually_exclusive_group()
    what.add_argument("--write", action="store_true", help="rewrite the table in README.md")
    what.add_argument("--check", action="store_true",
                      help="exit 1 when README.md's table differs from the parsers'")
    args = cli.parse_args(argv)
    table = cli_table()
    if args.write:
        text = README.read_text(encoding="utf-8")
        new = replace_table(text, table)
        if new != text:
            README.write_text(new, encoding="utf-8")
        print(f"{README}: CLI table {'rewritten' if new != text else 'already up to date'}")
        return 0
    if args.check:
        same = readme_table(README.read_text(encoding="utf-8")) == table
        if not same:
            print(f"{README}: the CLI table is out of date: run python scripts/cli_table.py "
                  "--write", file=sys.stderr)
        return 0 if same else 1
    sys.stdout.write(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
