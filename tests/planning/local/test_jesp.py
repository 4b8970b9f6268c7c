"""JESP never beats the optimum and finds it on Dec-Tiger horizon 3; its vocabulary."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

import decpomdp
from decpomdp.errors import ConfigError
from decpomdp.planning import best_response, evaluate_policy, gmaa_ice, jesp
from decpomdp.planning.local.jesp import random_policy
from decpomdp.policy import Policy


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
    optimum = gmaa_ice(model, horizon, discount=discount).value
    result = jesp(model, horizon, discount=discount, restarts=5, seed=1)
    assert result.value <= optimum + 1e-9
    assert evaluate_policy(model, result.policy, discount) == pytest.approx(result.value)
    assert all(v <= optimum + 1e-9 for v in result.stats["restart_values"])
    assert not result.optimal and math.isnan(result.upper)


def test_jesp_finds_the_optimum_on_dectiger_horizon_3_with_enough_restarts():
    model = decpomdp.load("dectiger").flatten()
    result = jesp(model, 3, discount=1.0, restarts=100, seed=0)
    assert result.value == pytest.approx(5.1908125, abs=1e-9)


def test_jesp_is_reproducible_from_its_seed():
    model = decpomdp.load("dectiger").flatten()
    a = jesp(model, 3, discount=1.0, restarts=4, seed=7)
    b = jesp(model, 3, discount=1.0, restarts=4, seed=7)
    assert a.stats == b.stats and a.value == b.value
    for x, y in zip(a.policy.actions, b.policy.actions):
        np.testing.assert_array_equal(x, y)
    # a Generator is the same stream as its seed
    c = jesp(model, 3, discount=1.0, restarts=4, seed=np.random.default_rng(7))
    assert c.stats == a.stats and c.settings["seed"] is None


def test_the_result_speaks_the_planner_vocabulary():
    model = decpomdp.load("dectiger").flatten()
    result = jesp(model, 3, discount=1.0, restarts=4, seed=3)
    assert result.method == "jesp" and result.budget is None and result.complete
    assert isinstance(result.policy, Policy)
    # every round lets each of the two agents respond once: the work is counted there
    assert result.work_unit == "best responses"
    assert result.work == 2 * sum(result.stats["rounds"])
    assert result.settings == {"restarts": 4, "seed": 3}
    assert result.to_dict()["restarts"] == 4 and result.to_dict()["seed"] == 3


def test_each_restart_ends_in_an_equilibrium():
    """No agent can improve on a restart's final policy by responding alone (checked here
    with the best response, which test_exact checks against enumeration)."""
    model = decpomdp.load("recycling").flatten()
    result = jesp(model, 3, discount=0.9, restarts=1, seed=4)
    for agent in range(model.n_agents):
        _, value = best_response(model, result.policy, agent, 0.9)
        assert value <= result.value + 1e-9


def test_only_the_vocabulary_call_form_is_taken():
    """``discount`` by keyword only, and the seed as ``seed`` (no ``rng=``): anything else
    is refused, the unknown keyword by name."""
    model = decpomdp.load("dectiger").flatten()
    with pytest.raises(TypeError, match="positional"):
        jesp(model, 3, 1.0, restarts=3)
    with pytest.raises(ConfigError, match="unknown option 'rng'"):
        jesp(model, 3, discount=1.0, restarts=3, rng=5)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"restarts": 0}, "restarts"),
        ({"restarts": True}, "restarts"),
        ({"restarts": 2.0}, "restarts"),
        ({"max_rounds": 0}, "max_rounds"),
        ({"seed": -3}, "seed"),
        ({"seed": None}, "seed"),
        ({"discount": 1.01}, "discount"),
        ({"work_limit": -1}, "work_limit"),
    ],
)
def test_jesp_rejects_bad_arguments(kwargs, match):
    model = decpomdp.load("dectiger")
    with pytest.raises(ConfigError, match=match):
        jesp(model, 2, **kwargs)


def test_jesp_reports_progress_without_changing_its_result(monkeypatch):
    model = decpomdp.load("dectiger").flatten()
    plain = jesp(model, 3, discount=1.0, restarts=4, seed=2)
    ticks = iter(range(10**6))
    monkeypatch.setattr(time, "perf_counter", lambda: float(next(ticks)))  # 1 s a call
    reports: list[dict] = []
    watched = jesp(model, 3, discount=1.0, restarts=4, seed=2, progress=reports.append)
    assert watched.stats == plain.stats and watched.value == plain.value
    assert reports[0]["building"] == "JESP's policy tables" and reports[0]["entries"] == 14
    assert [r["restart"] for r in reports[1:]] == [1, 2, 3, 4]
    assert all(r["restarts"] == 4 for r in reports[1:])
    # the best value reported never drops, and the last is at most the final one
    best = [r["best"] for r in reports[1:]]
    assert best == sorted(best) and best[-1] <= plain.value


def test_random_policy_draws_every_action_uniformly():
    model = decpomdp.load("dectiger").flatten()
    policy = random_policy(model, 8, rng=0)  # 255 histories per agent
    counts = np.bincount(policy.actions[0], minlength=3)
    # 255 draws of 3 actions: each count within 5 standard deviations of 85
    assert np.all(np.abs(counts - 85) < 5 * math.sqrt(255 * (1 / 3) * (2 / 3)))
