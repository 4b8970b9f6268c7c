"""The user pages document the software: no development diary, no stale landmark, the
planner lists of the registry, and one definition of "decentralized" that the pages link to.

README.md and every page under docs/ are read; docs/spec.md (a verbatim copy of the SPEC,
tests/test_spec_copy.py) and the data under docs/data/ are not pages. Development history
goes to CHANGELOG.md.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from decpomdp.planning.registry import DEFAULT_METHOD, PLANNERS

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
HISTORY = re.compile(r"\bissue [0-9]+|\bsessions?\b|\bround [0-9]+|stopped by hand",
                     re.IGNORECASE)
#: Values of earlier revisions (SPEC 7's old landmarks) that the data have since replaced.
STALE = ("29.65", "28.07", "29.09")
DECENTRALIZED = "what-counts-as-decentralized"


def pages(*, spec: bool = False) -> list[Path]:
    """README.md and docs/**/*.md, without docs/data (and without docs/spec.md unless asked)."""
    found = [ROOT / "README.md"] + sorted(DOCS.rglob("*.md"))
    return [p for p in found if DOCS / "data" not in p.parents
            and (spec or p != DOCS / "spec.md")]


def _hits(pattern: re.Pattern, paths: list[Path]) -> list[str]:
    return [f"{p.relative_to(ROOT)}:{n}: {line.strip()[:100]}"
            for p in paths for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
            if pattern.search(line)]


def test_the_pages_are_found():
    names = {p.relative_to(ROOT).as_posix() for p in pages()}
    assert {"README.md", "docs/index.md", "docs/guide/benchmarks.md", "docs/api/index.md"} <= names
    assert "docs/spec.md" not in names and not any(n.startswith("docs/data/") for n in names)


def test_no_page_reads_as_a_development_log():
    hits = _hits(HISTORY, pages())
    assert not hits, ("pages that name issues, sessions or rounds (history goes to "
                      "CHANGELOG.md):\n" + "\n".join(hits))


@pytest.mark.parametrize("line", ["see issue 23.", "the 12 December Session", "Round 2 results",
                                  "stopped by hand at 16:31", "in this session,"])
def test_the_history_pattern_catches_what_it_is_for(line):
    assert HISTORY.search(line)


@pytest.mark.parametrize("line", ["an issue with the bound", "sessionless", "rounding",
                                  "a round trip", "around 20"])
def test_the_history_pattern_leaves_ordinary_words_alone(line):
    assert not HISTORY.search(line)


def _stale(value: str) -> re.Pattern:
    """A number that rounds to ``value`` at its two decimals (28.0700, 28.070, 29.0921 ...)."""
    whole, decimals = value.split(".")
    number = re.compile(rf"(?<![\d.]){whole}\.(\d{{2,}})(?![\d])")

    class Rounded:
        def search(self, line: str):
            return any(round(float(f"{whole}.{m}"), 2) == float(value)
                       for m in number.findall(line))

    return Rounded()  # type: ignore[return-value]


@pytest.mark.parametrize("value", STALE)
def test_no_stale_landmark(value):
    paths = pages(spec=True) + [DOCS / "data" / "docs_numbers.json"]
    hits = _hits(_stale(value), paths)
    assert not hits, f"{value} (an earlier revision's value) is quoted:\n" + "\n".join(hits)


@pytest.mark.parametrize("line,found", [("28.0700", True), ("MBDP 28.07.", True),
                                        ("29.0921 (K = 12)", True), ("[29.351, 29.646]", True),
                                        ("28.0794 and 128.07", False), ("29.638", False)])
def test_the_stale_pattern(line, found):
    assert any(_stale(v).search(line) for v in STALE) == found


#: How docs/index.md names each registered method (a new method must be added here and there).
DISPLAY = {"fbhsvi": "FB-HSVI", "exact": "GMAA*-ICE", "bruteforce": "brute force",
           "jesp": "JESP", "periodic": "periodic JESP", "mbdp": "MBDP",
           "controllers": "finite-state controllers", "bound": "centralized POMDP bound",
           "mmdp": "MMDP"}


def _intro(text: str) -> str:
    """A page's text before its first code block, on one line."""
    return " ".join(text.split("```", 1)[0].split())


def test_the_home_page_names_every_planner():
    assert set(DISPLAY) == set(PLANNERS), "name a new planner in DISPLAY and on docs/index.md"
    intro = _intro((DOCS / "index.md").read_text())
    for method, name in DISPLAY.items():
        assert name in intro, f"docs/index.md's first paragraph does not name {method} ({name})"
    assert f"{DISPLAY[DEFAULT_METHOD]}, the default" in intro


@pytest.mark.parametrize("page", ["planners.md", "guide/planning.md"])
def test_the_registry_tables_list_every_planner(page):
    rows = [line for line in (DOCS / page).read_text().splitlines()
            if line.startswith("| `") and " | " in line]
    methods = [row.split("`")[1] for row in rows]
    listed = [m for m in methods if m in PLANNERS]
    assert sorted(listed) == sorted(PLANNERS) and len(set(listed)) == len(listed), page
    default = next(row for row in rows if row.split("`")[1] == DEFAULT_METHOD)
    assert "(default)" in default.split("|")[1], page


def test_decentralized_is_defined_once():
    heading = "## What counts as decentralized"
    owners = [p for p in pages() if heading in p.read_text()]
    assert owners == [DOCS / "guide" / "benchmarks.md"]


@pytest.mark.parametrize("page", ["benchmarks.md", "learner.md", "fidelity.md", "departures.md",
                                  "bound.md", "guide/learning.md"])
def test_pages_that_quote_reward_conditioned_values_link_the_definition(page):
    assert f"#{DECENTRALIZED})" in (DOCS / page).read_text(), page


REPO_DIRS = ("tests/", "benchmarks/", "experiments/", "scripts/", "docs/", "sweeps/", "src/")
SOURCE = ROOT / "src" / "decpomdp"


def _named_paths(text: str) -> list[str]:
    """The Python files a page names in backticks with a folder (``a/b.py``, ``x/_*.py``);
    output folders (``results/``, ``dist/``) are not files of the repository."""
    return [m for m in re.findall(r"`([\w.*/-]+\.py)`", text) if "/" in m]


def _exists(path: str) -> bool:
    if path.startswith(REPO_DIRS):
        roots = [ROOT]
    else:  # a module path, relative to the package or to decpomdp.planning
        roots = [SOURCE, SOURCE / "planning"]
    return any(list(root.glob(path)) for root in roots)


@pytest.mark.parametrize("page", [p for p in pages() if p.name not in ("peer.md",)],
                         ids=lambda p: p.relative_to(ROOT).as_posix())
def test_the_files_a_page_names_exist(page):
    missing = [p for p in _named_paths(page.read_text(encoding="utf-8")) if not _exists(p)]
    assert not missing, f"{page.relative_to(ROOT)} names files that do not exist: {missing}"
