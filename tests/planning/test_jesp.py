"""JESP never beats the optimum and finds it on Dec-Tiger horizon 3."""

from __future__ import annotations

import pytest

import decpomdp
from decpomdp.planning import evaluate_policy, gmaa_ice, jesp


@pytest.mark.parametrize(
    "problem,horizon,discount",
    [
        ("dectiger", 3, 1.0),
        ("dectiger", 4, 1.0),
        ("broadcastChannel", 3, 1.0),
        ("recycling", 3, 0.9),
        ("GridSmall", 2, 1.0),
    ],
)
def test_jesp_never_reports_more_than_the_optimum(problem, horizon, discount):
    model = decpomdp.load(problem).flatten()
    optimum = gmaa_ice(model, horizon, discount).value
    result = jesp(model, horizon, discount, restarts=5, rng=1)
    assert result.value <= optimum + 1e-9
    assert evaluate_policy(model, result.policy, discount) == pytest.approx(result.value)
    assert all(v <= optimum + 1e-9 for v in result.stats["restart_values"])
    assert not result.optimal


def test_jesp_finds_the_optimum_on_dectiger_horizon_3_with_enough_restarts():
    model = decpomdp.load("dectiger").flatten()
    result = jesp(model, 3, 1.0, restarts=100, rng=0)
    assert result.value == pytest.approx(5.1908125, abs=1e-9)


def test_jesp_is_reproducible_from_its_seed():
    model = decpomdp.load("dectiger").flatten()
    a = jesp(model, 3, 1.0, restarts=4, rng=7).stats["restart_values"]
    b = jesp(model, 3, 1.0, restarts=4, rng=7).stats["restart_values"]
    assert a == b


def test_jesp_rejects_bad_arguments():
    model = decpomdp.load("dectiger")
    with pytest.raises(ValueError, match="restarts"):
        jesp(model, 2, restarts=0)
