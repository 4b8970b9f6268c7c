"""Model files: MADP's ``.dpomdp`` (also gzip-compressed) and ``.toi-dpomdp`` sets (SPEC 2).

Text -> model, pure: :func:`read_model` picks the reader by suffix.
Malformed input raises :class:`~decpomdp.errors.ParseError` (file, line,
column, what was expected); a file that parses into an invalid model raises
:class:`~decpomdp.errors.ModelError`.
"""

from __future__ import annotations

import os

from decpomdp.errors import ParseError
from decpomdp.io._source import ModelFileNotFoundError, ParseWarning
from decpomdp.io.dpomdp import (
    expected_reward,
    format_dpomdp,
    parse_dpomdp,
    read_dpomdp,
    write_dpomdp,
)
from decpomdp.io.toi import read_toi_dpomdp, toi_stem
from decpomdp.models import DecPOMDP, TIDecPOMDP

__all__ = [
    "read_model",
    "read_dpomdp",
    "parse_dpomdp",
    "write_dpomdp",
    "format_dpomdp",
    "read_toi_dpomdp",
    "expected_reward",
    "ParseWarning",
    "ModelFileNotFoundError",
    "SUFFIXES",
]

#: File suffixes :func:`read_model` accepts.
SUFFIXES = (".dpomdp", ".dpomdp.gz", ".toi-dpomdp")


def read_model(path: str | os.PathLike, validate: bool = True) -> DecPOMDP | TIDecPOMDP:
    """Read a model file, choosing the reader by suffix.

    Args:
        path: a ``.dpomdp`` or ``.dpomdp.gz`` file, or a ``NAME.toi-dpomdp`` set
            (the set's name, or any of its member files).
        validate: check the model's distributions on construction.

    Raises:
        ParseError: unknown suffix, missing file (:class:`ModelFileNotFoundError`,
            also a ``FileNotFoundError``) or malformed content.
        ModelError: the file parses but is not a valid model.
    """
    where = os.fspath(path)
    if where.endswith((".dpomdp", ".dpomdp.gz")):
        return read_dpomdp(where, validate=validate)
    if toi_stem(where).endswith(".toi-dpomdp"):
        return read_toi_dpomdp(where, validate=validate)
    raise ParseError(
        "unknown model file suffix; accepted: "
        + ", ".join(SUFFIXES)
        + " (a .toi-dpomdp set is named without its member suffix)",
        where,
    )
