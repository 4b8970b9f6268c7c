"""The exact planner against the golden-value table (and brute force where it is feasible)."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

import decpomdp
from decpomdp.planning import brute_force, evaluate_policy, gmaa_ice

GOLDEN = Path(__file__).with_name("golden_values.csv")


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


def test_table_has_the_required_rows():
    keys = {(p, g, h): v for p, g, h, v, _ in ROWS}
    assert keys[("dectiger", 1.0, 2)] == -4.0
    assert keys[("dectiger", 1.0, 3)] == 5.1908125
    assert keys[("dectiger", 1.0, 4)] == 4.80275515625
    assert any(g < 1 for _, g, _, _, _ in ROWS), "a discounted case"


@pytest.mark.parametrize("row", ROWS, ids=_id)
def test_exact_planner_matches_golden_value(row):
    problem, discount, horizon, value, _ = row
    result = gmaa_ice(_model(problem), horizon, discount)
    assert result.optimal
    assert result.value == pytest.approx(value, abs=1e-6)
    # the reported value is the exact value of the returned policy trees
    assert evaluate_policy(_model(problem), result.policy, discount) == pytest.approx(
        result.value, abs=1e-9
    )


@pytest.mark.parametrize("row", [r for r in ROWS if r[4] == "bruteforce"], ids=_id)
def test_brute_force_confirms_golden_value(row):
    problem, discount, horizon, value, _ = row
    result = brute_force(_model(problem), horizon, discount)
    assert result.value == pytest.approx(value, abs=1e-6)


@pytest.mark.parametrize("heuristic", ["qbg", "qpomdp", "qmdp"])
def test_every_heuristic_gives_the_same_optimum(heuristic):
    model = _model("dectiger")
    for horizon, value in ((3, 5.1908125), (4, 4.80275515625)):
        assert gmaa_ice(model, horizon, 1.0, heuristic=heuristic).value == pytest.approx(
            value, abs=1e-6
        )
