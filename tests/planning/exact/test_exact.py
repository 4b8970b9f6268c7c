"""GMAA*-ICE against brute force on random models, its pieces, its time limit, and the
planner vocabulary (SPEC 10) of the exact planner, brute force and the best response."""

from __future__ import annotations

import itertools
import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import decpomdp
from decpomdp.errors import ConfigError
from decpomdp.planning import (
    JointPolicy,
    PlanResult,
    PolicyGraph,
    best_response,
    brute_force,
    evaluate_policy,
    gmaa_ice,
)
from decpomdp.planning.bayes.game import BGEnumerator
from decpomdp.planning.bayes.heuristics import Heuristic
from decpomdp.planning.bayes.types import cluster_types
from decpomdp.planning.exact.bruteforce import DEFAULT_WORK_LIMIT, count_policies
from decpomdp.planning.local.jesp import random_policy
from decpomdp.policy import Policy

#: Dec-Tiger's published optimum at horizon 3, undiscounted (MADP; masplan.org).
TIGER_3 = 5.1908125


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 100_000),
    n_states=st.integers(1, 3),
    n_actions=st.tuples(st.integers(1, 3), st.integers(1, 2)),
    n_obs=st.tuples(st.integers(1, 2), st.integers(1, 2)),
    horizon=st.integers(1, 3),
    discount=st.sampled_from([1.0, 0.9]),
    heuristic=st.sampled_from(["auto", "qpomdp", "qmdp"]),
)
def test_exact_equals_brute_force_on_random_models(
    random_model, seed, n_states, n_actions, n_obs, horizon, discount, heuristic
):
    model = random_model(np.random.default_rng(seed), n_states, n_actions, n_obs)
    oracle = brute_force(model, horizon, discount=discount, work_limit=3000)
    if not oracle.optimal:
        # too many policies for the oracle: its work limit stopped it where it says
        assert oracle.budget == "work" and oracle.work == 3000
        return
    result = gmaa_ice(model, horizon, discount=discount, heuristic=heuristic)
    assert result.optimal
    assert result.value == pytest.approx(oracle.value, abs=1e-9)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 100_000), horizon=st.integers(1, 2))
def test_exact_equals_brute_force_with_three_agents(random_model, seed, horizon):
    model = random_model(np.random.default_rng(seed), 2, (2, 2, 1), (2, 1, 2))
    oracle = brute_force(model, horizon, exhaustive=True)
    assert oracle.optimal
    assert gmaa_ice(model, horizon).value == pytest.approx(oracle.value, abs=1e-9)


def test_best_response_brute_force_equals_exhaustive_enumeration(random_model):
    model = random_model(np.random.default_rng(5), 2, (2, 2), (2, 2))
    for horizon in (1, 2):
        a = brute_force(model, horizon, exhaustive=True).value
        b = brute_force(model, horizon).value
        assert a == pytest.approx(b, abs=1e-12)


def test_best_response_beats_every_alternative(random_model):
    model = random_model(np.random.default_rng(11), 3, (2, 2), (2, 2))
    policy = random_policy(model, 2, rng=1)
    response, value = best_response(model, policy, 0)
    assert evaluate_policy(model, response) == pytest.approx(value, abs=1e-12)
    for table in itertools.product(range(2), repeat=3):
        other = type(policy)((np.array(table), policy.actions[1]), (2, 2), (2, 2), 2)
        assert evaluate_policy(model, other) <= value + 1e-12


def test_bg_enumerator_yields_every_policy_in_decreasing_order():
    rng = np.random.default_rng(0)
    sizes, actions = (2, 3), (2, 2)
    u = rng.normal(size=(6, 4))
    bg = BGEnumerator(u, sizes, actions)
    scores = []
    while (found := bg.next()) is not None:
        scores.append(found[0])
    assert len(scores) == 2**2 * 2**3
    assert all(x >= y - 1e-12 for x, y in zip(scores, scores[1:]))
    brute = []
    for b1 in itertools.product(range(2), repeat=2):
        for b2 in itertools.product(range(2), repeat=3):
            brute.append(sum(u[i * 3 + j, b1[i] * 2 + b2[j]] for i in range(2) for j in range(3)))
    np.testing.assert_allclose(sorted(scores), sorted(brute))
    best = BGEnumerator(u, sizes, actions).best()
    assert best[0] == pytest.approx(max(brute))
    assert BGEnumerator(u, sizes, actions).best(threshold=max(brute) + 1) is None


def test_clustering_merges_equivalent_histories_and_keeps_the_distribution():
    # agent 1's types 0 and 2 have the same conditional over (state, agent 2's types)
    P = np.zeros((3, 2, 2))
    P[0] = [[0.1, 0.05], [0.0, 0.05]]
    P[2] = 2 * P[0]
    P[1] = [[0.0, 0.1], [0.2, 0.0]]
    P /= P.sum()
    Q, relabel = cluster_types(P)
    assert Q.shape[0] == 2
    assert relabel[0][0] == relabel[0][2] != relabel[0][1]
    np.testing.assert_allclose(Q.sum(axis=0), P.sum(axis=0))
    np.testing.assert_allclose(Q[relabel[0][0]], P[0] + P[2])


def test_zero_probability_types_are_dropped():
    P = np.zeros((2, 2, 1))
    P[0, 0, 0] = P[0, 1, 0] = 0.5
    Q, relabel = cluster_types(P)
    assert relabel[0][1] == -1 and Q.shape[0] == 1


def test_time_limit_returns_best_found_and_says_it_is_not_optimal(ticking_clock):
    model = decpomdp.load("dectiger").flatten()
    start = ticking_clock.now()
    result = gmaa_ice(model, 8, discount=1.0, time_limit=0.5)
    assert ticking_clock.now() - start < 30
    assert not result.optimal and result.budget == "time" and not result.complete
    assert result.upper >= result.value
    assert evaluate_policy(model, result.policy, 1.0) == pytest.approx(result.value)


def test_transition_independent_model_is_flattened():
    model = decpomdp.load("paper-grid")
    assert gmaa_ice(model, 2, discount=0.95).value == pytest.approx(-1.95)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"horizon": 0}, "horizon"),
        ({"horizon": 2.5}, "horizon"),
        ({"horizon": True}, "horizon"),
        ({"discount": 1.5}, "discount"),
        ({"discount": -0.1}, "discount"),
        ({"discount": float("nan")}, "discount"),
        ({"heuristic": "nope"}, "heuristic"),
        ({"seed": -1}, "seed"),
        ({"seed": "seven"}, "seed"),
        ({"work_limit": 0}, "work_limit"),
        ({"time_limit": -1.0}, "time_limit"),
    ],
)
def test_bad_arguments_raise_config_errors(kwargs, match):
    model = decpomdp.load("dectiger")
    args = {"horizon": 2, **kwargs}
    with pytest.raises(ConfigError, match=match):
        gmaa_ice(model, args.pop("horizon"), **args)


def test_q_bg_needs_two_agents_and_says_so(random_model):
    model = random_model(np.random.default_rng(0), 2, (2, 2, 1), (2, 1, 2))
    with pytest.raises(ConfigError, match="two agents"):
        gmaa_ice(model, 2, heuristic="qbg")
    with pytest.raises(ConfigError, match="two agents"):
        Heuristic(model, 1.0, "qbg")
    with pytest.raises(ConfigError, match="unknown heuristic"):
        Heuristic(model, 1.0, "qbest")


def test_a_non_model_is_a_config_error():
    with pytest.raises(ConfigError, match="model"):
        gmaa_ice("dectiger", 2)


def test_discount_is_a_keyword_and_the_default_is_the_model_s():
    model = decpomdp.load("dectiger")  # its own discount is 1
    assert gmaa_ice(model, 3, discount=0.95).value == pytest.approx(4.39470828125, abs=1e-9)
    assert gmaa_ice(model, 3).value == pytest.approx(TIGER_3, abs=1e-9)
    with pytest.raises(TypeError, match="positional"):
        gmaa_ice(model, 3, 0.95)
    with pytest.raises(ConfigError, match="unknown option 'heuristics'"):
        gmaa_ice(model, 3, heuristics="qbg")


def test_the_result_speaks_the_planner_vocabulary():
    model = decpomdp.load("dectiger").flatten()
    result = gmaa_ice(model, 4, discount=1.0, seed=5)
    assert isinstance(result, PlanResult) and isinstance(result.policy, Policy)
    assert result.method == "exact" and result.optimal and result.budget is None
    assert result.complete
    assert result.upper == result.value
    assert result.value == pytest.approx(evaluate_policy(model, result.policy, 1.0), abs=1e-12)
    # one unit per step: each child generated, each last-stage BG solved, and each node
    # found exhausted (at most once per node expanded)
    steps = result.stats["children_generated"] + result.stats["last_stage_bgs"]
    assert result.work_unit == "BG solutions"
    assert steps <= result.work <= steps + result.stats["nodes_expanded"]
    assert result.settings == {"heuristic": "qbg", "seed": 5}
    record = result.to_dict()
    assert record["heuristic"] == "qbg" and record["work"] == result.work
    assert record["upper_bound"] == record["upper"] == result.value
    # the seed is recorded, not used: every seed gives the same result
    other = gmaa_ice(model, 4, discount=1.0, seed=np.random.default_rng(9))
    assert other.value == result.value and other.settings["seed"] is None
    assert other.stats == result.stats


def test_monte_carlo_of_the_optimal_policy_agrees_with_its_exact_value():
    """The one Monte Carlo path (decpomdp.evaluation.evaluate) runs GMAA*'s policy as it
    is, and its mean is within its 99.9% interval of the exact and published optimum."""
    from decpomdp.evaluation import evaluate

    model = decpomdp.load("dectiger")
    result = gmaa_ice(model, 3, discount=1.0)
    assert result.value == pytest.approx(TIGER_3, abs=1e-9)
    scores = evaluate(model, result.policy, episodes=20000, test_steps=3, discount=1.0, seed=1)
    assert scores.shape == (1, 20000)
    half = 3.2905 * scores.std(ddof=1) / math.sqrt(scores.size)  # z of a two-sided 99.9%
    assert abs(scores.mean() - TIGER_3) <= half
    assert abs(scores.mean() - result.value) <= half


def test_a_policy_cannot_act_past_its_horizon():
    model = decpomdp.load("dectiger").flatten()
    policy = gmaa_ice(model, 2, discount=1.0).policy
    policy.reset()
    for _ in range(2):
        policy.observe(policy.act(np.zeros(2)), np.zeros(2, np.int64), 0.0)
    with pytest.raises(ConfigError, match="horizon"):
        policy.act(np.zeros(2))


# -- brute force ------------------------------------------------------------------------


def test_brute_force_counts_its_evaluations_as_work():
    model = decpomdp.load("dectiger").flatten()
    answered = brute_force(model, 2, discount=1.0)
    exhaustive = brute_force(model, 2, discount=1.0, exhaustive=True)
    # Dec-Tiger: 3 actions and 1 + 2 histories per agent, 27 trees each
    assert count_policies(model, 2) == [27, 27]
    assert (answered.work, answered.stats["evaluated"]) == (27, 27)
    assert (exhaustive.work, exhaustive.stats["evaluated"]) == (27 * 27, 27 * 27)
    for result in (answered, exhaustive):
        assert result.method == "bruteforce" and result.work_unit == "evaluations"
        assert result.optimal and result.upper == result.value == pytest.approx(-4.0)
        assert result.settings == {"seed": 0} and isinstance(result.policy, Policy)


def test_brute_force_has_a_default_work_limit():
    model = decpomdp.load("dectiger").flatten()
    total = count_policies(model, 2)[0]  # agent 0's 27 trees; agent 1 best-responds
    # a limit of exactly the enumeration's size does not bind; one fewer does
    assert brute_force(model, 2, discount=1.0).stats["budget"] is None
    assert DEFAULT_WORK_LIMIT == 2_000_000
    full = brute_force(model, 2, discount=1.0, work_limit=total)
    assert full.optimal and full.budget is None and full.work == total
    short = brute_force(model, 2, discount=1.0, work_limit=total - 1)
    assert short.budget == "work" and short.work == total - 1 and not short.optimal
    assert math.isnan(short.upper) and short.complete  # a work stop is deterministic
    # horizon 3 (2187 trees): the value is the best of the part enumerated, the best
    # response to each of agent 0's first 40 trees (enumerated here, in the same order)
    tables = itertools.islice(itertools.product(range(3), repeat=7), 40)
    best = max(
        best_response(model, JointPolicy((np.array(t), np.zeros(7, int)), (3, 3), (2, 2), 3),
                      1, 1.0)[1]
        for t in tables
    )
    head = brute_force(model, 3, discount=1.0, work_limit=40)
    assert head.budget == "work" and head.work == head.stats["evaluated"] == 40
    assert head.stats["evaluations"] == 2187
    assert head.value == pytest.approx(best, abs=1e-12) and head.value < TIGER_3
    assert evaluate_policy(model, head.policy, 1.0) == pytest.approx(head.value, abs=1e-12)
    # a ready budget is the same limit
    again = brute_force(model, 3, discount=1.0, budget=decpomdp.Budget(work_limit=40))
    assert again.value == head.value and again.work == 40


def test_brute_force_bad_arguments():
    model = decpomdp.load("dectiger")
    with pytest.raises(ConfigError, match="work_limit"):
        brute_force(model, 2, work_limit=0)
    with pytest.raises(ConfigError, match="horizon"):
        brute_force(model, 0)
    with pytest.raises(ConfigError, match="discount"):
        brute_force(model, 2, discount=2.0)
    with pytest.raises(TypeError, match="positional"):
        brute_force(model, 2, 1.0)


def test_brute_force_reports_progress_without_changing_its_result(monkeypatch):
    model = decpomdp.load("dectiger").flatten()
    plain = brute_force(model, 3, discount=1.0, work_limit=30)
    ticks = iter(range(10**6))
    monkeypatch.setattr(time, "perf_counter", lambda: float(next(ticks)))  # 1 s a call
    reports: list[dict] = []
    watched = brute_force(model, 3, discount=1.0, work_limit=30, progress=reports.append)
    assert watched.value == plain.value and watched.work == plain.work == 30
    assert [r["done"] for r in reports] == list(range(1, 31))
    assert all(r["total"] == 2187 for r in reports)
    assert reports[-1]["best"] == pytest.approx(plain.value)


# -- the best response ---------------------------------------------------------------------


def test_best_response_rejects_what_does_not_fit(random_model):
    model = decpomdp.load("dectiger").flatten()
    policy = random_policy(model, 2, rng=0)
    with pytest.raises(ConfigError, match="agent"):
        best_response(model, policy, 2)
    with pytest.raises(ConfigError, match="agent"):
        best_response(model, policy, -1)
    with pytest.raises(ConfigError, match="JointPolicy"):
        best_response(model, PolicyGraph.from_policy(policy), 0)
    with pytest.raises(ConfigError, match="discount"):
        best_response(model, policy, 0, 1.5)
    other = random_model(np.random.default_rng(0), 2, (2, 2), (2, 2))
    with pytest.raises(ConfigError, match="actions"):
        best_response(other, policy, 0)


def test_bg_enumerator_rejects_a_payoff_table_of_the_wrong_shape():
    with pytest.raises(ConfigError, match="shape"):
        BGEnumerator(np.zeros((6, 3)), (2, 3), (2, 2))
    with pytest.raises(ConfigError, match="NaN"):
        BGEnumerator(np.full((6, 4), np.nan), (2, 3), (2, 2))
