"""The TorchRL environment against the model: its draws are the simulator's, and the
frequencies of its transitions, observations and rewards are T's, O's and R's."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("benchmarl")

import torch  # noqa: E402

from decpomdp import simulate  # noqa: E402
from decpomdp.marl.env import GROUP, DecPOMDPTorchEnv, features_of  # noqa: E402
from decpomdp.models.joint import component_table, joint_indices  # noqa: E402

from .conftest import random_model  # noqa: E402

torch.set_num_threads(1)


def _decode(env, td):
    """(state, per-agent last observation, per-agent last action, t) from a tensordict."""
    f = env.features
    x = td[GROUP, "observation"].numpy()
    s = td["state"].numpy()[:, :-1].argmax(-1)
    obs = x[..., : f.n_observations + 1].argmax(-1)
    act = x[..., f.n_observations + 1: f.n_observations + 1 + f.n_actions + 1].argmax(-1)
    return s, obs, act, x[..., -1]


def _rollout(model, steps=20, B=500, seed=3):
    env = DecPOMDPTorchEnv(model, max_steps=steps, num_envs=B, seed=seed)
    rng = np.random.default_rng(seed + 1)
    td = env.reset()
    out = []
    for _ in range(steps):
        a = rng.integers(0, model.n_actions[0], size=(B, model.n_agents))
        td.set((GROUP, "action"), torch.from_numpy(a))
        td = env.step(td)
        s, _, _, _ = _decode(env, td)
        y, z, _, _ = _decode(env, td["next"])
        out.append((s, a, y, z, td["next", GROUP, "reward"].numpy()[:, :, 0],
                    td["next", "truncated"].numpy()[:, 0]))
        td = td["next"].clone()
        td.set((GROUP, "action"), torch.zeros((B, model.n_agents), dtype=torch.int64))
    return env, out


def test_reset_state_follows_b0():
    model = random_model()
    env = DecPOMDPTorchEnv(model, max_steps=5, num_envs=20000, seed=0)
    s, obs, act, t = _decode(env, env.reset())
    freq = np.bincount(s, minlength=model.n_states) / len(s)
    sigma = np.sqrt(model.b0 * (1 - model.b0) / len(s))
    assert np.all(np.abs(freq - model.b0) <= 5 * sigma + 1e-12)
    f = env.features
    assert np.all(obs == f.n_observations) and np.all(act == f.n_actions) and np.all(t == 0)


def test_frequencies_match_T_O_and_rewards_are_the_realized_ones():
    model = random_model()
    env, steps = _rollout(model)
    A, S = model.T.shape[0], model.n_states
    Zt = component_table(model.n_observations)
    reward = simulate.realized_reward_table(model)
    counts_y = np.zeros((A, S, S))
    counts_z = np.zeros((A, S, Zt.shape[0]))
    for s, a, y, zk, r, _ in steps:
        ja = joint_indices(a, model.n_actions)
        z = joint_indices(zk, model.n_observations)
        np.add.at(counts_y, (ja, s, y), 1)
        np.add.at(counts_z, (ja, y, z), 1)
        # every agent gets the same realized reward of the outcome
        assert np.allclose(r, reward[ja, s, y, z][:, None], atol=1e-5)
    for counts, P in ((counts_y, model.T), (counts_z, model.O)):
        n = counts.sum(-1, keepdims=True)
        seen = n[..., 0] > 200
        freq = counts[seen] / n[seen]
        sigma = np.sqrt(P[seen] * (1 - P[seen]) / n[seen])
        assert np.all(np.abs(freq - P[seen]) <= 5 * sigma + 1e-9)


def test_steps_are_the_simulators_draws():
    """Seeded with s, the environment replays simulate.step_rows on PCG64(s)'s uniforms."""
    model = random_model()
    B = 7
    env = DecPOMDPTorchEnv(model, max_steps=4, num_envs=B, seed=11)
    td = env.reset()
    rng = np.random.default_rng(11)
    s = simulate.sample_rows(np.broadcast_to(model.b0, (B, model.n_states)), rng.random(B))
    reward = simulate.realized_reward_table(model)
    actions = np.random.default_rng(0).integers(0, 2, size=(4, B, 3))
    for a in actions:
        td.set((GROUP, "action"), torch.from_numpy(a))
        td = env.step(td)["next"]
        u = rng.random((B, 2))
        y, z, r = simulate.step_rows(model.T, model.O, reward, s,
                                     joint_indices(a, model.n_actions), u[:, 0], u[:, 1])
        got_y, got_obs, got_act, _ = _decode(env, td)
        assert np.array_equal(got_y, y)
        assert np.array_equal(got_obs, component_table(model.n_observations)[z])
        assert np.array_equal(got_act, a)
        assert np.allclose(td[GROUP, "reward"].numpy()[:, 0, 0], r, atol=1e-5)
        s = y


def test_episodes_are_truncated_at_the_horizon_and_agents_see_only_their_own():
    model = random_model()
    env, steps = _rollout(model, steps=6, B=4)
    truncated = [tr for *_, tr in steps]
    assert not any(t.any() for t in truncated[:-1]) and truncated[-1].all()
    f = features_of(model, 6)
    x = f.encode(1, 3, 2, 0)
    # own observation 2, own action 0, id 1, time 3/6; nothing of another agent
    assert x.sum() == 3 + 0.5 and x[2] == 1 and x[f.n_observations + 1] == 1
    assert x[f.n_observations + 1 + f.n_actions + 1 + 1] == 1


def test_unequal_action_sets_are_refused():
    from decpomdp.errors import ConfigError

    with pytest.raises(ConfigError, match="one action set"):
        DecPOMDPTorchEnv(random_model(n_actions=(2, 3, 2)), max_steps=3)
