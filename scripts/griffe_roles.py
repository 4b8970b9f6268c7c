"""A Griffe extension for the docs site: Sphinx roles as code spans, SPEC citations as links.

The docstrings cite other objects with Sphinx roles (``:func:`~decpomdp.simulate.step```),
which the numpydoc parser of mkdocstrings leaves as literal text. Before a docstring is
rendered, each role becomes a code span of what Sphinx would show: the last component of
the target with ``~``, the explicit title of ``title <target>``, else the target itself.
Each "SPEC n" (or "SPEC n.m") becomes a link to section n of the SPEC page
(``[SPEC 10](../spec.md#10-planners-one-vocabulary)``, relative to the API pages in
``docs/api/``: MkDocs checks and rewrites it like any page link); the anchors are read
from ``docs/spec.md`` and a citation of a section it does not have is left as text
(``tests/test_docs_site.py`` checks the anchors).
Many entries of the numpydoc sections are written ``name : what it is.`` (a description
where numpydoc expects a type); griffe would show that text in the type column, so such an
entry (its text after `` : `` ends a sentence: a period at the end, or ``. ``, ``: `` or
``; `` inside) becomes ``name`` with the text as its description.
(mkdocs.yml loads it: ``extensions: [scripts/griffe_roles.py:SphinxRoles]``.)
"""

from __future__ import annotations

import re
from functools import cache
from pathlib import Path
from typing import Any

import griffe
from markdown.extensions.toc import slugify

_SPEC_PAGE = Path(__file__).resolve().parents[1] / "docs" / "spec.md"
_CITATION = re.compile(r"(?<![\[\w])SPEC (\d+)((?:\.\d+)?)")

_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|attr|data|obj|exc|const|ref|term):`([^`]+)`")


def shown(target: str) -> str:
    """What Sphinx would print for a role's content."""
    titled = re.fullmatch(r"(.+?)\s*<[^>]+>", target)
    if titled:
        return titled.group(1)
    if target.startswith("~"):
        return target[1:].rsplit(".", 1)[-1]
    return target


@cache
def spec_anchors() -> dict[str, str]:
    """Section number -> heading id of the SPEC page (Python-Markdown's ``toc`` slugs)."""
    out = {}
    for line in _SPEC_PAGE.read_text().splitlines():
        match = re.match(r"## (\d+)\. ", line)
        if match:
            out[match.group(1)] = slugify(line[3:].strip(), "-")
    return out


_SECTIONS = {"parameters", "other parameters", "attributes", "returns", "yields", "raises",
             "receives", "warns"}
_ENTRY = re.compile(r"(\S[^:]*?) : (.+)")


def _is_description(text: str) -> bool:
    """Whether the text after ``name :`` reads as a sentence rather than a type."""
    return text.rstrip().endswith(".") or any(mark in text for mark in (". ", ": ", "; "))


def untyped_entries(text: str) -> str:
    """Entries ``name : a description.`` of the numpydoc sections as ``name`` + description."""
    lines = text.splitlines()
    out: list[str] = []
    section = None
    for i, line in enumerate(lines):
        following = lines[i + 1] if i + 1 < len(lines) else ""
        if line.strip() and set(following.strip()) == {"-"} and not line.startswith(" "):
            section = line.strip().lower()
        entry = _ENTRY.fullmatch(line) if section in _SECTIONS else None
        if entry and _is_description(entry.group(2)):
            out += [entry.group(1), "    " + entry.group(2)]
        else:
            out.append(line)
    return "\n".join(out)


def convert(text: str) -> str:
    """``text`` with every Sphinx role replaced by a code span and SPEC citations linked."""
    text = untyped_entries(text)
    text = _ROLE.sub(lambda m: f"``{shown(m.group(1))}``", text)
    anchors = spec_anchors()

    def link(m: re.Match[str]) -> str:
        anchor = anchors.get(m.group(1))
        if anchor is None:
            return m.group(0)
        return f"[SPEC {m.group(1)}{m.group(2)}](../spec.md#{anchor})"

    return _CITATION.sub(link, text)


class SphinxRoles(griffe.Extension):
    """Rewrite the roles of every docstring Griffe loads."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = convert(obj.docstring.value)
