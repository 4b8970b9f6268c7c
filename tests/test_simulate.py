"""decpomdp.simulate: the one simulator's draws."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import decpomdp
from decpomdp import simulate
from decpomdp.errors import ConfigError
from decpomdp.planning.policies.acting import CountingPolicy


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 10**6), rows=st.integers(1, 8), n=st.integers(1, 9))
def test_sample_rows_is_sample_index_row_by_row(seed, rows, n):
    rng = np.random.default_rng(seed)
    P = rng.random((rows, n)) * (rng.random((rows, n)) > 0.4)
    P[P.sum(axis=1) == 0, 0] = 1.0
    P /= P.sum(axis=1, keepdims=True)
    u = rng.random(rows)
    u[0] = np.nextafter(1.0, 0.0)  # the edge: the cumulative sum may end below u
    want = [simulate.sample_index(P[r], u[r]) for r in range(rows)]
    np.testing.assert_array_equal(simulate.sample_rows(P, u), want)


def test_step_uses_the_realized_reward_of_the_outcome(grid):
    flat = grid.flatten()
    reward = simulate.realized_reward_table(flat)
    assert reward.shape == (*flat.T.shape, 1)
    both_goal = list(flat.state_names).index("(2,2) (0,0)")
    s0 = int(np.argmax(flat.b0))
    # from the start state nothing reaches both goals in one step: -1 or a collision's -10
    for a in range(flat.n_joint_actions):
        y, z, r = simulate.step(flat.T, flat.O, reward, s0, a, 0.5, 0.5)
        assert y != both_goal and r in (-1.0, -10.0)


def test_run_episodes_checks_its_arguments(tiger):
    policy = CountingPolicy(tiger)
    with pytest.raises(ConfigError, match="episodes"):
        simulate.run_episodes(tiger, policy, test_steps=5, episodes=0, discount=0.9, rng=0)
    three = decpomdp.load("GridSmall")
    with pytest.raises(ConfigError, match="agents"):
        simulate.run_episodes(three if three.n_agents != 2 else tiger, _OneAgent(), test_steps=1,
                              episodes=1, discount=0.9, rng=0)


class _OneAgent:
    n_agents = 1

    def reset(self, rng=None):
        pass

    def act(self, u):
        return np.zeros(1, dtype=np.int64)

    def observe(self, actions, observations, reward):
        pass


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 10**6), S=st.integers(1, 5), A=st.integers(1, 3), Z=st.integers(1, 4))
def test_step_rows_is_step_run_by_run(seed, S, A, Z):
    rng = np.random.default_rng(seed)
    T = rng.dirichlet(np.ones(S) * 0.5, size=(A, S))
    O = rng.dirichlet(np.ones(Z) * 0.5, size=(A, S))
    reward = rng.normal(size=(A, S, S, Z))
    R = 30
    s, a = rng.integers(S, size=R), rng.integers(A, size=R)
    u_y, u_z = rng.random(R), rng.random(R)
    y, z, r = simulate.step_rows(T, O, reward, s, a, u_y, u_z)
    for i in range(R):
        assert (y[i], z[i], r[i]) == simulate.step(T, O, reward, s[i], a[i], u_y[i], u_z[i])
