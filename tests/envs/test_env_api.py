"""decpomdp.envs: PettingZoo conformance, cached spaces, conventions, rendering, errors."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("pettingzoo", reason="the envs extra (pettingzoo) is not installed")
pytest.importorskip("gymnasium", reason="the envs extra (gymnasium) is not installed")

from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test  # noqa: E402

import decpomdp  # noqa: E402
from decpomdp.envs import aec_env, parallel_env  # noqa: E402
from decpomdp.errors import ConfigError  # noqa: E402
from decpomdp.models import DecPOMDP  # noqa: E402

PROBLEMS = ["paper-grid", "dectiger", "three-agents"]


def make(name: str, three_agents: DecPOMDP, **kwargs):
    return parallel_env(three_agents if name == "three-agents" else name, **kwargs)


@pytest.mark.parametrize("name", PROBLEMS)
@pytest.mark.parametrize("max_steps", [None, 25])
def test_parallel_api(name, max_steps, three_agents):
    parallel_api_test(make(name, three_agents, max_steps=max_steps), num_cycles=300)


@pytest.mark.parametrize("name", PROBLEMS)
def test_parallel_seed(name, three_agents):
    parallel_seed_test(lambda: make(name, three_agents, max_steps=100), num_cycles=100)


@pytest.mark.parametrize("name", ["paper-grid", "dectiger"])
def test_aec_api(name):
    # passes = returns without raising; whatever PettingZoo warns about is its own business
    api_test(aec_env(name, max_steps=40), num_cycles=100)


@pytest.mark.parametrize("name", PROBLEMS)
def test_spaces_cached_and_sized(name, three_agents):
    env = make(name, three_agents)
    model = env.model
    assert env.possible_agents == [f"agent_{k}" for k in range(model.n_agents)]
    for k, agent in enumerate(env.possible_agents):
        assert env.action_space(agent) is env.action_space(agent)
        assert env.observation_space(agent) is env.observation_space(agent)
        assert env.action_space(agent).n == model.n_actions[k]
        assert env.observation_space(agent).n == model.n_observations[k]
    assert env.state_space.n == model.n_states


def test_reset_convention_and_seeding():
    env = parallel_env("dectiger")
    obs, infos = env.reset(seed=3)
    assert obs == {"agent_0": 0, "agent_1": 0}
    assert all(info == {"observed": False} for info in infos.values())
    trace = []
    for _ in range(30):
        out = env.step({"agent_0": 0, "agent_1": 0})
        trace.append((int(env.state()), out[0], out[1]))
        assert all(info["observed"] for info in out[4].values())
        assert not any(out[2].values()) and not any(out[3].values())
    env.reset(seed=3)
    again = []
    for _ in range(30):
        out = env.step({"agent_0": 0, "agent_1": 0})
        again.append((int(env.state()), out[0], out[1]))
    assert trace == again
    assert env.np_random.bit_generator.__class__.__name__ == "PCG64"


def test_shared_reward_and_truncation():
    env = parallel_env("paper-grid", max_steps=5)
    env.reset(seed=0)
    for t in range(5):
        _, rewards, terminations, truncations, _ = env.step({"agent_0": 1, "agent_1": 0})
        assert len(set(rewards.values())) == 1
        assert not any(terminations.values())
        assert all(truncations.values()) == (t == 4)
    assert env.agents == []
    with pytest.raises(ValueError, match="reset"):
        env.step({"agent_0": 0, "agent_1": 0})


def test_ti_model_simulates_its_flat_form(grid):
    env = parallel_env(grid)
    assert env.model is grid.flatten()
    env.reset(seed=0)
    assert env.state_name() == "(0,0) (2,2)"


def test_discount_override():
    assert parallel_env("dectiger", discount=0.5).discount == 0.5


def test_render_grid_and_generic():
    env = parallel_env("paper-grid", render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    assert text.splitlines()[1:] == ["1 . .", ". . .", ". . 2"]
    # robot 1 moves east until it leaves its start; the goals appear once uncovered
    for _ in range(20):
        env.step({"agent_0": 2, "agent_1": 3})
    assert "last actions: E W" in env.render()
    tiger = parallel_env("dectiger", render_mode="ansi")
    tiger.reset(seed=0)
    assert tiger.render().startswith("step 0: state tiger-")
    assert parallel_env("dectiger").render() is None


def test_render_shows_goals():
    grid = decpomdp.problems.grid_world("1 . b\n. # .\n2a . .", name="small")
    env = parallel_env(grid, render_mode="ansi", grid_map="1 . b\n. # .\n2a . .")
    env.reset(seed=0)
    assert env.render().splitlines()[1:] == ["1 . b", ". # .", "2 . ."]


def test_bad_arguments():
    env = parallel_env("dectiger")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="missing"):
        env.step({"agent_0": 0})
    with pytest.raises(ValueError, match="outside"):
        env.step({"agent_0": 0, "agent_1": 7})
    with pytest.raises(ConfigError, match="max_steps"):
        parallel_env("dectiger", max_steps=0)
    with pytest.raises(ConfigError, match="render_mode"):
        parallel_env("dectiger", render_mode="rgb_array")


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**63 - 1), actions=st.lists(st.integers(0, 8), min_size=1, max_size=20))
def test_same_seed_same_episode(seed, actions):
    """Property: an episode is a function of the seed and the actions; outputs lie in the spaces."""
    env = parallel_env("dectiger")

    def episode():
        env.reset(seed=seed)
        out = []
        for a in actions:
            acts = {"agent_0": a // 3, "agent_1": a % 3}
            obs, rewards, *_ = env.step(acts)
            assert all(env.observation_space(k).contains(v) for k, v in obs.items())
            assert env.state_space.contains(env.state())
            out.append((int(env.state()), tuple(obs.values()), rewards["agent_0"]))
        return out

    assert episode() == episode()


def test_render_human_prints(capsys):
    env = parallel_env("dectiger", render_mode="human")
    env.reset(seed=0)
    assert env.render() is None
    env.step({"agent_0": 0, "agent_1": 0})  # human mode draws every step
    assert capsys.readouterr().out.count("step ") == 2
