"""The second departures study (the factored learner): docs/locality.md's table is the
script's report of the committed cell files, every registered cell ran as registered, and
the prose quotes them."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from decpomdp.problems import load

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "data" / "departures" / "factored"


@pytest.fixture(scope="module")
def script(load_script):
    return load_script("experiments/factored_departures.py")


def _quoted(text: str, name: str) -> str:
    start, end = f"<!-- {name}:start -->\n", f"\n<!-- {name}:end -->"
    assert start in text and end in text
    return text.split(start, 1)[1].split(end, 1)[0]


def test_the_locality_table_is_the_report_of_the_committed_cells(script):
    text = (ROOT / "docs" / "locality.md").read_text()
    assert _quoted(text, "factored-departures") == script.report(DATA)


def test_every_registered_cell_ran_as_registered(script):
    records = script.load(DATA)
    assert set(records) == {(n, c) for n in (2, 4, 8, 16) for c in script.CELLS}
    for (n, cell), r in records.items():
        assert r["seed"] == 9310 and r["trials"] == 64 and len(r["scores"]) == 64
        assert r["problem"] == load("robot-grid", agents=n).name
        assert r["steps_per_trial"] == (0 if cell == "untrained" else 20_000)
        if "candidates" in r["config"]:  # the selection runs are paid from the budget
            assert 4 * r["candidate_steps"] + 4 * 10 * 50 <= 20_000


def _verdict(records, script, a, b, n=8):
    d, se = script.difference(records[(n, a)], records[(n, b)])
    return d, se, d / se


def test_the_verdicts_follow_from_the_data(script):
    """The hypotheses' verdicts in docs/departures.md, recomputed from the cells."""
    records = script.load(DATA)
    text = " ".join((ROOT / "docs" / "departures.md").read_text().split())
    quotes = []
    for a, b in (("difference", "untrained"), ("difference", "own"), ("shared-4", "shared"),
                 ("difference-4", "difference"), ("shared-4", "untrained")):
        d, se, z = _verdict(records, script, a, b)
        quotes.append(f"`{a}` − `{b}` at n = 8: {d:+.1f} ± {se:.1f} ({z:+.1f} s.e.)")
    for n in (2, 4, 8, 16):
        d, se, z = _verdict(records, script, "difference", "untrained", n)
        quotes.append(f"n = {n}: {d:+.1f} ({z:+.1f} s.e.)")
    chosen = script.choose(records)
    quotes.append(f"The rule chooses **`{chosen}`**")
    for quote in quotes:
        assert quote in text, quote
    # the verdicts themselves (a change of data that flips one fails here, not only above)
    z = {pair: _verdict(records, script, *pair)[2] for pair in (
        ("difference", "untrained"), ("difference", "own"), ("shared-4", "shared"),
        ("shared-4", "untrained"))}
    assert z[("difference", "untrained")] > 2  # H4 confirmed
    assert z[("difference", "own")] < 2  # H5 refuted
    assert z[("shared-4", "shared")] < 2  # H6 refuted for the shared signal
    assert z[("shared-4", "untrained")] < -2  # H7 refuted
    assert all(_verdict(records, script, "difference", "untrained", n)[2] > 2
               for n in (2, 4, 8, 16))  # H8 confirmed
    assert math.isfinite(records[(8, "untrained")]["summary"]["mean"])


def test_the_locality_prose_quotes_the_cells(script):
    """The numbers docs/locality.md's and docs/departures.md's prose add to the table."""
    records = script.load(DATA)
    d, se = script.difference(records[(16, "difference")], records[(16, "own")])
    minutes = sum(r["seconds"] for r in records.values()) / 60
    locality = " ".join((ROOT / "docs" / "locality.md").read_text().split())
    departures = " ".join((ROOT / "docs" / "departures.md").read_text().split())
    assert f"more than 2 s.e. only at n = 16 ({d / se:.2f})" in locality
    assert f"(about {minutes:.0f} minutes on this machine)" in locality
    assert f"--out results/factored-departures` ({minutes:.0f} minutes of learning" in departures
