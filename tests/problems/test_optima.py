"""decpomdp.problems.optima: the known optima the suite checks against, and the test's subset."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from decpomdp.problems import available
from decpomdp.problems.optima import known_optimum, optima

GOLDEN = Path(__file__).resolve().parents[1] / "planning" / "golden_values.csv"
SOURCES = {"madp", "given", "bruteforce", "analytic", "published", "proven"}


def _golden():
    lines = [line for line in GOLDEN.read_text().splitlines() if not line.startswith("#")]
    return list(csv.DictReader(lines))


def test_every_row_names_a_bundled_problem_and_a_known_source():
    names = set(available())
    for row in optima():
        assert row.problem in names, row
        assert row.source and set(row.source.split(";")) <= SOURCES, row
        assert row.horizon >= 1 and 0.0 <= row.discount <= 1.0


def test_no_criterion_is_listed_twice():
    keys = [(r.problem, r.discount, r.horizon) for r in optima()]
    assert len(keys) == len(set(keys))


@pytest.mark.parametrize("row", _golden(), ids=lambda r: f"{r['problem']}-{r['horizon']}")
def test_the_tests_golden_table_is_a_subset_with_the_same_values(row):
    known = known_optimum(row["problem"], float(row["discount"]), int(row["horizon"]))
    assert known is not None, row
    assert known.value == pytest.approx(float(row["value"]), abs=1e-12)


def test_lookup_and_tolerance():
    tiger = known_optimum("dectiger", 1.0, 4)
    assert tiger.value == 4.80275515625 and tiger.tolerance == 1e-6
    assert tiger.matches(4.80275515625 + 5e-7) and not tiger.matches(4.8028)
    rounded = known_optimum("dectiger", 1.0, 7)  # published to 4 decimals, truncated
    assert rounded.tolerance == pytest.approx(1e-4)
    assert rounded.matches(9.993567656249985) and not rounded.matches(9.9937)
    assert known_optimum("dectiger", 0.95, 7) is None
    assert known_optimum("GridSmall", 0.9, 2) is not None
    assert known_optimum("GridSmall", 0.9, 4) is None  # only at MADP's single-precision 0.9
    assert known_optimum("GridSmall", 0.8999999761581421, 4) is not None
