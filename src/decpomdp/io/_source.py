"""Model files into lines, and the token rules that the ``.dpomdp`` and ``.toi`` readers share.

Everything here turns bad input into :class:`~decpomdp.errors.ParseError`
(missing files, unreadable or corrupt gzip data, bytes that are not UTF-8),
so that the readers never let another exception escape.
"""

from __future__ import annotations

import gzip
import math
import os
import re
import warnings
import zlib
from pathlib import Path

from decpomdp.errors import ParseError

__all__ = [
    "ModelFileNotFoundError",
    "ParseWarning",
    "read_bytes",
    "decode",
    "content_lines",
    "is_index",
    "is_name",
    "parse_number",
    "token_columns",
    "warn_at",
]

#: ``gzip`` files start with these two bytes; files are decompressed whatever their suffix.
GZIP_MAGIC = b"\x1f\x8b"

# A number as the files write it: no ``inf``/``nan``, no ``_`` separators, ASCII digits only
# (``float`` alone accepts all of those).
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z")
# Identifiers (example.dpomdp, rule 6): a letter (or '_') then letters, digits, '-' and '_'.
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_\-]*\Z")
_INDEX = re.compile(r"[0-9]{1,18}\Z")  # 18 digits: int() stays cheap and exact
_TOKEN = re.compile(r"\S+")


class ParseWarning(UserWarning):
    """An entry refers to an element that does not exist (validation off): it is skipped."""


class ModelFileNotFoundError(ParseError, FileNotFoundError):
    """A model file (or a member of a ``.toi-dpomdp`` set) does not exist.

    Both a :class:`ParseError` (what the readers promise to raise) and a
    :class:`FileNotFoundError` (what callers of file functions expect).
    """

    def __init__(self, message: str, path: str = "<string>", line: int = 0, column: int = 0):
        super().__init__(message, path, line, column)
        self.filename = str(path)


def read_bytes(path: str | os.PathLike) -> bytes:
    """The bytes of ``path``, decompressed when they are gzip data.

    Raises :class:`ParseError` (:class:`ModelFileNotFoundError` for a missing
    file) for anything that goes wrong, naming the path.
    """
    where = os.fspath(path)
    try:
        data = Path(where).read_bytes()
    except FileNotFoundError:
        raise ModelFileNotFoundError("no such file", where) from None
    except (OSError, ValueError) as e:  # a directory, no permission, a NUL in the path, ...
        raise ParseError(f"cannot read the file: {e}", where) from None
    if data[:2] == GZIP_MAGIC:
        try:
            data = gzip.decompress(data)
        except (OSError, EOFError, zlib.error, ValueError) as e:
            raise ParseError(f"corrupt gzip data: {e}", where) from None
    return data


def decode(data: bytes | str, path: str) -> str:
    """``data`` as text (UTF-8, an optional byte-order mark dropped).

    A byte that is not UTF-8 gives a :class:`ParseError` at its line and column.
    """
    if isinstance(data, str):
        return data
    if data[:2] == GZIP_MAGIC:
        try:
            data = gzip.decompress(data)
        except (OSError, EOFError, zlib.error, ValueError) as e:
            raise ParseError(f"corrupt gzip data: {e}", path) from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        head = data[: e.start]
        line = head.count(b"\n") + 1
        column = e.start - (head.rfind(b"\n") + 1) + 1
        raise ParseError(
            f"byte 0x{data[e.start]:02x} is not UTF-8 text", path, line, column
        ) from None


def content_lines(text: str) -> list[str]:
    """The physical lines of ``text`` with comments (``#`` to the end of line) removed.

    Line ``i`` of the result is line ``i + 1`` of the file, so positions stay
    those an editor shows. ``str.splitlines`` is not used: it also splits on
    form feeds and other separators, which would shift line numbers.
    """
    lines = text.split("\n")
    for i, line in enumerate(lines):
        if "#" in line:
            line = line[: line.index("#")]
        if line.endswith("\r"):
            line = line[:-1]
        lines[i] = line
    return lines


def is_index(token: str) -> bool:
    """Whether ``token`` is a non-negative integer written in ASCII digits (at most 18)."""
    return _INDEX.match(token) is not None


def is_name(token: str) -> bool:
    """Whether ``token`` is an identifier: a letter or ``_``, then letters, digits, ``-``, ``_``."""
    return _NAME.match(token) is not None


def parse_number(token: str) -> float | None:
    """The finite number ``token`` writes, or ``None`` if it is not one."""
    if _NUMBER.match(token) is None:
        return None
    value = float(token)
    return value if math.isfinite(value) else None


def token_columns(text: str, start_column: int) -> list[tuple[str, int]]:
    """Whitespace-separated tokens of ``text`` with their 1-based columns.

    ``start_column`` is the column of ``text[0]`` in its line.
    """
    return [(m.group(), start_column + m.start()) for m in _TOKEN.finditer(text)]


def warn_at(message: str, path: str, line: int, column: int) -> None:
    """Emit a :class:`ParseWarning` located like a :class:`ParseError`."""
    # located at the model file's line, not at the reader's code
    warnings.warn_explicit(
        str(ParseError(message, path, line, column)), ParseWarning, filename=path, lineno=line
    )
