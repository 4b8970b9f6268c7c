"""GMAA*-ICE against brute force on random models, its pieces, and its time limit."""

from __future__ import annotations

import itertools
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import decpomdp
from decpomdp.planning import best_response, brute_force, evaluate_policy, gmaa_ice
from decpomdp.planning.bayesian_game import BGEnumerator
from decpomdp.planning.gmaa import cluster_types
from decpomdp.planning.jesp import random_policy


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
    try:
        oracle = brute_force(model, horizon, discount, max_evaluations=3000)
    except ValueError:
        return  # too many policies for the oracle
    result = gmaa_ice(model, horizon, discount, heuristic=heuristic)
    assert result.optimal
    assert result.value == pytest.approx(oracle.value, abs=1e-9)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 100_000), horizon=st.integers(1, 2))
def test_exact_equals_brute_force_with_three_agents(random_model, seed, horizon):
    model = random_model(np.random.default_rng(seed), 2, (2, 2, 1), (2, 1, 2))
    oracle = brute_force(model, horizon, exhaustive=True)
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


def test_time_limit_returns_best_found_and_says_it_is_not_optimal():
    model = decpomdp.load("dectiger").flatten()
    start = time.perf_counter()
    result = gmaa_ice(model, 8, 1.0, time_limit=0.5)
    assert time.perf_counter() - start < 30
    assert not result.optimal
    assert result.upper_bound >= result.value
    assert evaluate_policy(model, result.policy, 1.0) == pytest.approx(result.value)


def test_transition_independent_model_is_flattened():
    model = decpomdp.load("paper-grid")
    assert gmaa_ice(model, 2, 0.95).value == pytest.approx(-1.95)


def test_bad_arguments():
    model = decpomdp.load("dectiger")
    with pytest.raises(ValueError, match="horizon"):
        gmaa_ice(model, 0)
    with pytest.raises(ValueError, match="discount"):
        gmaa_ice(model, 2, 1.5)
    with pytest.raises(ValueError, match="heuristic"):
        gmaa_ice(model, 2, heuristic="nope")
