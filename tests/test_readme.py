"""README.md's shape: short, the two commands first, an example early, no work-log talk.

The README opens with its title and, at once, the two commands (``make reproduce``,
``make test``), whose targets exist in the Makefile and are what CI runs; its first
Python block (executed by tests/test_docs_examples.py) comes within the first 40 lines;
it has at most 150 lines. The README and the pages written for a newcomer document the
software, not its history: no line names an issue, a session, a round or a run stopped
by hand.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: The pages held to the no-history rule here (the other pages have their own tests).
PAGES = ("README.md", "docs/extending.md", "docs/results.md")
HISTORY = re.compile(r"issue [0-9]+|session|round [0-9]+|stopped by hand", re.IGNORECASE)


def _lines() -> list[str]:
    return README.read_text(encoding="utf-8").splitlines()


def test_at_most_150_lines():
    assert len(_lines()) <= 150, f"README.md has {len(_lines())} lines"


def test_it_opens_with_the_title_and_the_two_commands():
    lines = _lines()
    assert lines[0] == "# decpomdp"
    fence = [line for line in lines[1:] if line.strip()][:4]
    assert fence == ["```", "make reproduce", "make test", "```"]


def test_the_two_commands_are_the_makefile_and_ci():
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    assert re.search(r"^reproduce: \$\(STAMP\)\n\t\$\(BIN\)/decpomdp reproduce \$\(ARGS\)$",
                     makefile, re.MULTILINE)
    assert re.search(r"^test: \$\(STAMP\)\n\t\$\(BIN\)/python -m pytest", makefile, re.MULTILINE)
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert re.search(r"^make test$", ci, re.MULTILINE)


def test_the_first_python_block_is_within_the_first_40_lines():
    first = next(i for i, line in enumerate(_lines(), 1) if line.strip() == "```python")
    assert first <= 40, f"README's first ```python block opens at line {first}"


def test_one_example_of_15_to_25_lines():
    text = README.read_text(encoding="utf-8")
    blocks = re.findall(r"^```python\n(.*?)^```$", text, re.MULTILINE | re.DOTALL)
    assert len(blocks) == 1
    assert 15 <= len(blocks[0].splitlines()) <= 25


def test_one_paragraph_before_install():
    text = README.read_text(encoding="utf-8")
    intro = text.split("```\n", 2)[2].split("\n## ", 1)[0]
    paragraphs = [p for p in intro.split("\n\n") if p.strip()]
    assert len(paragraphs) == 1 and "F. S. Melo" in intro and "ECAI 2008" in intro


def test_its_extras_are_pyprojects():
    import tomllib

    extras = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
                 ["optional-dependencies"])
    named = set(re.findall(r"pip install -e '\.\[([a-z,]+)\]'", README.read_text()))
    named = {extra for group in named for extra in group.split(",")}
    assert named == extras


@pytest.mark.parametrize("page", PAGES)
def test_no_line_is_work_log_talk(page):
    found = [line for line in (ROOT / page).read_text(encoding="utf-8").splitlines()
             if HISTORY.search(line)]
    assert not found, f"{page}: {found}"


def test_the_reproductions_defaults_are_the_protocols():
    from decpomdp.evaluation.report import ProtocolConfig

    config = ProtocolConfig()
    text = " ".join(README.read_text(encoding="utf-8").split())
    assert (f"at its default settings, {config.trials:,} trials of {config.steps:,} steps"
            in text)
