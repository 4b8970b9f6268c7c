"""Problem parameters (SPEC 3): ``NAME:key=value``, the paper grid's readings, canonical names."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import decpomdp
from decpomdp.errors import ConfigError, ModelError, ProblemNotFound
from decpomdp.planning import solve_mmdp_finite
from decpomdp.problems import load, parameters, split_name

#: content_hash() of load("paper-grid") before problem parameters existed (commit 2d83b04).
PAPER_GRID_HASH = "3611a49b7b5b0939b12af5717fb66ffb543c1d5428e0bf938f73670ada4451de"


def reading_grid(reward="arrival", reset="next-step"):
    """SPEC 3 and its two readings written out over joint states with loops, no shared code."""
    moves = {0: (-1, 0), 1: (1, 0), 2: (0, 1), 3: (0, -1)}  # N S E W

    def outcomes(cell, action):
        r, c = divmod(cell, 3)
        nr, nc = r + moves[action][0], c + moves[action][1]
        if 0 <= nr < 3 and 0 <= nc < 3:
            return {nr * 3 + nc: 0.8, cell: 0.2}
        return {cell: 1.0}

    goal1, goal2 = 8, 0
    all_goal, start = goal1 * 9 + goal2, 0 * 9 + 8

    def arrival_reward(y):
        q1, q2 = divmod(y, 9)
        if q1 == goal1 and q2 == goal2:
            return 20.0
        return -10.0 if q1 == q2 else -1.0

    T = np.zeros((16, 81, 81))
    pays = np.zeros((16, 81, 81))
    R_next = np.zeros((16, 81, 81))
    for s in range(81):
        p1, p2 = divmod(s, 9)
        for a in range(16):
            a1, a2 = divmod(a, 4)
            if s == all_goal:
                T[a, s, start] = 1.0
                R_next[a, s, :] = 20.0 if reward == "being" else 0.0
                continue
            for y in range(81):
                if reward == "being":
                    R_next[a, s, y] = -1.0 if y == all_goal else arrival_reward(y)
                else:
                    R_next[a, s, y] = arrival_reward(y)
            for q1, pr1 in outcomes(p1, a1).items():
                for q2, pr2 in outcomes(p2, a2).items():
                    y = q1 * 9 + q2
                    if reset == "same-step" and y == all_goal:
                        T[a, s, start] += pr1 * pr2
                        pays[a, s, start] += pr1 * pr2 * 20.0
                    else:
                        T[a, s, y] += pr1 * pr2
                        pays[a, s, y] += pr1 * pr2 * R_next[a, s, y]
            if reset == "same-step":
                for y in range(81):
                    if T[a, s, y] > 0:
                        R_next[a, s, y] = pays[a, s, y] / T[a, s, y]
    R = pays.sum(axis=2)
    R[:, all_goal] = 20.0 if reward == "being" else 0.0
    return T, R, R_next


@pytest.mark.parametrize(
    "name, kwargs, optimum",
    [
        ("paper-grid", {}, 37.45),
        ("paper-grid:reward=being", {"reward": "being"}, 32.12),
        ("paper-grid:reset=same-step", {"reset": "same-step"}, 43.06),
    ],
)
def test_readings_equal_an_independent_construction(name, kwargs, optimum):
    model = load(name)
    assert model.name == name
    assert load("paper-grid", **kwargs).content_hash() == model.content_hash()
    flat = model.flatten()
    T, R, R_next = reading_grid(**kwargs)
    np.testing.assert_allclose(flat.T, T, rtol=0, atol=1e-15)
    np.testing.assert_allclose(flat.R_next, R_next, rtol=0, atol=1e-12)
    np.testing.assert_allclose(flat.R, R, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("asy,asy->as", flat.T, flat.R_next), flat.R, atol=1e-12)
    # the observations do not depend on the reading
    np.testing.assert_array_equal(flat.O, load("paper-grid").flatten().O)
    assert solve_mmdp_finite(model, 50, 0.95).value == pytest.approx(optimum, abs=0.005)


def test_same_step_reset_never_occupies_the_goal_state():
    flat = load("paper-grid:reset=same-step").flatten()
    assert flat.T[:, :, 72].max() == 0.0


def test_plain_name_is_todays_model_bit_for_bit():
    model = load("paper-grid")
    assert model.name == "paper-grid" and model.content_hash() == PAPER_GRID_HASH
    # defaults given explicitly are the same model, with the same name
    for spelled in ("paper-grid:reward=arrival", "paper-grid:reset=next-step,success=0.8"):
        assert load(spelled).name == "paper-grid"
        assert load(spelled).content_hash() == PAPER_GRID_HASH


def test_name_and_keywords_agree_and_name_is_canonical():
    a = load("paper-grid:success=0.9,reward=being")
    b = load("paper-grid", reward="being", success=0.9)
    c = load("paper-grid:reward=being", success="0.9")
    assert a.name == b.name == c.name == "paper-grid:reward=being,success=0.9"
    assert a.content_hash() == b.content_hash() == c.content_hash()
    assert a.content_hash() != load("paper-grid:reward=being").content_hash()
    assert load("robot-grid:agents=16").name == "robot-grid:agents=16"
    assert load("robot-grid", agents=2).name == "robot-grid"


@pytest.mark.parametrize(
    "name, kwargs, error, message",
    [
        ("paper-grid:reward=paid", {}, ConfigError, "reward='paid'.*arrival \\| being"),
        ("paper-grid:speed=2", {}, ConfigError, "unknown parameter.*speed.*reward=arrival"),
        ("paper-grid", {"colour": "red"}, ConfigError, "unknown parameter.*colour.*reset="),
        ("paper-grid:success=1.5", {}, ConfigError, "success=.*number in \\[0, 1\\]"),
        ("paper-grid:success=nan", {}, ConfigError, "success="),
        ("paper-grid:reward=being,reset=same-step", {}, ModelError, "exclude each other"),
        ("paper-grid:reward", {}, ConfigError, "key=value"),
        ("paper-grid:reward=being,reward=being", {}, ConfigError, "twice"),
        ("paper-grid:reward=being", {"reward": "arrival"}, ConfigError, "in the name"),
        ("dectiger:agents=3", {}, ConfigError, "valid parameters: none"),
        ("GridSmall:agents=3", {}, ConfigError, "takes no parameters"),
        ("robot-grid:agents=2.5", {}, ConfigError, "integer >= 1"),
        ("robot-grid:agents=0", {}, ConfigError, "integer >= 1"),
        ("no-such-problem:agents=3", {}, ProblemNotFound, "unknown problem"),
    ],
)
def test_bad_parameters_are_named(name, kwargs, error, message):
    with pytest.raises(error, match=message):
        load(name, **kwargs)


def test_split_name_and_parameter_list():
    assert split_name("robot-grid:agents=16,success=0.9") == (
        "robot-grid", {"agents": "16", "success": "0.9"}
    )
    assert split_name("paper-grid") == ("paper-grid", {})
    assert [p.name for p in parameters("paper-grid")][:2] == ["reward", "reset"]
    assert decpomdp.load is load


def test_discount_override_keeps_the_name():
    model = load("paper-grid:reset=same-step", discount=0.9)
    assert model.discount == 0.9 and model.name == "paper-grid:reset=same-step"


@settings(max_examples=25, deadline=None)
@given(
    success=st.floats(0.0, 1.0, allow_nan=False),
    reading=st.sampled_from([{}, {"reward": "being"}, {"reset": "same-step"}]),
    step=st.sampled_from([-1.0, -2.5, 0.0]),
)
def test_canonical_name_loads_the_same_model(success, reading, step):
    model = load("paper-grid", success=success, step_reward=step, **reading)
    again = load(model.name)
    assert again.name == model.name
    assert again.content_hash() == model.content_hash()


def test_cli_takes_parameters_wherever_it_takes_a_problem(capsys):
    import json

    from decpomdp.cli import main

    assert main(["info", "paper-grid:reset=same-step", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["name"] == "paper-grid:reset=same-step"
    assert main(["mmdp", "paper-grid:reward=being", "--discount", "0.95", "--json"]) == 0
    value = json.loads(capsys.readouterr().out)["value"]
    from decpomdp.planning import solve_mmdp

    assert value == pytest.approx(solve_mmdp(load("paper-grid:reward=being"), 0.95).value)
    assert main(["info", "paper-grid:reward=paid"]) == 2
    assert "arrival | being" in capsys.readouterr().err
    assert main(["info", "robot-grid:agents=16", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["states"] == 9**16 and record["local_states"] == [9] * 16
    assert record["max_neighbours"] == 5
