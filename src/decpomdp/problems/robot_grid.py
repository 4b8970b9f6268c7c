"""``robot-grid``: n robots on tiles of the paper's crossing, a TI model built from local pieces.

The family behind the paper's promise of locality (Melo, ECAI 2008, sections
3.2 and 5; issue 12). Robots come in pairs, one pair per tile; tile ``i`` is
the paper's 3 × 3 crossing (SPEC 3) on columns ``2i .. 2i+2`` of a map of
3 rows and ``2 t + 1`` columns (``t`` tiles), so that neighbouring tiles share
one column and their robots can meet there. Robot ``2i`` starts in the tile's
top-left corner and must reach the bottom-right one; robot ``2i+1`` the
reverse (an odd last robot has its tile to itself). A robot never leaves its
tile (the tile's border is a wall for it), so its local state is its cell in
the tile (9 states, index ``row * 3 + col`` within the tile) and the density
of robots stays the same as ``n`` grows::

    1b . 3d . 5f . .       six robots: 1, 2 on tile 0 (columns 0-2),
    .  . .  . .  . .       3, 4 on tile 1 (columns 2-4), 5, 6 on tile 2
    .  . 2a . 4c . 6e      (the text map format of decpomdp.problems.grid)

Dynamics and rewards (shared by all robots):

- each robot's move N/S/E/W succeeds with probability ``success`` and
  otherwise leaves it in place; into the tile's border it stays;
- arriving at its goal pays ``goal_reward`` (+20); its next move, whatever the
  action, takes it back to its start with reward 0 (a *local* reset, so the
  model is fully transition-independent); any other step pays ``step_reward``
  (-1); these are the local terms ``r_k(x^k, a^k, y^k)``;
- each pair of robots in one cell after the step pays ``collision_reward``
  (-10): the pairwise terms ``r_kj(y^k, y^j)``;
- robot ``k`` observes, from the new state: ``Crash`` if another robot is in
  its cell, else ``Goal`` on its goal, else ``Null`` (SPEC 3's observations).

:class:`RobotGrid` keeps only these pieces. Its sizes (``n_states = 9^n``,
more than ``10^29`` for 32 robots) are plain Python integers computed without
flattening anything; :meth:`RobotGrid.ti` builds the equivalent
:class:`~decpomdp.models.TIDecPOMDP` (and :meth:`flatten` the flat model) only
where it fits in memory (two or three robots), for the joint learner, the
planners and the tests that check the pieces against a flat construction.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from decpomdp.budget import array_bytes
from decpomdp.models import ModelError, TIDecPOMDP
from decpomdp.models.decpomdp import replace_discount
from decpomdp.models.joint import component_table
from decpomdp.problems.grid import ACTIONS, OBSERVATIONS

__all__ = ["RobotGrid", "robot_grid", "TILE", "FLAT_LIMIT"]

#: Side of a tile (the paper's 3 × 3 crossing).
TILE = 3
_MOVES = ((-1, 0), (1, 0), (0, 1), (0, -1))
#: Bytes the joint arrays of :meth:`RobotGrid.ti` may take (its ``R_next`` and ``O``).
FLAT_LIMIT = 2**30
_NULL, _GOAL, _CRASH = 0, 1, 2


@dataclass(frozen=True, eq=False)
class RobotGrid:
    """``n`` robots on tiles of 3 × 3 crossings: local pieces of a TI Dec-POMDP (module doc).

    Attributes
    ----------
    n_tiles : int
        Tiles side by side; the map is ``3`` rows by ``width = 2 n_tiles + 1`` columns.
    cells : (n, 9) int64
        ``cells[k, x]``: global cell ``row * width + col`` of robot ``k``'s local state ``x``.
    local_T : (n, 4, 9, 9) float64
        ``P^k[a, x, y]``, local resets included (rows of the goal go to the start).
    local_R : (n, 4, 9, 9) float64
        Local reward ``r_k(x, a, y)`` indexed ``[a, x, y]``.
    collision_reward : float
        Pairwise reward ``r_kj(y^k, y^j)`` when ``cells[k, y^k] == cells[j, y^j]``.
    starts, goals : (n,) int64
        Each robot's local start and goal state.
    discount : float
    name : str
    success, goal_reward, step_reward : float
        The parameters the pieces were built from.
    """

    n_tiles: int
    cells: np.ndarray
    local_T: np.ndarray
    local_R: np.ndarray
    collision_reward: float
    starts: np.ndarray
    goals: np.ndarray
    discount: float = 0.95
    name: str = "robot-grid"
    success: float = 0.8
    goal_reward: float = 20.0
    step_reward: float = -1.0
    validate: bool = field(default=True, compare=False)

    def __post_init__(self) -> None:
        for what in ("cells", "starts", "goals"):
            a = np.array(getattr(self, what), dtype=np.int64)
            a.flags.writeable = False
            object.__setattr__(self, what, a)
        for what in ("local_T", "local_R"):
            a = np.array(getattr(self, what), dtype=np.float64)
            a.flags.writeable = False
            object.__setattr__(self, what, a)
        object.__setattr__(self, "discount", float(self.discount))
        if self.validate:
            n = self.n_agents
            if self.local_T.shape != (n, 4, TILE * TILE, TILE * TILE):
                raise ModelError(f"local_T has shape {self.local_T.shape}, expected ({n}, 4, 9, 9)")
            sums = self.local_T.sum(axis=3)
            if (self.local_T < 0).any() or np.abs(sums - 1.0).max() > 1e-6:
                k, a, x = np.argwhere(np.abs(sums - 1.0) > 1e-6)[0]
                raise ModelError(f"local_T[{k}][{a}, {x}] sums to {sums[k, a, x]}")
            if not 0.0 <= self.discount <= 1.0:
                raise ModelError(f"discount {self.discount} is outside [0, 1]")

    # -- sizes (never flattened) --------------------------------------------
    @property
    def n_agents(self) -> int:
        return int(self.cells.shape[0])

    @property
    def width(self) -> int:
        """Columns of the map."""
        return 2 * self.n_tiles + 1

    @property
    def n_cells(self) -> int:
        """Cells of the map (``3 * width``)."""
        return TILE * self.width

    @property
    def n_actions(self) -> tuple[int, ...]:
        return (len(ACTIONS),) * self.n_agents

    @property
    def n_observations(self) -> tuple[int, ...]:
        return (len(OBSERVATIONS),) * self.n_agents

    @property
    def n_local_states(self) -> tuple[int, ...]:
        return (TILE * TILE,) * self.n_agents

    @property
    def n_states(self) -> int:
        """``|X| = 9^n`` (a Python integer: no overflow)."""
        return math.prod(self.n_local_states)

    @property
    def n_joint_actions(self) -> int:
        return math.prod(self.n_actions)

    @property
    def n_joint_observations(self) -> int:
        return math.prod(self.n_observations)

    @property
    def is_transition_independent(self) -> bool:
        return True

    @property
    def action_names(self) -> tuple[tuple[str, ...], ...]:
        return (ACTIONS,) * self.n_agents

    @property
    def observation_names(self) -> tuple[tuple[str, ...], ...]:
        return (OBSERVATIONS,) * self.n_agents

    @property
    def local_state_names(self) -> tuple[tuple[str, ...], ...]:
        return tuple(
            tuple(f"({c // self.width},{c % self.width})" for c in self.cells[k])
            for k in range(self.n_agents)
        )

    @cached_property
    def neighbours(self) -> tuple[tuple[int, ...], ...]:
        """``neighbours[k]``: the robots whose tiles share a cell with robot ``k``'s (sorted).

        Only these can ever share a cell with ``k``: at most 5 with two robots per tile.
        """
        sets = [set(map(int, row)) for row in self.cells]
        return tuple(
            tuple(j for j in range(self.n_agents) if j != k and sets[k] & sets[j])
            for k in range(self.n_agents)
        )

    @property
    def b0_marginals(self) -> np.ndarray:
        """``(n, 9)``: each robot starts in its start cell with probability 1."""
        return np.eye(TILE * TILE)[self.starts]

    # -- the model as a whole -----------------------------------------------
    def with_discount(self, discount: float | None) -> RobotGrid:
        return replace_discount(self, discount)

    def content_hash(self) -> str:
        """SHA-256 of the pieces, the sizes and the discount."""
        h = hashlib.sha256()
        h.update(repr(("robot-grid", self.n_tiles, self.n_agents, self.discount,
                       float(self.collision_reward))).encode())
        for array in (self.cells, self.local_T, self.local_R, self.starts, self.goals):
            h.update(np.ascontiguousarray(array).tobytes())
        return h.hexdigest()

    def step(
        self, x: np.ndarray, a: np.ndarray, u: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """One factored step: local moves, then observations and the shared reward.

        Parameters
        ----------
        x, a : (n,) local states and actions.
        u : (n,) uniforms, ``u[k]`` draws robot ``k``'s next local state from
            ``P^k[a^k, x^k, .]`` (inverse CDF).

        Returns
        -------
        y : (n,) next local states, z : (n,) observations, r : the realized shared
        reward ``Σ_k r_k(x^k, a^k, y^k) + Σ_{k<j} r_kj(y^k, y^j)``.
        Work and memory: ``O(n)`` (one count per cell), whatever ``9^n`` is.
        """
        n = self.n_agents
        y = np.empty(n, dtype=np.int64)
        r = 0.0
        for k in range(n):
            y[k] = _sample(self.local_T[k, a[k], x[k]], u[k])
            r += float(self.local_R[k, a[k], x[k], y[k]])
        where = self.cells[np.arange(n), y]
        count = np.bincount(where, minlength=self.n_cells)
        for c in count[count > 1]:
            r += float(self.collision_reward) * (int(c) * (int(c) - 1) // 2)
        z = np.where(count[where] > 1, _CRASH, np.where(y == self.goals, _GOAL, _NULL))
        return y, z.astype(np.int64), r

    def joint_bytes(self) -> int:
        """Bytes of the largest joint arrays :meth:`ti` would build (``R_next`` and ``O``)."""
        S, A, Z = self.n_states, self.n_joint_actions, self.n_joint_observations
        return array_bytes((A, S, S)) + array_bytes((A, S, Z)) + array_bytes((A, S, S))

    def ti(self) -> TIDecPOMDP:
        """The same model as a :class:`TIDecPOMDP` (joint ``O``, ``R``, ``R_next``; cached).

        Raises :class:`ModelError` where its joint arrays would exceed
        :data:`FLAT_LIMIT` bytes (beyond three robots).
        """
        return self._ti

    def flatten(self):
        """The flat :class:`~decpomdp.models.DecPOMDP` (where :meth:`ti` fits)."""
        return self.ti().flatten()

    @cached_property
    def _ti(self) -> TIDecPOMDP:
        need = self.joint_bytes()
        if need > FLAT_LIMIT:
            raise ModelError(
                f"{self.name}: the joint model of {self.n_agents} robots ({self.n_states} states, "
                f"{self.n_joint_actions} joint actions) needs {need / 2**30:.1f} GiB; "
                f"the factored learner and simulator work on the local pieces instead"
            )
        n, X = self.n_agents, TILE * TILE
        sizes = (X,) * n
        states = component_table(sizes)  # (S, n) local states of every joint state
        acts = component_table(self.n_actions)  # (A, n)
        S, A = len(states), len(acts)
        where = self.cells[np.arange(n)[None, :], states]  # (S, n) global cells
        same = where[:, :, None] == where[:, None, :]  # (S, n, n)
        pairs = (same.sum(axis=(1, 2)) - n) // 2
        pair_reward = self.collision_reward * pairs  # (S,) by the state reached
        crash = same.sum(axis=2) > 1  # (S, n)
        local_z = np.where(crash, _CRASH, np.where(states == self.goals[None, :], _GOAL, _NULL))
        z_of = (local_z * (3 ** np.arange(n - 1, -1, -1))[None, :]).sum(axis=1)
        O = np.zeros((A, S, 3**n))
        O[:, np.arange(S), z_of] = 1.0
        R_next = np.broadcast_to(pair_reward[None, None, :], (A, S, S)).copy()
        for k in range(n):
            # local term r_k(x^k, a^k, y^k) on every (a, x, y)
            R_next += self.local_R[k][acts[:, k][:, None, None], states[:, k][None, :, None],
                                      states[:, k][None, None, :]]
        ti = TIDecPOMDP(
            local_T=tuple(self.local_T),
            n_observations=self.n_observations,
            R=np.zeros((A, S)),
            b0=np.eye(S)[int(np.ravel_multi_index(tuple(self.starts), sizes))],
            discount=self.discount,
            O=O,
            local_state_names=self.local_state_names,
            action_names=self.action_names,
            observation_names=self.observation_names,
            name=self.name,
            validate=False,
        )
        R = np.einsum("asy,asy->as", ti.joint_T(), R_next)
        return dataclasses.replace(ti, R=R, R_next=R_next, validate=True)

    # The joint learner, the planners and the MMDP read a TI model's joint
    # pieces; for two or three robots they are :meth:`ti`'s.
    def __getattr__(self, name: str):
        if name in _JOINT:
            return getattr(self.ti(), name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    # -- single-agent pieces (the factored learner's initialisation) --------
    def single_agent_Q(self, k: int, discount: float | None = None, tol: float = 1e-10
                       ) -> np.ndarray:
        """``Q*_k[x, c]`` of robot ``k``'s own MDP on its local rewards (value iteration).

        ``Q_k[x, c] = Σ_y P^k[c, x, y] (r_k(x, c, y) + gamma V_k[y])``, to a sup-norm
        error below ``tol``: "a fully observable, single agent model" (the paper's abstract).
        """
        gamma = self.discount if discount is None else float(discount)
        if not 0.0 <= gamma < 1.0:
            raise ModelError(f"single-agent Q* needs a discount in [0, 1), got {gamma}")
        P, Rl = self.local_T[k], self.local_R[k]
        expected = (P * Rl).sum(axis=2)  # (A, X)
        V = np.zeros(P.shape[1])
        while True:
            Q = expected + gamma * P @ V  # (A, X)
            V_new = Q.max(axis=0)
            residual = float(np.abs(V_new - V).max())
            V = V_new
            if residual * gamma / (1.0 - gamma) < tol or residual == 0.0:
                break
        return np.ascontiguousarray((expected + gamma * P @ V).T)

    def single_agent_value(self, k: int, horizon: int, discount: float | None = None) -> float:
        """Robot ``k``'s optimal ``Σ_{t<horizon} gamma^t r_k`` from its start (backward induction).

        Summed over the robots: an upper bound on any joint policy's score, as
        the pairwise rewards are never positive (by default).
        """
        gamma = self.discount if discount is None else float(discount)
        P, Rl = self.local_T[k], self.local_R[k]
        expected = (P * Rl).sum(axis=2)
        V = np.zeros(P.shape[1])
        for _ in range(horizon):
            V = (expected + gamma * P @ V).max(axis=0)
        return float(V[self.starts[k]])


#: Attributes :meth:`RobotGrid.__getattr__` hands to the TI model.
_JOINT = frozenset({
    "R", "b0", "O", "local_O", "R_next", "exception_states", "exception_T", "state_names",
    "joint_T", "joint_O", "expected_next", "realized_reward", "joint_action_name",
})


def _sample(p: np.ndarray, u: float) -> int:
    """Inverse CDF (as :func:`decpomdp.simulate.sample_index`)."""
    i = int(np.searchsorted(np.cumsum(p), u, side="right"))
    if i >= len(p):
        i = int(np.flatnonzero(p > 0.0)[-1])
    return i


def _tile_transitions(success: float, start: int, goal: int) -> np.ndarray:
    """``P[a, x, y]`` on one 3 × 3 tile: move with ``success``, else stay; goal -> start."""
    X = TILE * TILE
    P = np.zeros((len(ACTIONS), X, X))
    for a, (dr, dc) in enumerate(_MOVES):
        for x in range(X):
            r, c = divmod(x, TILE)
            if x == goal:
                P[a, x, start] = 1.0  # the local reset
                continue
            nr, nc = r + dr, c + dc
            if 0 <= nr < TILE and 0 <= nc < TILE:
                P[a, x, nr * TILE + nc] += success
                P[a, x, x] += 1.0 - success
            else:
                P[a, x, x] = 1.0
    return P


def robot_grid(
    agents: int = 2,
    success: float = 0.8,
    goal_reward: float = 20.0,
    collision_reward: float = -10.0,
    step_reward: float = -1.0,
    discount: float = 0.95,
    name: str = "robot-grid",
) -> RobotGrid:
    """The ``robot-grid`` family (module docstring): ``agents`` robots, two per tile.

    Parameters
    ----------
    agents : number of robots ``n >= 1``.
    success : probability that a move succeeds.
    goal_reward, collision_reward, step_reward : the local arrival reward, the
        pairwise reward of two robots in one cell, the local reward of other steps.
    """
    if isinstance(agents, bool) or int(agents) != agents or agents < 1:
        raise ModelError(f"agents must be an integer >= 1, got {agents!r}")
    if not 0.0 <= success <= 1.0:
        raise ModelError(f"success probability {success} is outside [0, 1]")
    n = int(agents)
    tiles = (n + 1) // 2
    width = 2 * tiles + 1
    X = TILE * TILE
    corner_tl, corner_br = 0, X - 1
    cells = np.zeros((n, X), dtype=np.int64)
    P = np.zeros((n, len(ACTIONS), X, X))
    Rl = np.zeros_like(P)
    starts = np.zeros(n, dtype=np.int64)
    goals = np.zeros(n, dtype=np.int64)
    for k in range(n):
        tile = k // 2
        starts[k], goals[k] = (corner_tl, corner_br) if k % 2 == 0 else (corner_br, corner_tl)
        for x in range(X):
            r, c = divmod(x, TILE)
            cells[k, x] = r * width + 2 * tile + c
        P[k] = _tile_transitions(success, int(starts[k]), int(goals[k]))
        Rl[k] = step_reward
        Rl[k][:, :, goals[k]] = goal_reward  # arrival
        Rl[k][:, goals[k], :] = 0.0  # the reset step
    return RobotGrid(
        n_tiles=tiles, cells=cells, local_T=P, local_R=Rl,
        collision_reward=float(collision_reward), starts=starts, goals=goals,
        discount=discount, name=name, success=float(success),
        goal_reward=float(goal_reward), step_reward=float(step_reward),
    )
