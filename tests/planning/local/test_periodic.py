"""Periodic JESP: its value is the exact value of one decentralized policy of horizon H, which
the periods' values, an enumerating evaluator and Monte Carlo confirm; never above the optimum."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import decpomdp
from decpomdp.errors import ConfigError
from decpomdp.evaluation import evaluate
from decpomdp.planning import evaluate_policy, gmaa_ice, jesp, plan
from decpomdp.planning.local.periodic import period_lengths, periodic
from decpomdp.planning.policies.evaluate import _stage_rewards_by_histories, state_distribution
from decpomdp.planning.policies.trees import PolicyGraph, truncate
from decpomdp.statistics import Summary


@pytest.fixture(scope="module")
def relay4():
    return decpomdp.load("relay4").flatten()


def test_period_lengths():
    assert period_lengths(50, 8) == [8] * 6 + [2]
    assert period_lengths(16, 8) == [8, 8]
    assert period_lengths(3, 8) == [3]


def _periods(policy: PolicyGraph, lengths: list[int]) -> list[PolicyGraph]:
    """The periods' graphs, cut back out of the whole graph."""
    out, start = [], 0
    for length in lengths:
        acts = tuple(a[start:start + length] for a in policy.actions)
        succ = tuple(s[start:start + length - 1] for s in policy.successors)
        out.append(PolicyGraph(acts, succ, policy.n_actions, policy.n_observations, length))
        start += length
    return out


def test_value_is_the_whole_policys_and_the_periods_add_up(relay4):
    gamma = 0.95
    r = periodic(relay4, 14, discount=gamma, period=4, restarts=3, passes=1, seed=2)
    assert r.policy.horizon == 14 and r.stats["periods"] == [4, 4, 4, 2]
    assert r.value == pytest.approx(evaluate_policy(relay4, r.policy, gamma), abs=1e-12)
    # the periods, each from the state distribution the ones before it leave
    b, total, t = relay4.b0, 0.0, 0
    for graph, v in zip(_periods(r.policy, r.stats["periods"]), r.stats["period_values"]):
        start = dataclasses.replace(relay4, b0=b, validate=False)
        assert evaluate_policy(start, graph, gamma) == pytest.approx(v, abs=1e-12)
        total += gamma**t * v
        b, t = state_distribution(start, graph), t + graph.horizon
    assert total == pytest.approx(r.value, abs=1e-10)
    # each period resets every agent: the successors out of a period's last stage are its root
    for k in range(relay4.n_agents):
        for t in (3, 7, 11):
            assert not r.policy.successors[k][t].any()


def test_value_equals_the_enumerating_evaluator(relay4):
    r = periodic(relay4, 6, discount=0.9, period=3, restarts=2, passes=2, seed=0)
    rewards = _stage_rewards_by_histories(relay4, r.policy.to_policy())
    assert float(rewards @ 0.9 ** np.arange(6)) == pytest.approx(r.value, abs=1e-10)


def test_monte_carlo_confirms_the_exact_value_at_50_steps(relay4):
    r = periodic(relay4, 50, discount=0.95, period=6, restarts=4, seed=0)
    assert r.value > 0  # a policy that exchanges: far above never exchanging's -18.46
    scores = Summary.of(evaluate(relay4, r.policy, test_steps=50, episodes=4000,
                                 discount=0.95, seed=17))
    assert abs(scores.mean - r.value) <= 4 * scores.stderr, (scores, r.value)


@pytest.mark.parametrize("problem,horizon,period,discount", [
    ("dectiger", 4, 2, 1.0), ("relay4", 4, 2, 0.95), ("relay4", 6, 4, 0.95),
    ("broadcastChannel", 5, 2, 1.0),
])
def test_never_above_the_optimum(problem, horizon, period, discount):
    model = decpomdp.load(problem).flatten()
    optimum = gmaa_ice(model, horizon, discount=discount).value
    r = periodic(model, horizon, discount=discount, period=period, restarts=5, seed=0)
    assert r.value <= optimum + 1e-9
    assert not r.optimal and math.isnan(r.upper)
    # the first period, from b0 at its own horizon, is no better than that horizon's optimum
    assert r.stats["period_values"][0] <= gmaa_ice(model, period, discount=discount).value + 1e-9


def test_one_period_is_plain_jesp(relay4):
    a = periodic(relay4, 5, discount=0.95, period=8, restarts=4, passes=1, seed=3)
    b = jesp(relay4, 5, discount=0.95, restarts=4, seed=3)
    assert a.value == b.value
    np.testing.assert_equal(a.policy.to_policy().actions, b.policy.actions)


def test_without_replanning_every_period_runs_the_first_periods_policy(relay4):
    r = periodic(relay4, 11, discount=0.95, period=4, restarts=2, replan=False, seed=0)
    first, second, last = _periods(r.policy, r.stats["periods"])
    for k in range(relay4.n_agents):
        np.testing.assert_equal(first.actions[k], second.actions[k])
        np.testing.assert_equal(truncate(first, 3).actions[k], last.actions[k])
    assert r.stats["searches"] == r.settings["passes"] and r.settings["replan"] is False


def test_later_periods_are_no_worse_than_repeating_an_earlier_periods_policy(relay4):
    """Each period's search climbs from the policies planned before it."""
    r = periodic(relay4, 24, discount=0.95, period=6, restarts=3, passes=1, seed=4)
    graphs = _periods(r.policy, r.stats["periods"])
    b = relay4.b0
    for j, graph in enumerate(graphs):
        start = dataclasses.replace(relay4, b0=b, validate=False)
        for earlier in graphs[:j]:
            assert evaluate_policy(start, earlier, 0.95) <= r.stats["period_values"][j] + 1e-9
        b = state_distribution(start, graph)


def test_a_work_budget_leaves_a_complete_policy(relay4):
    r = periodic(relay4, 20, discount=0.95, period=4, restarts=3, work_limit=7, seed=0)
    assert r.budget == "work" and r.work <= 7 and r.policy.horizon == 20
    assert r.stats["completed_periods"] < len(r.stats["periods"])
    assert r.value == pytest.approx(evaluate_policy(relay4, r.policy, 0.95), abs=1e-12)


def test_reproducible_from_its_seed_and_registered(relay4):
    a = plan(relay4, 12, "periodic", discount=0.95, period=4, restarts=2, seed=5)
    b = periodic(relay4, 12, discount=0.95, period=4, restarts=2, seed=5)
    assert a.value == b.value and a.stats == b.stats and a.method == "periodic"
    assert a.work_unit == "best responses" and a.settings == {
        "period": 4, "restarts": 2, "passes": 2, "replan": True, "seed": 5}


@pytest.mark.parametrize("bad", [{"period": 0}, {"restarts": 0}, {"passes": 0},
                                 {"max_rounds": 0}, {"replan": "yes"}, {"period": 2.5}])
def test_bad_options_raise_config_error(relay4, bad):
    with pytest.raises(ConfigError):
        periodic(relay4, 6, discount=0.95, **bad)


def test_the_registry_refuses_periods_whose_trees_are_too_large():
    from decpomdp.planning import PLANNERS

    model = decpomdp.load("relay4")
    entry = PLANNERS["periodic"]
    assert entry.applicable(model, (50, 0.95), {"period": 8}) is None
    assert "max_tree_nodes" in entry.applicable(model, (50, 0.95),
                                                {"period": 12, "max_tree_nodes": 100_000})
