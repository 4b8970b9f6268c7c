"""The ``.dpomdp`` reader's line reader: lines with content, numbers, rows and matrices.

The lowest layer of the parser (:mod:`decpomdp.io._dpomdp_parse`): it walks the
lines of a file (comments removed, numbered as an editor numbers them), turns
tokens into numbers (each distinct token once), reads the rows and matrices that
follow an entry, and builds the :class:`~decpomdp.errors.ParseError` of a bad
line, or with validation off the warning that skips an entry.
"""

from __future__ import annotations

import re

import numpy as np

from decpomdp.errors import ParseError
from decpomdp.io._source import content_lines, parse_number, token_columns, warn_at

__all__ = ["KEY", "ENTRY", "Skip", "SKIP", "LineReader"]

#: A header key (``states:``, ``start include:``) at the start of a line.
KEY = re.compile(r"\s*([A-Za-z]+)(?:\s+(include|exclude))?\s*:")
#: A ``T:``, ``O:`` or ``R:`` entry at the start of a line.
ENTRY = re.compile(r"\s*([TOR])\s*:")


class Skip:
    """Marks an entry that refers to a non-existent element (validation off)."""


SKIP = Skip()


class LineReader:
    """The lines of one file, read in order: numbers, rows and matrices, and the errors.

    Args:
        text: the file's text.
        path: where it came from (for the messages).
        validate: off, an index out of range skips its entry with a warning.
    """

    def __init__(self, text: str, path: str, validate: bool):
        self.path = path
        self.lenient = not validate
        self.lines = content_lines(text)
        self.pos = 0
        self.numbers: dict[str, float] = {}

    def error(self, message: str, line: int, column: int = 0) -> ParseError:
        return ParseError(message, self.path, line, column)

    @property
    def eof_line(self) -> int:
        return max(len(self.lines), 1)

    def next_line(self) -> tuple[int, str] | None:
        """The next line with content (number, text), or ``None`` at the end."""
        lines, i, n = self.lines, self.pos, len(self.lines)
        while i < n:
            text = lines[i]
            i += 1
            if text and not text.isspace():
                self.pos = i
                return i, text
        self.pos = i
        return None

    def skip_or_fail(self, message: str, line: int, column: int) -> Skip:
        """An index out of range: an error, or with validation off a warning and a skipped entry."""
        if not self.lenient:
            raise self.error(message, line, column)
        warn_at(message + " (entry skipped: validation is off)", self.path, line, column)
        return SKIP

    def number(self, token: str, line: int, column: int, what: str) -> float:
        value = self.numbers.get(token)
        if value is None:
            value = parse_number(token)
            if value is None:
                raise self.error(f"expected {what}, found '{token}'", line, column)
            self.numbers[token] = value
        return value

    def numbers_of(self, text: str, line: int, what: str = "a number") -> list[float]:
        """Every token of ``text`` as a number (a row or matrix line)."""
        cache = self.numbers
        out = [cache.get(t) for t in text.split()]
        if None in out:
            for i, (token, column) in enumerate(token_columns(text, 1)):
                if out[i] is None:
                    out[i] = self.number(token, line, column, what)
        return out  # type: ignore[return-value]

    @staticmethod
    def first_column(text: str) -> int:
        return len(text) - len(text.lstrip()) + 1


    def row_values(self, line: int, text: str, n: int, what: str, entry_line: int) -> np.ndarray:
        m = KEY.match(text)
        if m is not None:
            raise self.error(
                f"expected {what} ({n} numbers) after line {entry_line}, found '{m.group(1)}:'",
                line,
                m.start(1) + 1,
            )
        values = self.numbers_of(text, line)
        if len(values) != n:
            raise self.error(
                f"row has {len(values)} numbers, expected {n} ({what})",
                line,
                self.first_column(text),
            )
        return np.array(values)

    def row(self, n: int, what: str, entry_line: int, uniform: bool) -> np.ndarray:
        got = self.next_line()
        if got is None:
            raise self.error(
                f"expected {what} ({n} numbers) after line {entry_line}, found the end of the file",
                self.eof_line,
            )
        line, text = got
        words = text.split()
        if len(words) == 1 and words[0] in ("uniform", "identity"):
            if uniform and words[0] == "uniform":
                return np.full(n, 1.0 / n)
            raise self.error(
                f"'{words[0]}' is not allowed here; expected {what} ({n} numbers)",
                line,
                self.first_column(text),
            )
        return self.row_values(line, text, n, what, entry_line)

    def matrix(
        self, rows: int, cols: int, what: str, entry_line: int, keywords: tuple[str, ...]
    ) -> np.ndarray:
        got = self.next_line()
        if got is None:
            raise self.error(
                f"expected {what} ({rows} rows of {cols} numbers) after line {entry_line}, "
                "found the end of the file",
                self.eof_line,
            )
        line, text = got
        words = text.split()
        if len(words) == 1 and words[0] in ("uniform", "identity"):
            if words[0] not in keywords:
                allowed = " or ".join(f"'{k}'" for k in keywords) or "no keyword"
                raise self.error(
                    f"'{words[0]}' is not allowed here; expected {what} ({rows} rows of "
                    f"{cols} numbers) or {allowed}",
                    line,
                    self.first_column(text),
                )
            if words[0] == "uniform":
                return np.full((rows, cols), 1.0 / cols)
            return np.eye(rows, cols)
        out = np.empty((rows, cols))
        for r in range(rows):
            if r:
                got = self.next_line()
                if got is None:
                    raise self.error(
                        f"{what} has {r} rows, expected {rows} (the file ends)", self.eof_line
                    )
                line, text = got
                if ENTRY.match(text) or KEY.match(text):
                    raise self.error(
                        f"{what} has {r} rows, expected {rows} (of {cols} numbers each)",
                        line,
                        self.first_column(text),
                    )
            out[r] = self.row_values(line, text, cols, f"a row of {what}", entry_line)
        return out

