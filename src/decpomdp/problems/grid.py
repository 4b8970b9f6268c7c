"""The paper's grid world (paper §4, Fig. 2a; SPEC 3), built as a TI model.

Map format (one line per row, cells separated by white space, row 0 on top):
``.`` a free cell, ``#`` a wall, otherwise a token of digits and letters:
digit ``k`` marks robot ``k``'s start (robots count from 1), the ``k``-th
lower-case letter (``a`` for robot 1) its goal. The paper's map::

    1b . .
    .  . .
    .  . 2a
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from decpomdp.models import ModelError, TIDecPOMDP
from decpomdp.models.joint import component_table, joint_index

__all__ = ["GridMap", "PAPER_MAP", "grid_world", "paper_grid", "ACTIONS", "OBSERVATIONS"]

#: Actions in index order, with their (row, col) displacement.
ACTIONS = ("N", "S", "E", "W")
_MOVES = ((-1, 0), (1, 0), (0, 1), (0, -1))
#: Observations in index order.
OBSERVATIONS = ("Null", "Goal", "Crash")

PAPER_MAP = """\
1b . .
.  . .
.  . 2a
"""


@dataclass(frozen=True)
class GridMap:
    """A grid layout: size, walls, and each robot's start and goal cell ``(row, col)``."""

    height: int
    width: int
    walls: frozenset[tuple[int, int]]
    starts: tuple[tuple[int, int], ...]
    goals: tuple[tuple[int, int], ...]

    @classmethod
    def parse(cls, text: str) -> GridMap:
        """Read the text map format described in this module's docstring."""
        rows = [line.split() for line in text.strip("\n").splitlines() if line.strip()]
        if not rows:
            raise ModelError("grid map: the map is empty")
        width = len(rows[0])
        walls: set[tuple[int, int]] = set()
        starts: dict[int, tuple[int, int]] = {}
        goals: dict[int, tuple[int, int]] = {}
        for r, row in enumerate(rows):
            if len(row) != width:
                raise ModelError(f"grid map: row {r} has {len(row)} cells, row 0 has {width}")
            for c, token in enumerate(row):
                if token == "#":
                    walls.add((r, c))
                    continue
                if token == ".":
                    continue
                for ch in token:
                    if ch.isdigit() and ch != "0":
                        starts.setdefault(int(ch), (r, c))
                    elif "a" <= ch <= "z":
                        goals.setdefault(ord(ch) - ord("a") + 1, (r, c))
                    else:
                        raise ModelError(
                            f"grid map: row {r}, column {c}: unexpected {ch!r} in {token!r} "
                            "(expected '.', '#', a robot digit 1-9 or a goal letter a-z)"
                        )
        n = len(starts)
        if n == 0 or sorted(starts) != list(range(1, n + 1)) or sorted(goals) != sorted(starts):
            raise ModelError(
                f"grid map: robots {sorted(starts)} have starts and {sorted(goals)} have goals; "
                "robots 1..n need one of each"
            )
        return cls(
            height=len(rows),
            width=width,
            walls=frozenset(walls),
            starts=tuple(starts[k] for k in range(1, n + 1)),
            goals=tuple(goals[k] for k in range(1, n + 1)),
        )

    @property
    def n_cells(self) -> int:
        return self.height * self.width

    def cell(self, rc: tuple[int, int]) -> int:
        """Cell index ``row * width + col``."""
        return rc[0] * self.width + rc[1]


def _local_transitions(grid: GridMap, success: float) -> np.ndarray:
    """``P[a, x, y]`` for one robot: move with probability ``success``, else stay."""
    C = grid.n_cells
    P = np.zeros((len(ACTIONS), C, C))
    for a, (dr, dc) in enumerate(_MOVES):
        for r in range(grid.height):
            for c in range(grid.width):
                x = grid.cell((r, c))
                nr, nc = r + dr, c + dc
                blocked = not (0 <= nr < grid.height and 0 <= nc < grid.width)
                blocked = blocked or (nr, nc) in grid.walls
                if blocked or (r, c) in grid.walls:
                    P[a, x, x] = 1.0
                else:
                    P[a, x, grid.cell((nr, nc))] += success
                    P[a, x, x] += 1.0 - success
    return P


def grid_world(
    grid: GridMap | str = PAPER_MAP,
    success: float = 0.8,
    goal_reward: float = 20.0,
    collision_reward: float = -10.0,
    step_reward: float = -1.0,
    discount: float = 0.95,
    name: str = "paper-grid",
    reward: str = "arrival",
    reset: str = "next-step",
) -> TIDecPOMDP:
    """The grid world of SPEC 3 on any map, as a :class:`TIDecPOMDP`.

    Reward of a step, from the joint state ``y`` it reaches: ``goal_reward``
    if every robot is on its goal, else ``collision_reward`` if two robots share
    a cell, else ``step_reward``. From the all-on-goal state every joint action
    resets to the start state with reward 0 (the one joint exception). Robot
    ``k`` observes ``Crash`` if it shares its cell, else ``Goal`` on its goal,
    else ``Null``.

    The two other readings of the paper's text (SPEC 3, "Grid readings"):

    - ``reward="being"``: ``goal_reward`` is paid by the step that *starts* in the
      all-on-goal state (the reset step); the arriving step pays as any other
      state it reaches (``step_reward``, or ``collision_reward``).
    - ``reset="same-step"``: a step that would reach the all-on-goal state goes
      to the start state instead and pays ``goal_reward``, so the all-on-goal
      state is never occupied. Its rows are joint exceptions. Such a step ends
      in the start state like a step that reaches it by moving, so the realized
      reward ``R_next[a, s, y]`` of an outcome is the expectation of the reward
      given ``(a, s, y)`` (``R`` is unchanged by that choice).

    The two together are an error.
    """
    if isinstance(grid, str):
        grid = GridMap.parse(grid)
    if not 0.0 <= success <= 1.0:
        raise ModelError(f"success probability {success} is outside [0, 1]")
    if reward not in ("arrival", "being"):
        raise ModelError(f"reward reading must be 'arrival' or 'being', got {reward!r}")
    if reset not in ("next-step", "same-step"):
        raise ModelError(f"reset reading must be 'next-step' or 'same-step', got {reset!r}")
    if reward == "being" and reset == "same-step":
        raise ModelError(
            "reward=being and reset=same-step exclude each other: with a same-step reset "
            "the all-on-goal state is never occupied, so nothing is paid for being in it"
        )
    n, C = len(grid.starts), grid.n_cells
    P = _local_transitions(grid, success)
    local_sizes = (C,) * n
    cells = component_table(local_sizes)  # (S, n): each robot's cell
    S = len(cells)
    goals = np.array([grid.cell(g) for g in grid.goals])
    start = joint_index([grid.cell(s) for s in grid.starts], local_sizes)
    all_goal = joint_index(goals.tolist(), local_sizes)

    on_goal = cells == goals[None, :]  # (S, n)
    shared = np.zeros_like(on_goal)
    for k in range(n):
        others = np.delete(cells, k, axis=1)
        shared[:, k] = (others == cells[:, [k]]).any(axis=1)
    reward_of = np.where(
        on_goal.all(axis=1),
        goal_reward,
        np.where(shared.any(axis=1), collision_reward, step_reward),
    )

    A = len(ACTIONS) ** n
    local_obs = np.where(shared, 2, np.where(on_goal, 1, 0))  # (S, n)
    z_of = np.array([joint_index(o, (3,) * n) for o in local_obs])
    O = np.zeros((A, S, 3**n))
    O[:, np.arange(S), z_of] = 1.0

    ti = TIDecPOMDP(
        local_T=(P,) * n,
        n_observations=(3,) * n,
        R=np.zeros((A, S)),
        b0=np.eye(S)[start],
        discount=discount,
        O=O,
        exception_states=np.array([all_goal]),
        exception_T=np.broadcast_to(np.eye(S)[start], (1, A, S)).copy(),
        local_state_names=tuple(
            tuple(f"({r},{c})" for r in range(grid.height) for c in range(grid.width))
            for _ in range(n)
        ),
        action_names=(ACTIONS,) * n,
        observation_names=(OBSERVATIONS,) * n,
        name=name,
        validate=False,
    )
    R_next = np.broadcast_to(reward_of[None, None, :], (A, S, S)).copy()
    R_next[:, all_goal, :] = 0.0
    T = ti.joint_T()
    import dataclasses

    if reward == "being":
        # the arrival is paid as an ordinary state, the reset step pays for being there
        arrive = collision_reward if shared[all_goal].any() else step_reward
        R_next[:, :, all_goal] = arrive
        R_next[:, all_goal, :] = goal_reward
    elif reset == "same-step":
        # the arriving step's mass on the all-on-goal state moves to the start state
        into = T[:, :, all_goal].copy()
        into[:, all_goal] = 0.0  # the reset row itself already goes to the start state
        pays = T * R_next  # (A, S, S): reward mass of each outcome, before the redirect
        T[:, :, start] += into
        T[:, :, all_goal] -= into
        pays[:, :, start] += into * goal_reward
        pays[:, :, all_goal] -= into * goal_reward
        R_next = np.divide(pays, T, out=R_next.copy(), where=T > 0.0)
        rows = np.flatnonzero(into.any(axis=0))
        rows = rows[rows != all_goal]
        exc = np.sort(np.concatenate([np.array([all_goal]), rows]))
        ti = dataclasses.replace(
            ti,
            exception_states=exc,
            exception_T=np.ascontiguousarray(T[:, exc, :].transpose(1, 0, 2)),
            validate=False,
        )
        R = pays.sum(axis=2)
        return dataclasses.replace(ti, R=R, R_next=R_next, validate=True)
    R = np.einsum("asy,asy->as", T, R_next)
    return dataclasses.replace(ti, R=R, R_next=R_next, validate=True)


def paper_grid(discount: float = 0.95, **kwargs) -> TIDecPOMDP:
    """The paper's 3×3 two-robot grid world (SPEC 3), bundled as ``paper-grid``."""
    return grid_world(PAPER_MAP, discount=discount, **kwargs)
