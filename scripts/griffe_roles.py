"""A Griffe extension for the docs site: Sphinx cross-reference roles as code spans.

The docstrings cite other objects with Sphinx roles (``:func:`~decpomdp.simulate.step```),
which the numpydoc parser of mkdocstrings leaves as literal text. Before a docstring is
rendered, each role becomes a code span of what Sphinx would show: the last component of
the target with ``~``, the explicit title of ``title <target>``, else the target itself.
(mkdocs.yml loads it: ``extensions: [scripts/griffe_roles.py:SphinxRoles]``.)
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|attr|data|obj|exc|const|ref|term):`([^`]+)`")


def shown(target: str) -> str:
    """What Sphinx would print for a role's content."""
    titled = re.fullmatch(r"(.+?)\s*<[^>]+>", target)
    if titled:
        return titled.group(1)
    if target.startswith("~"):
        return target[1:].rsplit(".", 1)[-1]
    return target


def convert(text: str) -> str:
    """``text`` with every Sphinx role replaced by a code span."""
    return _ROLE.sub(lambda m: f"``{shown(m.group(1))}``", text)


class SphinxRoles(griffe.Extension):
    """Rewrite the roles of every docstring Griffe loads."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = convert(obj.docstring.value)
