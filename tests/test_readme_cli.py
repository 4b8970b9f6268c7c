"""README.md's command-line table is the one the parsers give (scripts/cli_table.py).

A new subcommand or option without its README line fails here; `python scripts/cli_table.py
--write` rewrites the table.
"""

from __future__ import annotations

import argparse
import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "cli_table.py"


def _load_script():
    # scripts/ is not a package: load the generator from its file, as `python scripts/...` runs it
    spec = importlib.util.spec_from_file_location("cli_table", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


cli_table = _load_script()


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_readme_table_equals_the_parsers():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert cli_table.readme_table(readme) == cli_table.cli_table(), (
        "README.md's CLI table is out of date: run python scripts/cli_table.py --write"
    )


def test_every_subcommand_and_option_is_in_the_table():
    from decpomdp.cli import build_parser

    table = cli_table.cli_table()
    rows = table.splitlines()[2:]
    for name, sub in _subparsers(build_parser()).items():
        mine = "\n".join(r for r in rows if r.startswith(f"| `decpomdp {name} ")
                         or r.startswith(f"| `decpomdp {name}` "))
        assert mine, f"no row for decpomdp {name}"
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            for flag in action.option_strings:
                assert flag in mine, f"decpomdp {name} {flag} is missing from the table"
            if not action.option_strings:
                assert str(action.metavar or action.dest.upper()) in mine


def test_synopsis_forms():
    parser = argparse.ArgumentParser(prog="tool")
    sub = parser.add_subparsers()
    p = sub.add_parser("run", help="run it | fast")
    p.add_argument("problem", metavar="PROBLEM")
    p.add_argument("extra", nargs="?")
    p.add_argument("--horizon", type=int, required=True)
    p.add_argument("--engine", choices=("a", "b"))
    p.add_argument("--flag", action="store_true")
    p.add_argument("--hidden", help=argparse.SUPPRESS)
    group = p.add_argument_group("Thing options")
    group.add_argument("--beta", metavar="FLOAT")
    group.add_argument("--greedy", action=argparse.BooleanOptionalAction)
    other = p.add_argument_group("more", "what more does")
    other.add_argument("--size", metavar="N")
    assert cli_table.cli_table(parser).splitlines() == [
        "| command | what it does |",
        "|---|---|",
        "| `tool run PROBLEM [EXTRA] --horizon HORIZON [--engine a\\|b] [--flag]` | "
        "run it \\| fast |",
        "| `tool run` continued: `[--beta FLOAT] [--greedy\\|--no-greedy]` | "
        "one flag per `Thing` field |",
        "| `tool run` continued: `[--size N]` | what more does |",
    ]


def test_write_and_check(tmp_path, monkeypatch, capsys):
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{cli_table.START}\nstale\n{cli_table.END}\noutro\n",
                      encoding="utf-8")
    monkeypatch.setattr(cli_table, "README", readme)
    assert cli_table.main(["--check"]) == 1
    assert cli_table.main(["--write"]) == 0
    text = readme.read_text(encoding="utf-8")
    assert text.startswith(f"intro\n{cli_table.START}\n| command |")
    assert text.endswith(f"{cli_table.END}\noutro\n")
    assert cli_table.main(["--check"]) == 0
    assert cli_table.main(["--write"]) == 0 and readme.read_text(encoding="utf-8") == text
    capsys.readouterr()


def test_missing_markers():
    with pytest.raises(ValueError, match="markers"):
        cli_table.replace_table("no markers here", "| t |\n")
    with pytest.raises(ValueError, match="markers"):
        cli_table.readme_table(f"only {cli_table.START}")


def test_readme_links_resolve():
    # README.md is outside the docs site, so `mkdocs build --strict` does not check its links
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    anchors = set(cli_table.spec_anchors().values())
    links = re.findall(r"\]\(([^)#\s]+)(?:#([^)\s]+))?\)", readme)
    assert links
    for target, anchor in links:
        if "://" in target:
            continue
        assert (ROOT / target).exists(), f"README links to a missing {target}"
        if target == "docs/spec.md" and anchor:
            assert anchor in anchors, f"README links to a missing section #{anchor} of the SPEC"


def test_readme_spec_citations_are_links():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    prose = re.sub(r"(?ms)^```.*?^```", "", readme)  # code blocks cannot hold links
    prose = re.sub(r"\[SPEC [^\]]*\]\(docs/spec\.md#[^)]*\)", "", prose)
    assert not re.findall(r".{0,30}SPEC \d+.{0,30}", prose)


def test_anchors_match_markdown():
    toc = pytest.importorskip("markdown.extensions.toc")
    text = cli_table.SPEC.read_text(encoding="utf-8")
    headings = [line[3:].strip() for line in text.splitlines() if re.match(r"## \d+\. ", line)]
    assert sorted(cli_table.spec_anchors().values()) == sorted(
        toc.slugify(h, "-") for h in headings
    )
