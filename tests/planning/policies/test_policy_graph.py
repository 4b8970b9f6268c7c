"""Policy graphs and the clustered evaluation against the enumerating one."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import decpomdp
from decpomdp.budget import Budget, BudgetExceeded
from decpomdp.errors import ConfigError
from decpomdp.planning import (
    JointPolicy,
    PolicyGraph,
    evaluate_policy,
    gmaa_ice,
    load_policy,
    save_policy,
)
from decpomdp.planning.local.jesp import random_policy
from decpomdp.planning.policies.evaluate import _stage_rewards_by_histories, stage_rewards
from decpomdp.policy import Policy


def _repetitive_policy(model, horizon, rng):
    """A random policy whose actions depend on few features of the history (shared subtrees)."""
    tables = []
    for k in range(model.n_agents):
        Z, A = model.n_observations[k], model.n_actions[k]
        rule = rng.integers(0, A, size=(horizon, horizon + 1))  # (stage, count of obs 0)
        parts = []
        for t in range(horizon):
            hist = np.arange(Z**t)
            digits = [(hist // Z**j) % Z for j in range(t)]
            zeros = sum((d == 0).astype(int) for d in digits) if t else np.zeros(1, int)
            parts.append(rule[t, zeros])
        tables.append(np.concatenate(parts))
    return JointPolicy(tuple(tables), model.n_actions, model.n_observations, horizon)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 100_000),
    n_states=st.integers(1, 4),
    agents=st.sampled_from(
        [((2, 2), (2, 2)), ((3, 2), (2, 3)), ((2, 2, 2), (2, 1, 2)), ((1, 3), (3, 1))]
    ),
    horizon=st.integers(1, 5),
    repetitive=st.booleans(),
)
def test_clustered_evaluation_equals_enumerating_one(
    random_model, seed, n_states, agents, horizon, repetitive
):
    rng = np.random.default_rng(seed)
    model = random_model(rng, n_states, agents[0], agents[1])
    make = _repetitive_policy if repetitive else random_policy
    policy = make(model, horizon, rng)
    reference = _stage_rewards_by_histories(model, policy)
    np.testing.assert_allclose(stage_rewards(model, policy), reference, rtol=1e-12, atol=1e-12)
    graph = PolicyGraph.from_policy(policy)
    np.testing.assert_allclose(stage_rewards(model, graph), reference, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("problem,horizon", [("dectiger", 5), ("GridSmall", 4), ("recycling", 6)])
def test_clustered_evaluation_of_optimal_policies(problem, horizon):
    model = decpomdp.load(problem).flatten()
    result = gmaa_ice(model, horizon, discount=1.0)
    reference = _stage_rewards_by_histories(model, result.policy)
    np.testing.assert_allclose(stage_rewards(model, result.policy), reference, atol=1e-12)
    assert float(reference.sum()) == pytest.approx(result.value, abs=1e-9)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), horizon=st.integers(1, 5), repetitive=st.booleans())
def test_graph_round_trips_to_the_same_tables(random_model, seed, horizon, repetitive):
    rng = np.random.default_rng(seed)
    model = random_model(rng, 2, (3, 2), (2, 3))
    policy = (_repetitive_policy if repetitive else random_policy)(model, horizon, rng)
    graph = PolicyGraph.from_policy(policy)
    again = graph.to_policy()
    for a, b in zip(policy.actions, again.actions):
        np.testing.assert_array_equal(a, b)
    # merged subtrees: never more nodes than histories, exactly one root
    for k in range(model.n_agents):
        nodes = graph.n_nodes(k)
        assert nodes[0] == 1
        assert all(n <= model.n_observations[k] ** t for t, n in enumerate(nodes))
    obs = [int(z) for z in rng.integers(0, 2, size=horizon - 1)]
    assert graph.action(0, obs) == policy.action(0, obs)


def test_repetitive_policies_share_subtrees():
    model = decpomdp.load("dectiger").flatten()
    policy = JointPolicy.constant(model, 8, (0, 0))
    graph = PolicyGraph.from_policy(policy)
    assert graph.n_nodes(0) == [1] * 8  # one node per stage instead of 2^t


def test_graph_json_round_trip(tmp_path):
    model = decpomdp.load("broadcastChannel").flatten()
    result = gmaa_ice(model, 30, discount=1.0)
    assert isinstance(result.policy, PolicyGraph)  # 2^30 histories: no tables
    path = tmp_path / "g.json"
    save_policy(path, {"policy": result.policy.to_dict()})
    again = load_policy(path)
    assert isinstance(again, PolicyGraph)
    assert evaluate_policy(model, again, 1.0) == pytest.approx(result.value, abs=1e-12)


def test_a_graph_policy_runs_in_the_one_simulator():
    """GMAA*'s PolicyGraph is a Policy: decpomdp.evaluation.evaluate runs it, and the mean
    of 2000 episodes is within its 99.9% interval of the graph's exact value."""
    from decpomdp.evaluation import evaluate

    model = decpomdp.load("broadcastChannel")
    result = gmaa_ice(model, 30, discount=1.0)
    assert isinstance(result.policy, PolicyGraph) and isinstance(result.policy, Policy)
    scores = evaluate(model, result.policy, episodes=2000, test_steps=30, discount=1.0, seed=1)
    half = 3.2905 * scores.std(ddof=1) / np.sqrt(scores.size)
    assert abs(scores.mean() - result.value) <= half


def test_monte_carlo_is_the_same_for_tables_and_graph():
    from decpomdp.evaluation import evaluate

    model = decpomdp.load("dectiger").flatten()
    policy = gmaa_ice(model, 4, discount=1.0).policy
    graph = PolicyGraph.from_policy(policy)
    a = evaluate(model, policy, episodes=500, test_steps=4, discount=1.0, seed=3)
    b = evaluate(model, graph, episodes=500, test_steps=4, discount=1.0, seed=3)
    np.testing.assert_array_equal(a, b)  # the same actions on the same draws


def test_long_horizon_evaluation_is_cheap():
    # broadcastChannel h = 16 needed 8 GiB (all 2^15 x 2^15 joint histories); 15: masplan.org
    model = decpomdp.load("broadcastChannel").flatten()
    result = gmaa_ice(model, 15, discount=1.0)
    assert result.optimal and result.stats["policy_nodes"] == [1, 1]
    assert result.value == pytest.approx(13.79, abs=1e-6)


def test_evaluation_keeps_a_budget():
    model = decpomdp.load("dectiger").flatten()
    policy = random_policy(model, 6, 0)
    with pytest.raises(BudgetExceeded):
        evaluate_policy(model, policy, 1.0, budget=Budget(memory_limit=1024))


def test_graph_validation():
    with pytest.raises(ConfigError, match="stage 0"):
        PolicyGraph(((np.zeros(2, int),),), ((),), (2,), (2,), 1)
    with pytest.raises(ConfigError, match="successors must lie"):
        PolicyGraph(
            ((np.zeros(1, int), np.zeros(1, int)),), ((np.array([[0, 3]]),),), (2,), (2,), 2
        )


@pytest.mark.parametrize("horizon,published", [(20, 18.313228), (50, 45.501604)])
def test_broadcast_channel_reaches_the_published_optima(horizon, published):
    # masplan.org/optimal_values (OWS2009 at 20, SOA2011 at 50), six decimals
    model = decpomdp.load("broadcastChannel").flatten()
    result = gmaa_ice(model, horizon, discount=1.0)
    assert result.optimal and result.budget is None
    assert result.value == pytest.approx(published, abs=1e-6)
    assert evaluate_policy(model, result.policy, 1.0) == pytest.approx(result.value, abs=1e-9)


def test_concatenated_graphs_reset_every_agent_at_each_join():
    """Stage t of the result is the graph's own stage since its start: an agent's action
    depends only on what it saw since the last reset, whatever it saw before."""
    from decpomdp.planning.policies.trees import concatenate, truncate

    model = decpomdp.load("dectiger").flatten()
    rng = np.random.default_rng(3)
    parts = [PolicyGraph.from_policy(random_policy(model, h, rng)) for h in (3, 2, 3)]
    whole = concatenate(parts)
    assert whole.horizon == 8
    starts = [0, 3, 5]
    for k in range(model.n_agents):
        for obs in np.ndindex(*(2,) * 7):
            for t in range(8):
                j = max(i for i, s in enumerate(starts) if s <= t)
                since = list(obs[starts[j]:t])
                assert whole.action(k, list(obs[:t])) == parts[j].action(k, since)
    np.testing.assert_equal(truncate(whole, 3).to_policy().actions, parts[0].to_policy().actions)
    with pytest.raises(ConfigError):
        truncate(whole, 9)
    with pytest.raises(ConfigError):
        concatenate([])
    other = PolicyGraph.from_policy(random_policy(decpomdp.load("relay4").flatten(), 2, rng))
    with pytest.raises(ConfigError):
        concatenate([parts[0], other])


def test_a_concatenated_policy_is_worth_its_periods_values():
    """V(pi_0 pi_1) = V(pi_0; b0) + gamma^{H_0} V(pi_1; b_1), b_1 the state distribution
    pi_0 leaves: the periods' values from their own start distributions add up."""
    import dataclasses

    from decpomdp.planning.policies.evaluate import state_distribution
    from decpomdp.planning.policies.trees import concatenate

    model = decpomdp.load("relay4").flatten()
    rng = np.random.default_rng(5)
    first, second = (PolicyGraph.from_policy(random_policy(model, h, rng)) for h in (3, 4))
    gamma = 0.9
    b1 = state_distribution(model, first)
    later = dataclasses.replace(model, b0=b1, validate=False)
    parts = evaluate_policy(model, first, gamma) + gamma**3 * evaluate_policy(later, second, gamma)
    whole = concatenate([first, second])
    assert evaluate_policy(model, whole, gamma) == pytest.approx(parts, abs=1e-10)
    assert float(_stage_rewards_by_histories(model, whole.to_policy())
                 @ gamma ** np.arange(7)) == pytest.approx(parts, abs=1e-10)
