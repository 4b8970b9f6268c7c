"""Property: whatever the bytes, the readers raise only ParseError or ModelError.

Random replacements, deletions, insertions and truncations of small bundled
files (Dec-Tiger, broadcastChannel, recycling, the syntax example, and the
members of the twoCorridors_2 ``.toi-dpomdp`` set).
"""

from __future__ import annotations

import shutil
import warnings

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from decpomdp.errors import ModelError, ParseError
from decpomdp.io import ParseWarning, parse_dpomdp, read_toi_dpomdp

DPOMDP_FILES = ("dectiger.dpomdp", "broadcastChannel.dpomdp", "recycling.dpomdp", "example.dpomdp")
TOI_MEMBERS = (".base", ".agent0", ".rewards")

# Bytes that matter to the grammar, besides arbitrary ones: separators, keywords,
# big numbers (sizes and indices), a byte that is not UTF-8, a comment.
SPECIAL = st.sampled_from(
    [
        b":",
        b"*",
        b"\n",
        b" ",
        b"#",
        b"-",
        b".",
        b"e",
        b"uniform",
        b"identity",
        b"99999999",
        b"1e999",
        b"0",
        b"\xff",
        b"\x00",
        b"T: ",
        b"R: * : * : * : 1 : ",
        b"\r\n",
    ]
)
INSERT = st.one_of(SPECIAL, st.binary(min_size=1, max_size=6))


@st.composite
def mutated(draw, data: bytes) -> bytes:
    """``data`` after 1-4 random edits."""
    out = bytearray(data)
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["replace", "delete", "insert", "truncate"]))
        i = draw(st.integers(0, len(out)))
        if kind == "replace" and out:
            new = draw(INSERT)
            out[min(i, len(out) - 1) : min(i, len(out) - 1) + len(new)] = new
        elif kind == "delete":
            del out[i : i + draw(st.integers(1, 40))]
        elif kind == "insert":
            out[i:i] = draw(INSERT)
        else:
            del out[i:]
    return bytes(out)


def read_quietly(read, *args) -> None:
    """Read, ignoring warnings; any exception but ParseError and ModelError fails the test."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ParseWarning)
        try:
            read(*args)
        except (ParseError, ModelError):
            pass


@pytest.fixture(scope="module")
def sources(problems_dir):
    return {name: (problems_dir / name).read_bytes() for name in DPOMDP_FILES}


@settings(max_examples=1500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), validate=st.booleans())
def test_mutated_dpomdp_files_raise_only_parse_or_model_errors(sources, data, validate):
    name = data.draw(st.sampled_from(DPOMDP_FILES))
    text = data.draw(mutated(sources[name]))
    read_quietly(lambda t: parse_dpomdp(t, path=name, validate=validate), text)


@pytest.fixture(scope="module")
def toi_set(problems_dir, tmp_path_factory):
    directory = tmp_path_factory.mktemp("toi")
    stem = directory / "twoCorridors_2.toi-dpomdp"
    for suffix in (*TOI_MEMBERS, ".agent1"):
        shutil.copy(problems_dir / f"twoCorridors_2.toi-dpomdp{suffix}", f"{stem}{suffix}")
    originals = {
        s: (problems_dir / f"twoCorridors_2.toi-dpomdp{s}").read_bytes() for s in TOI_MEMBERS
    }
    return stem, originals


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), validate=st.booleans())
def test_mutated_toi_members_raise_only_parse_or_model_errors(toi_set, data, validate):
    stem, originals = toi_set
    member = data.draw(st.sampled_from(TOI_MEMBERS))
    path = f"{stem}{member}"
    try:
        with open(path, "wb") as f:
            f.write(data.draw(mutated(originals[member])))
        read_quietly(read_toi_dpomdp, stem, validate)
    finally:
        with open(path, "wb") as f:
            f.write(originals[member])
