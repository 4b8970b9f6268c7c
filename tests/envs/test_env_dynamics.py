"""decpomdp.envs: the simulated transitions, observations and rewards follow the model."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pettingzoo", reason="the envs extra (pettingzoo) is not installed")

from decpomdp.envs import parallel_env  # noqa: E402
from decpomdp.models.joint import joint_index  # noqa: E402


def _within(counts: np.ndarray, p: np.ndarray) -> None:
    """Empirical frequencies of ``counts`` agree with ``p`` within 5 standard errors."""
    n = counts.sum()
    freq = counts / n
    tol = 5 * np.sqrt(p * (1 - p) / n) + 1e-12
    assert np.all(np.abs(freq - p) <= tol), (freq, p, tol)


@pytest.mark.parametrize("name", ["dectiger", "three-agents"])
def test_empirical_transitions_observations_rewards(name, three_agents):
    env = parallel_env(three_agents if name == "three-agents" else name)
    model = env.model
    A, S, Z = model.n_joint_actions, model.n_states, model.n_joint_observations
    next_counts = np.zeros((A, S, S))
    obs_counts = np.zeros((A, S, Z))
    rng = np.random.default_rng(1)
    reward = model.R_obs if model.R_obs is not None else model.realized_reward()
    env.reset(seed=7)
    for _ in range(20_000):
        acts = {agent: int(rng.integers(env.action_space(agent).n)) for agent in env.agents}
        a = joint_index([acts[agent] for agent in env.possible_agents], model.n_actions)
        s = int(env.state())
        obs, rewards, *_ = env.step(acts)
        s_next = int(env.state())
        z = joint_index([int(obs[agent]) for agent in env.possible_agents], model.n_observations)
        next_counts[a, s, s_next] += 1
        obs_counts[a, s_next, z] += 1
        # the shared reward is the realized reward of this very outcome
        expected = reward[a, s, s_next, z] if reward.ndim == 4 else reward[a, s, s_next]
        assert all(r == pytest.approx(expected) for r in rewards.values())
    for a in range(A):
        for s in range(S):
            if next_counts[a, s].sum() >= 200:
                _within(next_counts[a, s], model.T[a, s])
            if obs_counts[a, s].sum() >= 200:
                _within(obs_counts[a, s], model.O[a, s])


def test_start_states_follow_b0(three_agents):
    model = three_agents
    env = parallel_env(model)
    counts = np.zeros(model.n_states)
    for seed in range(4000):
        env.reset(seed=seed)
        counts[int(env.state())] += 1
    _within(counts, model.b0)


def test_grid_moves_succeed_with_probability_08(grid):
    env = parallel_env(grid)
    moved = 0
    n = 4000
    env.reset(seed=11)
    for _ in range(n):
        env.reset()
        env.step({"agent_0": 2, "agent_1": 3})  # robot 1 east, robot 2 west
        moved += env.state_name().split()[0] == "(0,1)"
    assert abs(moved / n - 0.8) < 5 * np.sqrt(0.16 / n)


@pytest.mark.parametrize("name", ["paper-grid", "dectiger"])
def test_env_with_a_learning_stream_replays_the_learning_trial(name):
    """Seeded with trial i's learning stream and fed the learner's actions, the environment
    gives the states, observations and rewards the learner saw (one simulator)."""
    import decpomdp
    from decpomdp.learning import LearnerConfig
    from decpomdp.learning import reference as R
    from decpomdp.learning.arrays import prepare
    from decpomdp.learning.engines import trial_streams

    model = decpomdp.load(name, discount=0.95)
    arr = prepare(model, LearnerConfig(discount=0.95))
    trial_index, steps = 3, 300
    learner_stream = trial_streams(7, 1, first_trial=trial_index, child=0)[0]
    trial = R.new_trial(arr, learner_stream.random())
    env = parallel_env(model, draws="learner")
    env.reset(options={"rng": trial_streams(7, 1, first_trial=trial_index, child=0)[0]})
    assert int(env.state()) == trial.s
    for _ in range(steps):
        info = R.learning_step(arr, trial, learner_stream.random(arr.draws_per_step))
        actions = {agent: int(info.actions[k]) for k, agent in enumerate(env.agents)}
        obs, rewards, *_ = env.step(actions)
        assert int(env.state()) == info.next_state
        assert [int(obs[a]) for a in env.agents] == list(arr.obs_table[info.observation])
        assert all(r == info.reward for r in rewards.values())
