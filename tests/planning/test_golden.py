"""The exact planner against the golden-value table (and brute force where it is feasible).

Every row cites where its value comes from (the ``source`` column, see the CSV's header):
published values (MADP's optimalValueDatabase), or an independent computation done here
(brute force, or a closed form). No value comes from the planner under test.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

import decpomdp
from decpomdp.planning import JointPolicy, brute_force, evaluate_policy, gmaa_ice, solve_mmdp_finite
from decpomdp.planning.policies.trees import history_offsets

GOLDEN = Path(__file__).with_name("golden_values.csv")
#: The tags a row's ``source`` may carry (see the CSV's header).
SOURCES = {"madp", "given", "bruteforce", "analytic"}


def _rows() -> list[tuple[str, float, int, float, str]]:
    lines = [line for line in GOLDEN.read_text().splitlines() if not line.startswith("#")]
    return [
        (r["problem"], float(r["discount"]), int(r["horizon"]), float(r["value"]), r["source"])
        for r in csv.DictReader(lines)
    ]


ROWS = _rows()
_MODELS: dict[str, object] = {}


def _model(name: str):
    if name not in _MODELS:
        _MODELS[name] = decpomdp.load(name).flatten()
    return _MODELS[name]


def _id(row) -> str:
    return f"{row[0]}-g{row[1]:g}-h{row[2]}"


def _sources(row) -> set[str]:
    return set(row[4].split(";"))


def test_every_row_cites_an_independent_source():
    for row in ROWS:
        tags = _sources(row)
        assert tags and tags <= SOURCES, f"{_id(row)}: unknown source {row[4]!r}"


def test_table_has_the_required_rows():
    keys = {(p, g, h): v for p, g, h, v, _ in ROWS}
    assert keys[("dectiger", 1.0, 2)] == -4.0
    assert keys[("dectiger", 1.0, 3)] == 5.1908125
    assert keys[("dectiger", 1.0, 4)] == 4.80275515625
    assert any(g < 1 for _, g, _, _, _ in ROWS), "a discounted case"


@pytest.mark.parametrize("row", ROWS, ids=_id)
def test_exact_planner_matches_golden_value(row):
    problem, discount, horizon, value, _ = row
    result = gmaa_ice(_model(problem), horizon, discount=discount)
    assert result.optimal and result.budget is None and result.upper == result.value
    assert result.work >= horizon  # the first dive alone steps once per stage
    assert result.value == pytest.approx(value, abs=1e-6)
    # the reported value is the exact value of the returned policy trees
    assert evaluate_policy(_model(problem), result.policy, discount) == pytest.approx(
        result.value, abs=1e-9
    )


@pytest.mark.parametrize("row", [r for r in ROWS if "bruteforce" in _sources(r)], ids=_id)
def test_brute_force_confirms_golden_value(row):
    problem, discount, horizon, value, _ = row
    result = brute_force(_model(problem), horizon, discount=discount)
    assert result.value == pytest.approx(value, abs=1e-6)


@pytest.mark.parametrize("row", [r for r in ROWS if "analytic" in _sources(r)], ids=_id)
def test_analytic_value_is_an_mmdp_bound_met_by_staying_put(row):
    """paper-grid, horizon < 4: no step can pay the goal reward, so every step pays at most -1.

    Each robot is 4 moves from its goal, so within 3 steps the both-on-goal reward is out of
    reach even for the centralized MMDP, whose optimum bounds every decentralized policy from
    above; robot 1 pushing north and robot 2 pushing south (into the border: both stay put,
    never collide) pays exactly -1 per step. The two meet: ``V* = -sum_{t<H} gamma^t``.
    """
    problem, discount, horizon, value, _ = row
    assert problem == "paper-grid" and horizon < 4
    model = _model(problem)
    closed_form = -sum(discount**t for t in range(horizon))
    assert value == pytest.approx(closed_form, abs=1e-12)
    assert solve_mmdp_finite(model, horizon, discount).value == pytest.approx(value, abs=1e-12)
    north, south = 0, 1  # actions N, S, E, W (SPEC 3)
    tables = [
        np.full(int(history_offsets(z, horizon)[-1]), action, dtype=np.int64)
        for z, action in zip(model.n_observations, (north, south))
    ]
    stay = JointPolicy(tuple(tables), model.n_actions, model.n_observations, horizon)
    assert evaluate_policy(model, stay, discount) == pytest.approx(value, abs=1e-12)


@pytest.mark.parametrize("heuristic", ["qbg", "qpomdp", "qmdp"])
def test_every_heuristic_gives_the_same_optimum(heuristic):
    model = _model("dectiger")
    for horizon, value in ((3, 5.1908125), (4, 4.80275515625)):
        assert gmaa_ice(model, horizon, discount=1.0, heuristic=heuristic).value == pytest.approx(
            value, abs=1e-6
        )
