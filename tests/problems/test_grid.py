"""The paper grid (SPEC 3) against a second, independent construction, entry by entry."""

import numpy as np
import pytest

from decpomdp.models import ModelError
from decpomdp.planning import solve_mmdp
from decpomdp.problems import grid_world, load
from decpomdp.problems.grid import GridMap


def reference_grid():
    """SPEC 3 written out directly over joint states, with loops and no shared code."""
    moves = {0: (-1, 0), 1: (1, 0), 2: (0, 1), 3: (0, -1)}  # N S E W

    def outcomes(cell, action):
        r, c = divmod(cell, 3)
        nr, nc = r + moves[action][0], c + moves[action][1]
        if 0 <= nr < 3 and 0 <= nc < 3:
            return {nr * 3 + nc: 0.8, cell: 0.2}
        return {cell: 1.0}

    goal1, goal2, start = 8, 0, 0 * 9 + 8
    T = np.zeros((16, 81, 81))
    R_next = np.zeros((16, 81, 81))
    O = np.zeros((16, 81, 9))
    for s in range(81):
        p1, p2 = divmod(s, 9)
        for a in range(16):
            a1, a2 = divmod(a, 4)
            if p1 == goal1 and p2 == goal2:
                T[a, s, start] = 1.0
                continue
            for q1, pr1 in outcomes(p1, a1).items():
                for q2, pr2 in outcomes(p2, a2).items():
                    T[a, s, q1 * 9 + q2] += pr1 * pr2
            for y in range(81):
                q1, q2 = divmod(y, 9)
                if q1 == goal1 and q2 == goal2:
                    R_next[a, s, y] = 20
                elif q1 == q2:
                    R_next[a, s, y] = -10
                else:
                    R_next[a, s, y] = -1
    for y in range(81):
        q1, q2 = divmod(y, 9)
        o1 = 2 if q1 == q2 else (1 if q1 == goal1 else 0)
        o2 = 2 if q1 == q2 else (1 if q2 == goal2 else 0)
        O[:, y, o1 * 3 + o2] = 1.0
    R = (T * R_next).sum(axis=2)
    return T, O, R, R_next, start


def test_paper_grid_equals_independent_construction():
    model = load("paper-grid")
    flat = model.flatten()
    T, O, R, R_next, start = reference_grid()
    assert model.n_actions == (4, 4) and model.n_observations == (3, 3) and model.n_states == 81
    np.testing.assert_allclose(flat.T, T, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(flat.O, O)
    np.testing.assert_array_equal(flat.R_next, R_next)
    np.testing.assert_allclose(flat.R, R, rtol=0, atol=1e-12)
    assert flat.b0[start] == 1.0 and flat.b0.sum() == 1.0
    assert model.action_names[0] == ("N", "S", "E", "W")
    assert model.observation_names[1] == ("Null", "Goal", "Crash")
    assert list(model.exception_states) == [72]


def test_paper_grid_landmarks():
    model = load("paper-grid")
    V = np.zeros(model.n_states)
    for _ in range(50):
        V = (model.R + 0.95 * model.expected_next(V)).max(axis=0)
    assert model.b0 @ V == pytest.approx(37.45, abs=0.005)  # SPEC 3
    assert solve_mmdp(model).value > model.b0 @ V


def test_map_is_configurable():
    text = "1b # .\n.  # .\n.  . 2a\n"
    model = grid_world(text, success=1.0)
    P = model.local_T[0]
    # a move into a wall leaves the robot in place
    assert P[2, 0, 0] == 1.0  # E from (0,0) hits the wall at (0,1)
    assert P[1, 0, 3] == 1.0  # S from (0,0) reaches (1,0)
    assert GridMap.parse(text).walls == {(0, 1), (1, 1)}


@pytest.mark.parametrize(
    "text, message",
    [
        ("1 . .\n. . .\n. . 2", "have goals"),
        ("1b . .\n. .\n. . 2a", "row 1 has 2 cells"),
        ("1b . ?\n. . .\n. . 2a", "unexpected '\\?'"),
    ],
)
def test_bad_maps_are_reported(text, message):
    with pytest.raises(ModelError, match=message):
        GridMap.parse(text)
