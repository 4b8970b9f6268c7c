"""MADP's ``.dpomdp`` format (SPEC 2): reader and writer (the public functions).

The work is split by concern: the parser in :mod:`decpomdp.io._dpomdp_parse` (the
entries) over :mod:`decpomdp.io._dpomdp_header` (the header) and
:mod:`decpomdp.io._dpomdp_lines` (lines, numbers, rows and matrices), the reward
table and the expected-reward maths in :mod:`decpomdp.io._dpomdp_rewards`, the
writer in :mod:`decpomdp.io._dpomdp_write`; this module turns what a file declares
into a model.

The format is documented by the comments of ``problems/example.dpomdp``. A
file is a header (``agents``, ``discount``, ``values``, ``states``, ``start``,
``actions``, ``observations``: each once, in this order) followed by ``T:``,
``O:`` and ``R:`` entries, later entries overriding earlier ones. Joint
actions and observations are written as a joint index, one component per
agent (name, index or ``*``), or ``*``; the joint-index convention is the one
of :mod:`decpomdp.models.joint` (last agent fastest).

Rewards. Entries may give ``r(a, s, s', z)``. The model keeps ``R[a, s] =
sum_{s'} T[a, s, s'] sum_z O[a, s', z] r(a, s, s', z)``, computed after the
whole file is read (``T`` and ``O`` may come after ``R``); ``R_next`` is
stored only when some entry depends on the end state and ``R_obs`` only when
one depends on the observation (then ``R_next[a, s, s'] = sum_z O[a, s', z]
r(a, s, s', z)``). The reward table is held at the least detail the entries
read so far need, and refined only when an entry needs more, so the usual
``R: a : s : * : * : r`` files never allocate ``(A, S, S)`` rewards.

Errors. Malformed input raises :class:`~decpomdp.errors.ParseError` with the
file, line, column and what was expected; nothing else escapes. A file that
parses but is not a valid model raises :class:`~decpomdp.errors.ModelError`
from the model's validation. With ``validate=False`` (syntax-only files such
as ``example.dpomdp``, whose entries use indices beyond its sizes) an index
out of range skips its entry with a :class:`ParseWarning` instead.
"""


from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from decpomdp.errors import ModelError, ParseError
from decpomdp.io._dpomdp_header import HEADER
from decpomdp.io._dpomdp_parse import _Parsed, parse_text
from decpomdp.io._dpomdp_rewards import expected_reward
from decpomdp.io._dpomdp_write import format_dpomdp, write_dpomdp
from decpomdp.io._source import decode, read_bytes
from decpomdp.models import DecPOMDP

__all__ = [
    "read_dpomdp",
    "parse_dpomdp",
    "write_dpomdp",
    "format_dpomdp",
    "expected_reward",
    "model_name",
    "MAX_ENTRIES",
    "HEADER",
]

#: Largest array (entries) the reader allocates: a guard against a corrupt size
#: asking for terabytes. fireFighting_2_4_3's ``T`` has 6.6e7 entries.
MAX_ENTRIES = 2**27


def model_name(path: str | os.PathLike) -> str:
    """The file name without its model suffix (``.dpomdp``, ``.dpomdp.gz``, ``.toi-dpomdp``)."""
    name = Path(os.fspath(path)).name
    for suffix in (".dpomdp.gz", ".dpomdp", ".toi-dpomdp", ".gz"):
        if name.endswith(suffix) and len(name) > len(suffix):
            return name[: -len(suffix)]
    return name


def _parse(text: str, path: str, validate: bool) -> _Parsed:
    """What the text declares, within this module's :data:`MAX_ENTRIES` (read at each call)."""
    return parse_text(text, path, validate, MAX_ENTRIES)


def _build(parsed: _Parsed, path: str, name: str, validate: bool) -> DecPOMDP:
    for array in (parsed.T, parsed.O, parsed.R, parsed.b0, parsed.R_next, parsed.R_obs):
        if isinstance(array, np.ndarray) and array.dtype == np.float64:
            array.flags.writeable = False  # handed over to the model: shared, not copied
    # the fields of _Parsed are the model's arguments, but for the header's line numbers
    arguments = {key: value for key, value in vars(parsed).items() if key != "header_lines"}
    try:
        return DecPOMDP(**arguments, name=name, validate=validate)
    except ModelError as e:
        raise ModelError(f"{path}: {e}") from e


def parse_dpomdp(text: str | bytes, path: str = "<string>", validate: bool = True) -> DecPOMDP:
    """Parse the text of a ``.dpomdp`` file into a :class:`DecPOMDP`.

    Args:
        text: the file's text, or its bytes (UTF-8, or gzip data).
        path: where the text came from, for error messages and the model's name.
        validate: check the model's distributions (see :class:`DecPOMDP`); off,
            out-of-range indices skip their entries with a :class:`ParseWarning`.

    Raises:
        ParseError: malformed input, with its file, line and column.
        ModelError: the file parses but is not a valid model (``validate=True``).
    """
    path = str(path)
    name = "model" if path == "<string>" else model_name(path)
    try:
        return _build(_parse(decode(text, path), path, validate), path, name, validate)
    except MemoryError:
        # sizes within MAX_ENTRIES that this machine still cannot hold
        raise ParseError(
            "not enough memory for a model of the sizes this file declares", path
        ) from None


def read_dpomdp(path: str | os.PathLike, validate: bool = True) -> DecPOMDP:
    """Read a ``.dpomdp`` (or gzip-compressed ``.dpomdp.gz``) file; see :func:`parse_dpomdp`.

    The model's name is the file name without its suffix.
    """
    where = os.fspath(path)
    return parse_dpomdp(read_bytes(where), where, validate)
