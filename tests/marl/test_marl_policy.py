"""The extracted policy: the same outputs as BenchMARL's trained actor, and each agent's
action a function of its own history only."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("benchmarl")

import torch  # noqa: E402
from tensordict import TensorDict  # noqa: E402
from torchrl.envs.utils import ExplorationType, set_exploration_type  # noqa: E402

from decpomdp.marl import train  # noqa: E402
from decpomdp.marl.env import GROUP  # noqa: E402
from decpomdp.marl.policy import MarlPolicy  # noqa: E402
from decpomdp.policy import Policy  # noqa: E402

from .conftest import random_model  # noqa: E402

torch.set_num_threads(1)
SMALL = {"model": {"hidden_size": 8, "mlp_num_cells": [16]}}


@pytest.fixture(scope="module", params=["mappo", "qmix"])
def trained(request):
    return train(random_model(), request.param, frames=600, horizon=10, discount=0.9, seed=0,
                 settings=SMALL)


def _actor_outputs(result, history):
    """BenchMARL's actor run step by step on ``history`` [(t, obs (n,), act (n,))]: (steps,
    n, |A|) logits or utilities."""
    policy, f = result.policy, result.policy.features
    key = "logits" if policy.head == "categorical" else "action_value"
    n = f.n_agents
    hidden = None
    outs = []
    for step, (t, obs, act) in enumerate(history):
        x = np.stack([f.encode(k, t, obs[k], act[k]) for k in range(n)])[None]
        fields = {"observation": torch.from_numpy(x)}
        if hidden is not None:
            fields["_hidden_gru_0"] = hidden
        else:
            size = policy.gru[0].W_hh.shape[1]
            fields["_hidden_gru_0"] = torch.zeros((1, n, len(policy.gru), size))
        td = TensorDict({GROUP: TensorDict(fields, batch_size=(1, n)),
                         "is_init": torch.tensor([[step == 0]])}, batch_size=(1,))
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            td = result.actor(td)
        outs.append(td[GROUP, key][0].double().numpy())
        hidden = td["next", GROUP, "_hidden_gru_0"]
    return np.stack(outs)


def test_numpy_policy_equals_benchmarls_actor(trained):
    policy = trained.policy
    assert isinstance(policy, Policy)
    rng = np.random.default_rng(0)
    history = [(0, [None] * 3, [None] * 3)]
    for t in range(1, 6):
        history.append((t, list(rng.integers(0, 2, 3)), list(rng.integers(0, 2, 3))))
    expected = _actor_outputs(trained, history)
    policy.reset()
    for t, (_, obs, act) in enumerate(history):
        if t > 0:
            policy.observe(np.array(act), np.array(obs), 0.0)
        got = np.stack([policy.outputs(k)[0] for k in range(3)])
        np.testing.assert_allclose(got, expected[t], rtol=1e-5, atol=1e-5)


def _play(policy: MarlPolicy, own, other, k=0, steps=8, seed=0):
    """Agent k's actions when it sees ``own`` and the others see ``other``."""
    rng = np.random.default_rng(seed)
    policy.reset()
    actions = []
    for t in range(steps):
        a = policy.act(rng.random(policy.n_agents))
        actions.append(int(a[k]))
        obs = other[t].copy()
        obs[k] = own[t][k]
        acts = a.copy()
        policy.observe(acts, obs, 0.0)
    return actions


def test_each_agent_acts_on_its_own_history_only(trained):
    policy = trained.policy
    rng = np.random.default_rng(1)
    own = rng.integers(0, 2, size=(8, 3))
    for other_seed in range(5):
        other = np.random.default_rng(10 + other_seed).integers(0, 2, size=(8, 3))
        assert _play(policy, own, other) == _play(policy, own, own)


def test_outputs_ignore_the_other_agents_entries(trained):
    policy = trained.policy
    outs = []
    for other in ([0, 1, 1], [0, 0, 1], [0, 1, 0]):
        policy.reset()
        policy.observe(np.array([1, other[1], other[2]]), np.array([0, other[2], other[1]]),
                       0.0)
        outs.append(policy.outputs(0)[0])
    for out in outs[1:]:
        np.testing.assert_array_equal(out, outs[0])
    assert outs[0].shape == (2,)


def test_sampled_actions_follow_the_softmax_by_inverse_cdf(trained):
    from decpomdp.simulate import sample_index

    policy = MarlPolicy(trained.policy.features, trained.policy.gru, trained.policy.mlp,
                        trained.policy.head, greedy=False)
    if policy.head != "categorical":
        pytest.skip("QMIX acts greedily")
    u = np.array([0.1, 0.5, 0.95])
    policy.reset()
    got = policy.act(u)
    policy.reset()
    for k in range(3):
        out = policy.outputs(k)[0]
        p = np.exp(out - out.max())
        assert got[k] == sample_index(p / p.sum(), u[k])
