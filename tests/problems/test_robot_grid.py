"""``robot-grid``: the local pieces against an independent flat construction; sizes unflattened."""

import functools
import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from decpomdp.commands.info import describe
from decpomdp.errors import ModelError
from decpomdp.planning import solve_mmdp_finite
from decpomdp.problems import load, robot_grid


def flat_robot_grid(n, success=0.8):
    """The family written out over joint states from its description, with loops.

    Robot k lives on tile k // 2 (columns 2t..2t+2 of a 3-row map); even robots go
    from the tile's top-left to its bottom-right corner, odd robots the reverse.
    """
    tiles = (n + 1) // 2
    moves = [(-1, 0), (1, 0), (0, 1), (0, -1)]
    start = [(0, 0) if k % 2 == 0 else (2, 2) for k in range(n)]
    goal = [(2, 2) if k % 2 == 0 else (0, 0) for k in range(n)]
    del tiles

    def outcomes(k, x, a):  # x: local cell index in the tile
        r, c = divmod(x, 3)
        if (r, c) == goal[k]:
            return {start[k][0] * 3 + start[k][1]: 1.0}
        nr, nc = r + moves[a][0], c + moves[a][1]
        if 0 <= nr < 3 and 0 <= nc < 3:
            return {nr * 3 + nc: success, x: 1.0 - success}
        return {x: 1.0}

    def cell(k, x):
        r, c = divmod(x, 3)
        return (r, 2 * (k // 2) + c)

    S, A, Z = 9**n, 4**n, 3**n
    T = np.zeros((A, S, S))
    O = np.zeros((A, S, Z))
    local_reward = np.zeros((A, S, S))
    joint_states = list(itertools.product(range(9), repeat=n))  # last robot fastest
    for s, xs in enumerate(joint_states):
        for a, acts in enumerate(itertools.product(range(4), repeat=n)):
            for ys in itertools.product(*[outcomes(k, xs[k], acts[k]).items() for k in range(n)]):
                y = 0
                p = 1.0
                for yk, pk in ys:
                    y = y * 9 + yk
                    p *= pk
                T[a, s, y] += p
    pair_reward = np.zeros(S)
    for y, ys in enumerate(joint_states):
        where = [cell(k, ys[k]) for k in range(n)]
        z = 0
        for k in range(n):
            crash = any(where[j] == where[k] for j in range(n) if j != k)
            on_goal = divmod(ys[k], 3) == goal[k]
            z = z * 3 + (2 if crash else (1 if on_goal else 0))
        O[:, y, z] = 1.0
        pair_reward[y] = -10.0 * sum(where[k] == where[j] for k in range(n) for j in range(k))
    for k in range(n):
        xk = np.array([xs[k] for xs in joint_states])
        g = goal[k][0] * 3 + goal[k][1]
        r = np.where(xk[None, :, None] == g, 0.0, np.where(xk[None, None, :] == g, 20.0, -1.0))
        local_reward += np.broadcast_to(r, (A, S, S))
    R_next = local_reward + pair_reward[None, None, :]
    b0 = np.zeros(S)
    b0[int(np.ravel_multi_index([s[0] * 3 + s[1] for s in start], (9,) * n))] = 1.0
    return T, O, R_next, b0


@pytest.mark.parametrize("n", [2, 3])
def test_local_pieces_equal_flat_construction(n):
    model = load("robot-grid", agents=n)
    flat = model.flatten()
    T, O, R_next, b0 = flat_robot_grid(n)
    np.testing.assert_allclose(flat.T, T, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(flat.O, O)
    np.testing.assert_array_equal(flat.R_next, R_next)
    np.testing.assert_allclose(flat.R, np.einsum("asy,asy->as", T, R_next), atol=1e-12)
    np.testing.assert_array_equal(flat.b0, b0)
    assert model.n_states == 9**n and model.n_joint_actions == 4**n


def test_two_robots_move_as_on_the_paper_grid():
    robots, paper = load("robot-grid"), load("paper-grid")
    for k in range(2):
        goal = int(robots.goals[k])
        rows = [x for x in range(9) if x != goal]
        np.testing.assert_array_equal(robots.local_T[k][:, rows], paper.local_T[k][:, rows])
    assert robots.local_state_names == paper.local_state_names


def test_sizes_of_large_members_without_flattening():
    model = load("robot-grid:agents=16")
    record = describe(model)
    assert record["states"] == 9**16 and record["joint_actions"] == 4**16
    assert record["joint_observations"] == 3**16 and record["transition_independent"]
    assert describe(load("robot-grid:agents=32"))["states"] == 9**32  # > 10^30
    assert max(len(nb) for nb in model.neighbours) == 5
    for k, nb in enumerate(model.neighbours):
        assert all(k in model.neighbours[j] for j in nb)  # symmetric
    with pytest.raises(ModelError, match="needs .* GiB"):
        model.ti()
    with pytest.raises(ModelError, match="needs .* GiB"):
        load("robot-grid:agents=4").flatten()


def test_mmdp_and_single_agent_bound():
    model = load("robot-grid")
    bound = sum(model.single_agent_value(k, 50, 0.95) for k in range(2))
    value = solve_mmdp_finite(model, 50, 0.95).value
    assert value < bound  # the robots of one tile must cross: collisions cost
    # the single-agent Q* is the fixed point of its own Bellman equation
    Q = model.single_agent_Q(0, 0.95)
    P, Rl = model.local_T[0], model.local_R[0]
    backup = ((P * Rl).sum(axis=2) + 0.95 * P @ Q.max(axis=1)).T
    np.testing.assert_allclose(Q, backup, atol=1e-9)


@functools.lru_cache(maxsize=1)
def three_robots():
    model = robot_grid(3)
    return model, model.flatten()


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_factored_step_agrees_with_the_flat_model(data):
    n = 3
    model, flat = three_robots()
    x = np.array(data.draw(st.lists(st.integers(0, 8), min_size=n, max_size=n)))
    a = np.array(data.draw(st.lists(st.integers(0, 3), min_size=n, max_size=n)))
    u = np.array(data.draw(st.lists(st.floats(0, 0.999999), min_size=n, max_size=n)))
    y, z, r = model.step(x, a, u)
    s = int(np.ravel_multi_index(tuple(x), (9,) * n))
    ja = int(np.ravel_multi_index(tuple(a), (4,) * n))
    sy = int(np.ravel_multi_index(tuple(y), (9,) * n))
    assert flat.T[ja, s, sy] > 0
    assert flat.O[ja, sy, int(np.ravel_multi_index(tuple(z), (3,) * n))] == 1.0
    assert r == pytest.approx(flat.R_next[ja, s, sy], abs=1e-12)


def test_bad_family_arguments():
    with pytest.raises(ModelError, match="agents"):
        robot_grid(0)
    with pytest.raises(ModelError, match="success"):
        robot_grid(2, success=1.2)


def test_pettingzoo_environment_steps_it_factored():
    pytest.importorskip("pettingzoo")
    from pettingzoo.test import parallel_api_test

    from decpomdp.envs import parallel_env

    model = load("robot-grid:agents=16")  # 9^16 joint states: only a factored step can run
    env = parallel_env(model, max_steps=20)
    parallel_api_test(env, num_cycles=25)
    env.reset(seed=4)
    twin = np.random.default_rng(4)
    x = np.array([0 if k % 2 == 0 else 8 for k in range(16)])
    twin.random(16)  # the start draws
    np.testing.assert_array_equal(env.state(), x)
    for _ in range(10):
        acts = np.random.default_rng(len(x)).integers(0, 4, size=16)
        obs, rewards, *_ = env.step({f"agent_{k}": int(a) for k, a in enumerate(acts)})
        y, z, r = model.step(x, acts, twin.random(16))
        np.testing.assert_array_equal(env.state(), y)
        assert [int(obs[f"agent_{k}"]) for k in range(16)] == z.tolist()
        assert rewards["agent_0"] == r
        x = y
    assert env.state_space.shape == (16,)
