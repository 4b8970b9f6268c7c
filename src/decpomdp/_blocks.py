"""Generated blocks of a Markdown page: the lines between two marker comments.

A page script (``scripts/*_page.py``, ``scripts/docs_tables.py``, ``benchmarks/peer.py``,
...) writes what it renders from committed data between ``<!-- NAME:start -->`` and
``<!-- NAME:end -->``, each marker on a line of its own, and the tests compare the page's
block with the script's rendering. :func:`block` reads a block and :func:`replace_block`
writes one; both refuse a page without exactly one pair of the markers, in order, naming
the page and the markers.
"""

from __future__ import annotations

__all__ = ["markers", "block", "replace_block"]


def markers(name: str) -> tuple[str, str]:
    """``("<!-- NAME:start -->", "<!-- NAME:end -->")``."""
    return f"<!-- {name}:start -->", f"<!-- {name}:end -->"


def _bounds(page: str, name: str, where: str) -> tuple[int, int]:
    """The offsets of the block's text: just after the start marker, at the end marker."""
    start, end = markers(name)
    if page.count(start) != 1 or page.count(end) != 1 or page.index(start) > page.index(end):
        raise ValueError(f"{where} has no single {start} ... {end} block (its markers "
                         f"each exactly once, the start first)")
    return page.index(start) + len(start), page.index(end)


def block(page: str, name: str, *, where: str = "the page") -> str:
    """The text between ``name``'s markers, without the line breaks around it."""
    lo, hi = _bounds(page, name, where)
    return page[lo:hi].strip("\n")


def replace_block(page: str, name: str, body: str, *, blank: bool = False,
                  where: str = "the page") -> str:
    """``page`` with the text between ``name``'s markers replaced by ``body`` (its line
    breaks at both ends dropped): each marker on a line of its own, with a blank line
    between marker and body when ``blank``. The rest of the page is kept as it is."""
    lo, hi = _bounds(page, name, where)
    pad = "\n\n" if blank else "\n"
    return page[:lo] + pad + body.strip("\n") + pad + page[hi:]
