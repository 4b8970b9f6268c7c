"""``decpomdp.load``: built-in names, bundled names, paths, unknown names."""

import numpy as np
import pytest

import decpomdp
from decpomdp import ProblemNotFound
from decpomdp.problems import available


def test_unknown_name_lists_the_available_ones():
    with pytest.raises(ProblemNotFound, match="available: .*dectiger.*paper-grid"):
        decpomdp.load("no-such-problem")


def test_missing_path_is_reported():
    with pytest.raises(ProblemNotFound, match="no such file"):
        decpomdp.load("/tmp/definitely/missing.dpomdp")


def test_available_lists_every_shared_problem(problems_dir):
    names = set(available())
    assert {"paper-grid", "dectiger"} <= names
    for path in problems_dir.iterdir():
        for suffix in (".dpomdp.gz", ".dpomdp", ".toi-dpomdp.base"):
            if path.name.endswith(suffix):
                assert path.name[: -len(suffix)] in names


def test_discount_override():
    assert decpomdp.load("dectiger").discount == 1.0
    m = decpomdp.load("dectiger", discount=0.95)
    assert m.discount == 0.95
    assert np.array_equal(m.T, decpomdp.load("dectiger").T)
