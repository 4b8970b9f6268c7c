"""decpomdp._blocks: the generated blocks of the docs' pages, read and written in one way."""

from __future__ import annotations

import pytest

from decpomdp import _blocks

PAGE = "# Title\n\nintro\n<!-- t:start -->\n| a |\n|---|\n<!-- t:end -->\nafter\n"


def test_a_block_reads_what_lies_between_the_markers_lines():
    assert _blocks.markers("t") == ("<!-- t:start -->", "<!-- t:end -->")
    assert _blocks.block(PAGE, "t") == "| a |\n|---|"
    padded = PAGE.replace("<!-- t:start -->\n", "<!-- t:start -->\n\n").replace(
        "\n<!-- t:end -->", "\n\n<!-- t:end -->")
    assert _blocks.block(padded, "t") == "| a |\n|---|"


def test_replacing_a_block_keeps_the_rest_of_the_page():
    new = _blocks.replace_block(PAGE, "t", "| b |\n|---|\n")
    assert new == PAGE.replace("| a |", "| b |")
    assert _blocks.replace_block(new, "t", "| a |\n|---|") == PAGE  # and back
    blank = _blocks.replace_block(PAGE, "t", "text", blank=True)
    assert blank == "# Title\n\nintro\n<!-- t:start -->\n\ntext\n\n<!-- t:end -->\nafter\n"
    assert _blocks.block(blank, "t") == "text"


@pytest.mark.parametrize("page", [
    "no markers at all",
    "<!-- t:start -->\nonly a start",
    "<!-- t:end -->\n<!-- t:start -->\n",  # in the wrong order
    PAGE + PAGE,  # twice
])
def test_a_page_without_one_pair_of_markers_is_refused_naming_it(page):
    with pytest.raises(ValueError, match=r"docs/x\.md has no single <!-- t:start --> \.\.\. "
                                         r"<!-- t:end --> block"):
        _blocks.block(page, "t", where="docs/x.md")
    with pytest.raises(ValueError, match="docs/x.md"):
        _blocks.replace_block(page, "t", "body", where="docs/x.md")
