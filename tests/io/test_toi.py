"""The ``.toi-dpomdp`` reader: twoCorridors_2, and a tiny set whose joint model is done by hand."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from decpomdp.errors import ModelError, ParseError
from decpomdp.io import ModelFileNotFoundError, read_model, read_toi_dpomdp
from decpomdp.models import TIDecPOMDP
from decpomdp.models.joint import joint_index


@pytest.fixture(scope="module")
def corridors(problems_dir):
    return read_model(problems_dir / "twoCorridors_2.toi-dpomdp")


def test_two_corridors_local_sizes(corridors):
    assert isinstance(corridors, TIDecPOMDP)
    assert corridors.n_agents == 2
    assert corridors.n_local_states == (81, 81)
    assert corridors.n_actions == (3, 3)
    assert corridors.n_observations == (28, 28)
    assert corridors.n_states == 6561
    assert corridors.discount == 0.95
    assert corridors.name == "twoCorridors_2"
    assert corridors.R.shape == (9, 6561)
    assert corridors.local_O[0].shape == (3, 81, 28)
    assert corridors.local_state_names[0][:2] == ("s1n", "s2n")
    assert corridors.action_names[1] == ("turnleft", "turnright", "forward")


def test_two_corridors_rewards_and_start(corridors):
    x = lambda x1, x2: joint_index((x1, x2), (81, 81))  # noqa: E731
    a = lambda a1, a2: joint_index((a1, a2), (3, 3))  # noqa: E731
    # .rewards "3 3 0 0 -100.000000"; neither local state has a local reward
    assert corridors.R[a(0, 0), x(3, 3)] == -100
    # local rewards, added to the joint reward: agent 0 "R: * : 8 : * : * : 10.0" (and 28,
    # 48, 68), agent 1 "R: * : 0 : * : * : 10.0" (and 20, 40, 60)
    assert corridors.R[a(2, 1), x(8, 1)] == 10
    assert corridors.R[a(2, 1), x(1, 20)] == 10
    assert corridors.R[a(2, 1), x(28, 40)] == 20
    assert corridors.R[a(2, 1), x(1, 1)] == 0
    assert corridors.b0[x(0, 8)] == 1.0  # agent 0 "start: s1n", agent 1 "start: s9n"


def test_a_member_file_path_reads_the_set(problems_dir, corridors):
    again = read_toi_dpomdp(problems_dir / "twoCorridors_2.toi-dpomdp.base")
    assert np.array_equal(again.R, corridors.R)


AGENT0 = """agents: 1
discount: 0.5
values: reward
states: u0 u1
start: u0
actions:
stay go
observations:
see0 see1
T: stay :
identity
T: go : u0 :
0.2 0.8
T: go : u1 :
0.6 0.4
O: * : u0 :
0.9 0.1
O: * : u1 :
0.1 0.9
R: * : u1 : * : * : 5
"""
AGENT1 = """agents: 1
discount: 0.5
values: reward
states: 2
start:
uniform
actions:
wait
observations:
1
T: wait : 0 :
0.5 0.5
T: wait : 1 : 1 : 1
O: * :
uniform
"""
TWO_AGENTS = """agents: 2
discount: 0.5
values: reward
states: 1
start: 0
actions:
1
1
observations:
1
1
T: * :
identity
O: * :
uniform
"""
REWARDS = """1 1 1 0 -3
0 1 0 0 7
"""


def write_set(directory, agent0=AGENT0, agent1=AGENT1, rewards=REWARDS, base="2\n0.9\n"):
    stem = directory / "tiny.toi-dpomdp"
    for suffix, text in (
        (".base", base),
        (".agent0", agent0),
        (".agent1", agent1),
        (".rewards", rewards),
    ):
        if text is not None:
            stem.with_name(stem.name + suffix).write_text(text)
    return stem


def test_tiny_set_flattens_to_the_hand_computed_joint_model(tmp_path):
    model = read_toi_dpomdp(write_set(tmp_path))
    P0 = np.array([[[1, 0], [0, 1]], [[0.2, 0.8], [0.6, 0.4]]])
    P1 = np.array([[[0.5, 0.5], [0, 1]]])
    O0 = np.array([[0.9, 0.1], [0.1, 0.9]])
    T = np.zeros((2, 4, 4))
    O = np.zeros((2, 4, 2))
    R = np.zeros((2, 4))
    # joint state (x0, x1) = 2 x0 + x1, joint action (a0, a1) = a0 (agent 1 has one action)
    for a0, x0, x1, y0, y1 in itertools.product(range(2), repeat=5):
        T[a0, 2 * x0 + x1, 2 * y0 + y1] = P0[a0, x0, y0] * P1[0, x1, y1]
    for a0, y0, y1, z0 in itertools.product(range(2), repeat=4):
        O[a0, 2 * y0 + y1, z0] = O0[y0, z0]
    for a0, x0, x1 in itertools.product(range(2), repeat=3):
        R[a0, 2 * x0 + x1] = 5.0 * x0  # agent 0's local reward in u1
    R[1, 3] += -3  # "1 1 1 0 -3": x = (1, 1), a = (1, 0)
    R[0, 1] += 7  # "0 1 0 0 7": x = (0, 1), a = (0, 0)
    flat = model.flatten()
    np.testing.assert_array_equal(flat.T, T)
    np.testing.assert_array_equal(flat.O, O)
    np.testing.assert_array_equal(flat.R, R)
    np.testing.assert_array_equal(flat.b0, [0.5, 0.5, 0, 0])
    assert flat.discount == 0.9  # the .base's discount, not the agent files'
    assert flat.state_names == ("u0 x0", "u0 x1", "u1 x0", "u1 x1")
    assert flat.action_names == (("stay", "go"), ("wait",))


def test_a_missing_rewards_file_means_no_joint_reward(tmp_path):
    model = read_toi_dpomdp(write_set(tmp_path, rewards=None))
    assert np.array_equal(model.R, np.repeat([[0, 0, 5, 5]], 2, axis=0))


@pytest.mark.parametrize(
    ("member", "kw", "line", "message"),
    [
        (".base", dict(base="two\n0.9\n"), 1, "number of agents"),
        (".base", dict(base="2\n"), 2, "expected the discount"),
        (".rewards", dict(rewards="1 1 1 0 -3\n1 1 0\n"), 2, "found 3"),
        (".rewards", dict(rewards="0 2 0 0 1\n"), 1, "local state of agent 1 2 is out of range"),
        (".rewards", dict(rewards="0 0 0 0 x\n"), 1, "expected a reward, found 'x'"),
        (".agent1", dict(agent1=AGENT1.replace("wait :", "sleep :")), 11, "unknown action"),
        (".agent0", dict(agent0=TWO_AGENTS), 1, "holds one agent's local model"),
    ],
)
def test_errors_name_the_member_file(tmp_path, member, kw, line, message):
    stem = write_set(tmp_path, **kw)
    with pytest.raises(ParseError) as info:
        read_toi_dpomdp(stem)
    assert info.value.path == str(stem) + member
    assert info.value.line == line
    assert message in info.value.message


def test_a_missing_agent_file(tmp_path):
    stem = write_set(tmp_path, agent1=None)
    with pytest.raises(ModelFileNotFoundError) as info:
        read_toi_dpomdp(stem)
    assert info.value.path == str(stem) + ".agent1"


def test_an_invalid_local_model_is_a_model_error(tmp_path):
    stem = write_set(tmp_path, agent1=AGENT1.replace("0.5 0.5", "0.5 0.6"))
    with pytest.raises(ModelError, match="tiny.toi-dpomdp"):
        read_toi_dpomdp(stem)
    assert read_toi_dpomdp(stem, validate=False).local_T[1][0, 0, 1] == 0.6
