"""Exact policy evaluation against an independent recursion and against Monte Carlo."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import decpomdp
from decpomdp.errors import ConfigError
from decpomdp.evaluation import evaluate
from decpomdp.models.joint import joint_index
from decpomdp.planning import (
    JointPolicy,
    evaluate_policy,
    gmaa_ice,
    load_policy,
    save_policy,
)
from decpomdp.planning.local.jesp import random_policy
from decpomdp.planning.policies.evaluate import stage_rewards
from decpomdp.statistics import Summary


def _reference_value(model, policy, gamma):
    """Sum over every joint observation sequence, written as directly as possible."""
    n = model.n_agents
    Zs = model.n_observations

    def act(k, obs):
        return policy.action(k, obs)

    total = 0.0

    def recurse(t, belief_weight, obs_seqs):
        nonlocal total
        # belief_weight[s] = P(s_t = s, observation histories so far)
        a = joint_index([act(k, obs_seqs[k]) for k in range(n)], model.n_actions)
        total += gamma**t * float(belief_weight @ model.R[a])
        if t + 1 == policy.horizon:
            return
        for z in range(model.n_joint_observations):
            nxt = (belief_weight @ model.T[a]) * model.O[a][:, z]
            if nxt.sum() == 0:
                continue
            comps = np.unravel_index(z, Zs)
            recurse(t + 1, nxt, [obs_seqs[k] + [int(comps[k])] for k in range(n)])

    recurse(0, model.b0.copy(), [[] for _ in range(n)])
    return total


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n_states=st.integers(1, 3),
    agents=st.sampled_from([((2, 2), (2, 2)), ((3, 1), (2, 2)), ((2, 2, 1), (1, 2, 2))]),
    horizon=st.integers(1, 3),
)
def test_exact_evaluation_equals_reference_recursion(random_model, seed, n_states, agents, horizon):
    rng = np.random.default_rng(seed)
    model = random_model(rng, n_states, agents[0], agents[1])
    policy = random_policy(model, horizon, rng)
    assert evaluate_policy(model, policy) == pytest.approx(
        _reference_value(model, policy, model.discount), abs=1e-10
    )


def test_monte_carlo_agrees_with_exact_value_within_its_interval():
    model = decpomdp.load("dectiger").flatten()
    policy = gmaa_ice(model, 4, discount=1.0).policy
    exact = evaluate_policy(model, policy, 1.0)
    mc = Summary.of(evaluate(model, policy, test_steps=4, episodes=20_000, discount=1.0,
                             seed=12345))
    assert mc.ci95[0] <= exact <= mc.ci95[1]
    assert mc.stderr > 0


def test_monte_carlo_with_realized_rewards_on_the_paper_grid():
    model = decpomdp.load("paper-grid").flatten()  # rewards depend on the end state
    policy = random_policy(model, 4, rng=3)
    exact = evaluate_policy(model, policy, 0.95)
    mc = Summary.of(evaluate(model, policy, test_steps=4, episodes=20_000, discount=0.95,
                             seed=7))
    assert abs(mc.mean - exact) <= 3.3 * mc.stderr


def test_per_stage_rewards_sum_to_the_value():
    model = decpomdp.load("dectiger").flatten()
    policy = JointPolicy.constant(model, 5, (0, 0))  # always listen
    stages = stage_rewards(model, policy)
    np.testing.assert_allclose(stages, -2.0)
    assert evaluate_policy(model, policy, 0.5) == pytest.approx(-2 * (1 - 0.5**5) / 0.5)


def test_policy_round_trips_through_json(tmp_path):
    model = decpomdp.load("dectiger").flatten()
    policy = gmaa_ice(model, 3, discount=1.0).policy
    path = tmp_path / "p.json"
    save_policy(path, {"policy": policy.to_dict(), "value": 1.0})
    again = load_policy(path)
    for a, b in zip(policy.actions, again.actions):
        np.testing.assert_array_equal(a, b)
    assert json.loads(path.read_text())["value"] == 1.0
    assert not list(tmp_path.glob(".tmp-*"))


def test_policy_tables_are_checked():
    with pytest.raises(ConfigError, match="shape"):
        JointPolicy((np.zeros(2, int), np.zeros(3, int)), (3, 3), (2, 2), 2)
    with pytest.raises(ConfigError, match="actions must lie"):
        JointPolicy((np.full(3, 5), np.zeros(3, int)), (3, 3), (2, 2), 2)


def test_action_lookup_follows_the_history_indexing():
    tables = (np.arange(7) % 3, np.zeros(7, int))
    policy = JointPolicy(tables, (3, 3), (2, 2), 3)
    for t in range(3):
        for obs in itertools.product(range(2), repeat=t):
            h = 0
            for z in obs:
                h = 2 * h + z
            assert policy.action(0, list(obs)) == tables[0][(2**t - 1) + h]


def _reference_end_state(model, policy):
    """``P(s_H)`` summed over every joint observation sequence, as directly as possible."""
    n, Zs = model.n_agents, model.n_observations
    out = np.zeros(model.n_states)

    def recurse(t, weight, obs_seqs):
        nonlocal out
        a = joint_index([policy.action(k, obs_seqs[k]) for k in range(n)], model.n_actions)
        if t + 1 == policy.horizon:
            out = out + weight @ model.T[a]
            return
        for z in range(model.n_joint_observations):
            nxt = (weight @ model.T[a]) * model.O[a][:, z]
            if nxt.sum() > 0:
                comps = np.unravel_index(z, Zs)
                recurse(t + 1, nxt, [obs_seqs[k] + [int(comps[k])] for k in range(n)])

    recurse(0, model.b0.copy(), [[] for _ in range(n)])
    return out


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n_states=st.integers(1, 3),
    agents=st.sampled_from([((2, 2), (2, 2)), ((3, 1), (2, 2)), ((2, 2, 1), (1, 2, 2))]),
    horizon=st.integers(1, 3),
)
def test_state_distribution_equals_reference_recursion(random_model, seed, n_states, agents,
                                                       horizon):
    from decpomdp.planning.policies.evaluate import state_distribution

    rng = np.random.default_rng(seed)
    model = random_model(rng, n_states, agents[0], agents[1])
    policy = random_policy(model, horizon, rng)
    end = state_distribution(model, policy)
    np.testing.assert_allclose(end, _reference_end_state(model, policy), atol=1e-12)
    assert end.sum() == pytest.approx(1.0, abs=1e-12)


def test_state_distribution_of_relay4_keeps_the_state_when_sensing():
    """Sensing leaves relay4's state where it is; shuffling both agents makes it uniform."""
    from decpomdp.planning.policies.evaluate import state_distribution

    model = decpomdp.load("relay4").flatten()
    sense, shuffle = model.action_names[0].index("sense"), model.action_names[0].index("shuffle")
    np.testing.assert_allclose(
        state_distribution(model, JointPolicy.constant(model, 3, (sense, sense))), model.b0)
    np.testing.assert_allclose(
        state_distribution(model, JointPolicy.constant(model, 1, (shuffle, shuffle))),
        np.full(4, 0.25))
