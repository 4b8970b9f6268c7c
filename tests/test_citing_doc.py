"""docs/citing.md: BibTeX for the library and the paper, the library's at the package's
version, and the reproduction's settings as the protocol's defaults."""

from __future__ import annotations

import re
from pathlib import Path

import decpomdp
from decpomdp.evaluation.report import ProtocolConfig

ROOT = Path(__file__).resolve().parents[1]
PAGE = (ROOT / "docs" / "citing.md").read_text(encoding="utf-8")
PAPER = ROOT.parent / "shared" / "paper" / "melo-policy-gradient-dec-pomdp.txt"


def _entries() -> dict[str, dict[str, str]]:
    """``{entry type: {field: value}}`` of the page's ```bibtex blocks (one entry each)."""
    out = {}
    for block in re.findall(r"```bibtex\n(.*?)```", PAGE, flags=re.S):
        kind = re.match(r"@(\w+)\{", block.strip()).group(1)
        fields = dict(re.findall(r"^\s*(\w+)\s*=\s*\{(.*)\},?\s*$", block, flags=re.M))
        out[kind] = fields
    return out


def test_the_page_has_both_entries():
    entries = _entries()
    assert set(entries) == {"software", "inproceedings"}
    software, paper = entries["software"], entries["inproceedings"]
    assert software["title"] == "decpomdp" and software["author"] == "{The decpomdp developers}"
    assert paper["author"] == "Melo, Francisco S." and paper["year"] == "2008"
    assert "ECAI 2008" in paper["booktitle"]


def test_the_software_entry_has_the_package_version():
    assert _entries()["software"]["version"] == decpomdp.__version__


def test_the_paper_title_is_the_paper_s_own():
    title = _entries()["inproceedings"]["title"]
    citation = (ROOT / "CITATION.cff").read_text(encoding="utf-8")
    assert " ".join(citation.split("references:", 1)[1].split()).count(title) == 1
    if PAPER.is_file():  # the paper's text, where this project is developed
        lines = PAPER.read_text(encoding="utf-8").splitlines()
        first = next(line for line in lines if line.strip())
        assert first.strip() == title


def test_the_reproduction_settings_are_the_protocol_s_defaults():
    defaults = ProtocolConfig()
    text = " ".join(PAGE.split())
    assert (f"{defaults.trials:,} independent trials per problem of {defaults.steps:,} "
            f"learning steps each, seed {defaults.seed}, a {defaults.test_steps}-step test run "
            f"per trial at discount {defaults.discount}") in text
