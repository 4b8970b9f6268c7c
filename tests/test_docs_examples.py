"""Every ```python block of README.md and docs/**/*.md runs, and the output it shows is checked.

Sybil (https://sybil.readthedocs.io) finds the blocks: a block that starts with ``>>>`` is a
doctest (ELLIPSIS and NORMALIZE_WHITESPACE on, so ``...`` may stand for a long tail), any other
``python`` block is run as a script. ``<!-- skip: next -->`` skips the next block (the page
must say why next to it). ``bash`` and plain fences are not run.

The blocks of one Markdown file share one namespace, top to bottom, so a file is one test:
split into one test per block, ``pytest -n 2`` would send a file's blocks to different
workers, each with its own empty namespace. The blocks run from the repository root (so a
page may read ``sweeps/example.toml`` as a reader in a clone would); they must write only
under a temporary folder, and the result cache is the session's private one (conftest.py).
A page that registers a planner or a suite kind (docs/extending.md) must unregister it
before it ends: the tables are compared before and after each page, and restored.
"""

from __future__ import annotations

import doctest
import re
from pathlib import Path
from unittest import SkipTest

import pytest
from sybil import Sybil
from sybil.parsers.markdown import PythonCodeBlockParser, SkipParser

ROOT = Path(__file__).resolve().parents[1]

#: Every Markdown file whose Python blocks are examples, relative to the repository root.
PAGES = sorted(
    [p.relative_to(ROOT).as_posix() for p in (ROOT / "docs").rglob("*.md")]
    + (["README.md"] if (ROOT / "README.md").is_file() else [])
)

#: A broken parser that collects nothing must fail: there are more blocks than this.
MIN_BLOCKS = 30

#: An opening ```python fence (any indentation); Sybil's lexer is checked against this count.
PYTHON_FENCE = re.compile(r"^[ \t]*```python[ \t]*$", re.MULTILINE)

SYBIL = Sybil(
    parsers=[
        PythonCodeBlockParser(doctest_optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE),
        SkipParser(),
    ],
    path=str(ROOT),
)


def _is_skip(example) -> bool:
    return isinstance(example.parsed, tuple)  # SkipParser's regions parse to (action, reason)


def _blocks(document) -> list[list]:
    """The document's Python examples grouped by fenced block (a doctest block gives several)."""
    fences = [m.start() for m in PYTHON_FENCE.finditer(document.text)]
    groups: dict[int, list] = {}
    for example in document:
        if _is_skip(example):
            continue
        # The block an example belongs to: the last fence that opens before it.
        index = max(i for i, start in enumerate(fences) if start <= example.region.start)
        groups.setdefault(index, []).append(example)
    return [groups[i] for i in sorted(groups)]


def count_blocks(page: str) -> tuple[int, int]:
    """(python fences in the file, fences Sybil collected at least one example from)."""
    document = SYBIL.parse(ROOT / page)
    return len(PYTHON_FENCE.findall(document.text)), len(_blocks(document))


def test_every_python_block_is_collected():
    counts = {page: count_blocks(page) for page in PAGES}
    missed = {page: c for page, c in counts.items() if c[0] != c[1]}
    assert not missed, f"(fences, collected) differ: {missed}"
    total = sum(c[1] for c in counts.values())
    assert total > MIN_BLOCKS, f"only {total} Python blocks collected in {len(PAGES)} pages"


def _registries() -> dict[str, set[str]]:
    """The names in the tables a page may add to (and must leave as it found them)."""
    from decpomdp.planning import PLANNERS
    from decpomdp.suite import spec, tasks

    return {"planners": set(PLANNERS), "kinds": set(spec.KINDS),
            "decentralized": set(tasks.DECENTRALIZED), "sampled": set(spec.SAMPLED_KINDS)}


@pytest.fixture
def registries():
    """Fails a page that leaves a registration behind; restores the tables either way."""
    from decpomdp.planning import PLANNERS
    from decpomdp.suite import spec, tasks

    saved = (dict(PLANNERS), dict(spec.KINDS), set(spec.SAMPLED_KINDS),
             set(spec.REGISTERED_KINDS), set(tasks.DECENTRALIZED), dict(tasks._REGISTERED))
    before = _registries()
    yield
    after = _registries()
    for table, values in zip((PLANNERS, spec.KINDS, spec.SAMPLED_KINDS, spec.REGISTERED_KINDS,
                              tasks.DECENTRALIZED, tasks._REGISTERED), saved):
        table.clear()
        table.update(values)
    assert after == before, "the page left a registration behind: unregister it at its end"


@pytest.mark.parametrize("page", PAGES)
def test_markdown_examples(page, monkeypatch, capsys, registries):
    monkeypatch.chdir(ROOT)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    document = SYBIL.parse(ROOT / page)
    document.namespace["__name__"] = "__main__"  # as when a reader pastes a block in a script
    blocks = len(_blocks(document))
    executed = skipped = 0
    for example in document:
        try:
            example.evaluate()  # raises SybilFailure (wrong output) or the block's own error
        except SkipTest:
            skipped += 1
            continue
        if not _is_skip(example):
            executed += 1
    if blocks:
        with capsys.disabled():  # the count of what ran, for the log (not shown under -n)
            print(f"\n{page}: {blocks} blocks, {executed} examples run, {skipped} skipped", end="")
