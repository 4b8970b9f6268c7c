"""The PettingZoo ``ParallelEnv`` over a Dec-POMDP (imports PettingZoo and Gymnasium)."""

from __future__ import annotations

import re
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from decpomdp import simulate
from decpomdp._rng import resolve_rng
from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP, TIDecPOMDP
from decpomdp.models.joint import component_table, joint_index
from decpomdp.problems.grid import PAPER_MAP, GridMap
from decpomdp.problems.robot_grid import RobotGrid

__all__ = ["DecPOMDPParallelEnv"]

_CELL_NAME = re.compile(r"^\((\d+),(\d+)\)$")


class DecPOMDPParallelEnv(ParallelEnv):
    """A Dec-POMDP as a PettingZoo parallel environment (see :func:`decpomdp.envs.parallel_env`).

    One ``step`` is one step of the model: the agents' individual actions form
    the joint action ``a`` (last agent fastest, ``models/joint.py``), the next
    state is drawn from ``T[a, s, :]``, the joint observation from
    ``O[a, s', :]``, and every agent gets its own component of it and the
    same realized reward (``R_obs[a, s, s', z]`` where the model has it, else
    ``realized_reward()[a, s, s']``), as the learner sees them.

    Conventions:

    - ``reset`` draws the start state from ``b0`` and returns observation
      ``0`` for every agent with ``infos[agent] == {"observed": False}``: there
      is no observation before the first step. After a step the flag is True.
    - ``terminations`` are always False (the problems here reset themselves);
      ``truncations`` become True for every agent after ``max_steps`` steps,
      and ``agents`` is then empty until the next ``reset``.
    - ``state()`` is the joint state index, an element of ``state_space =
      Discrete(n_states)``; ``state_name()`` gives its name.
    - Randomness: one PCG64 ``numpy.random.Generator`` (``np_random``), seeded
      by ``reset(seed=...)`` (or installed by ``reset(options={"rng": g})``);
      ``reset()`` without a seed continues the stream. ``reset`` draws one uniform
      (the start state); each step draws two (next state, then observation), or,
      with ``draws="learner"``, ``n + 2`` of which it uses the last two, as a
      learning trial does, so that an environment given a trial's learning stream
      and the learner's actions replays that trial. Every draw goes through the
      one simulator, :mod:`decpomdp.simulate`.

    Attributes
    ----------
    model : the flat :class:`~decpomdp.DecPOMDP` being simulated.
    discount : the model's discount (or the override given).
    max_steps : the episode length, or ``None`` for one endless stream.
    """

    metadata: dict[str, Any] = {
        "render_modes": ["ansi", "human"], "name": "decpomdp_v0", "is_parallelizable": True,
    }

    def __init__(
        self,
        model_or_name: Any,
        *,
        max_steps: int | None = None,
        discount: float | None = None,
        render_mode: str | None = None,
        grid_map: GridMap | str | None = None,
        draws: str = "env",
    ) -> None:
        if draws not in ("env", "learner"):
            raise ConfigError(f"draws must be 'env' or 'learner', got {draws!r}")
        self._draws = draws
        if isinstance(model_or_name, (DecPOMDP, TIDecPOMDP, RobotGrid)):
            source = model_or_name.with_discount(discount)
        else:
            from decpomdp.problems import load

            source = load(model_or_name, discount=discount)
        if max_steps is not None and (isinstance(max_steps, bool) or int(max_steps) != max_steps
                                      or max_steps < 1):
            raise ConfigError(f"max_steps must be a positive integer or None, got {max_steps!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self._factored = isinstance(source, RobotGrid)
        if self._factored:
            if draws != "env":
                raise ConfigError("draws='learner' needs a flat or TI model, not a robot-grid")
            self._init_factored(source, max_steps, render_mode)
            return
        model = source.flatten()
        self.model: DecPOMDP = model
        self.discount = float(model.discount)
        self.max_steps = None if max_steps is None else int(max_steps)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "name": f"decpomdp_{model.name}"}

        self.possible_agents = [f"agent_{k}" for k in range(model.n_agents)]
        self.agents: list[str] = []
        # Spaces are built once: PettingZoo requires the same object on every call
        # (so that seeding a space sticks).
        self._action_spaces = {
            agent: spaces.Discrete(n) for agent, n in zip(self.possible_agents, model.n_actions)
        }
        self._observation_spaces = {
            agent: spaces.Discrete(n)
            for agent, n in zip(self.possible_agents, model.n_observations)
        }
        self.state_space = spaces.Discrete(model.n_states)

        self._reward = simulate.realized_reward_table(model)
        self._obs_components = component_table(model.n_observations)
        self._rng: np.random.Generator | None = None
        self._grid = _grid_layout(source, grid_map)

        self._state = 0
        self._t = 0
        self._last: tuple[tuple[int, ...], tuple[int, ...], float] | None = None

    # -- PettingZoo API ----------------------------------------------------
    def observation_space(self, agent: str) -> spaces.Discrete:
        """``Discrete(|Z^k|)`` for agent ``agent_k`` (the same object every call)."""
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        """``Discrete(|A^k|)`` for agent ``agent_k`` (the same object every call)."""
        return self._action_spaces[agent]

    @property
    def np_random(self) -> np.random.Generator:
        """The environment's Generator (created unseeded on first use)."""
        if self._rng is None:
            self._rng = resolve_rng(None)
        return self._rng

    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.int64], dict[str, dict]]:
        """Start an episode: draw ``s_0 ~ b0``; every agent observes ``0`` with ``observed=False``.

        ``seed`` reseeds the Generator (PCG64); ``None`` continues its stream.
        ``options={"rng": generator}`` installs a Generator instead (e.g. a learning
        trial's stream, :func:`decpomdp.learning.learner.trial_streams`, to replay it);
        other options are ignored.
        """
        if options and "rng" in options:
            self._rng = resolve_rng(options["rng"])
        elif seed is not None:
            self._rng = resolve_rng(int(seed))
        rng = self.np_random
        if self._factored:
            b0 = self.model.b0_marginals
            self._state = np.array([simulate.sample_start(b0[k], u)
                                    for k, u in enumerate(rng.random(len(b0)))], dtype=np.int64)
        else:
            self._state = simulate.sample_start(self.model.b0, rng.random())
        self._t = 0
        self._last = None
        self.agents = list(self.possible_agents)
        observations = {agent: np.int64(0) for agent in self.agents}
        infos = {agent: {"observed": False} for agent in self.agents}
        return observations, infos

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """One joint step; returns ``(observations, rewards, terminations, truncations, infos)``."""
        if not self.agents:
            raise ValueError("the episode is over (or never started): call reset() first")
        missing = [agent for agent in self.agents if agent not in actions]
        extra = [agent for agent in actions if agent not in self.agents]
        if missing or extra:
            raise ValueError(
                f"step needs one action for each of {self.agents}; "
                f"missing {missing}, unknown {extra}"
            )
        components = []
        for k, agent in enumerate(self.possible_agents):
            a_k = int(actions[agent])
            if not 0 <= a_k < self.model.n_actions[k]:
                raise ValueError(
                    f"{agent}: action {a_k} is outside [0, {self.model.n_actions[k]})"
                )
            components.append(a_k)
        rng = self.np_random
        if self._factored:
            # one uniform per robot (its local move): O(n), whatever 9^n is
            y, zs, reward = self.model.step(self._state, np.array(components), rng.random(len(
                components)))
            self._state = y
            z_components = tuple(int(c) for c in zs)
        else:
            a = joint_index(components, self.model.n_actions)
            if self._draws == "learner":  # the learner's n + 2 per step: actions, s', z
                u_state, u_obs = rng.random(self.model.n_agents + 2)[-2:]
            else:
                u_state, u_obs = rng.random(2)
            s_next, z, reward = simulate.step(self.model.T, self.model.O, self._reward,
                                              self._state, a, u_state, u_obs)
            self._state = s_next
            z_components = tuple(int(c) for c in self._obs_components[z])
        self._t += 1
        self._last = (tuple(components), z_components, reward)

        agents = self.agents
        observations = {agent: np.int64(z_components[k]) for k, agent in enumerate(agents)}
        rewards = {agent: reward for agent in agents}
        terminations = {agent: False for agent in agents}
        truncated = self.max_steps is not None and self._t >= self.max_steps
        truncations = {agent: truncated for agent in agents}
        infos = {agent: {"observed": True} for agent in agents}
        if truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def state(self) -> np.int64 | np.ndarray:
        """The joint state index (an element of ``state_space``); factored models: the local
        states ``(n,)`` (an element of ``MultiDiscrete``)."""
        if self._factored:
            return np.array(self._state, dtype=np.int64)
        return np.int64(self._state)

    def state_name(self) -> str:
        """The model's name of the current joint state."""
        if self._factored:
            names = self.model.local_state_names
            return " ".join(names[k][x] for k, x in enumerate(self._state))
        return self.model.state_names[self._state]

    def render(self) -> str | None:
        """Text picture of the step: the map with the robots for grid problems, else the state name.

        ``render_mode="ansi"`` returns it, ``"human"`` prints it, ``None``
        returns ``None`` (as Gymnasium environments do).
        """
        if self.render_mode is None:
            return None
        text = self._render_text()
        if self.render_mode == "human":
            print(text)
            return None
        return text

    def close(self) -> None:
        """Nothing to release."""

    # -- rendering ---------------------------------------------------------
    def _render_text(self) -> str:
        model = self.model
        lines = [f"step {self._t}: state {self.state_name()}"]
        if self._factored:
            lines += _draw_robots(model, self._state)
        elif self._grid is not None:
            lines += self._grid.draw(self._state)
        if self._last is not None:
            acts, obs, reward = self._last
            action_names = " ".join(model.action_names[k][c] for k, c in enumerate(acts))
            obs_names = " ".join(model.observation_names[k][c] for k, c in enumerate(obs))
            lines.append(f"last actions: {action_names}; observations: {obs_names}; "
                         f"reward {reward:g}")
        return "\n".join(lines)


    def _init_factored(self, model: RobotGrid, max_steps: int | None,
                       render_mode: str | None) -> None:
        """A factored model (``robot-grid``): stepped robot by robot, never flattened.

        ``state()`` is the ``(n,)`` local states (``state_space = MultiDiscrete``);
        each step draws one uniform per robot (its local move); observations are
        deterministic given the new state.
        """
        self.model = model  # type: ignore[assignment]
        self.discount = float(model.discount)
        self.max_steps = None if max_steps is None else int(max_steps)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "name": f"decpomdp_{model.name}"}
        self.possible_agents = [f"agent_{k}" for k in range(model.n_agents)]
        self.agents = []
        self._action_spaces = {
            agent: spaces.Discrete(n) for agent, n in zip(self.possible_agents, model.n_actions)
        }
        self._observation_spaces = {
            agent: spaces.Discrete(n)
            for agent, n in zip(self.possible_agents, model.n_observations)
        }
        self.state_space = spaces.MultiDiscrete(list(model.n_local_states))
        self._rng = None
        self._grid = None
        self._state = np.zeros(model.n_agents, dtype=np.int64)
        self._t = 0
        self._last = None


def _draw_robots(model: RobotGrid, local: np.ndarray) -> list[str]:
    """The map of a ``robot-grid`` with each robot's number in its cell."""
    width = model.width
    tokens = [["."] * width for _ in range(3)]
    for k, x in enumerate(local):
        r, c = divmod(int(model.cells[k, int(x)]), width)
        tokens[r][c] = str(k + 1) if tokens[r][c] == "." else tokens[r][c] + "," + str(k + 1)
    size = max(len(t) for row in tokens for t in row)
    return [" ".join(t.ljust(size) for t in row).rstrip() for row in tokens]


class _GridLayout:
    """How to draw a grid model's joint state: robot positions (and goals and walls, if known)."""

    def __init__(self, height: int, width: int, cells: np.ndarray, grid: GridMap | None) -> None:
        self.height, self.width = height, width
        self.cells = cells  # (n_states, n_agents) each robot's (row, col) packed as row*width+col
        self.grid = grid

    def draw(self, state: int) -> list[str]:
        tokens = [["."] * self.width for _ in range(self.height)]
        if self.grid is not None:
            for r, c in self.grid.walls:
                tokens[r][c] = "#"
            for k, (r, c) in enumerate(self.grid.goals):
                tokens[r][c] = chr(ord("a") + k)
        robots: dict[tuple[int, int], str] = {}
        for k, cell in enumerate(self.cells[state]):
            rc = divmod(int(cell), self.width)
            robots[rc] = robots.get(rc, "") + str(k + 1)
        for (r, c), digits in robots.items():
            tokens[r][c] = digits
        size = max(len(t) for row in tokens for t in row)
        return [" ".join(t.ljust(size) for t in row).rstrip() for row in tokens]


def _grid_layout(
    source: DecPOMDP | TIDecPOMDP, grid_map: GridMap | str | None
) -> _GridLayout | None:
    """A layout where all local states are named ``(row,col)`` cells (the grid problems)."""
    if not isinstance(source, TIDecPOMDP):
        return None
    names = source.local_state_names
    rows: list[list[tuple[int, int]]] = []
    for agent_names in names:
        cells = []
        for n in agent_names:
            m = _CELL_NAME.match(n)
            if m is None:
                return None
            cells.append((int(m.group(1)), int(m.group(2))))
        rows.append(cells)
    height = 1 + max(r for agent in rows for r, _ in agent)
    width = 1 + max(c for agent in rows for _, c in agent)
    if isinstance(grid_map, str):
        grid_map = GridMap.parse(grid_map)
    if grid_map is None and source.name == "paper-grid":
        grid_map = GridMap.parse(PAPER_MAP)
    if grid_map is not None and (grid_map.height, grid_map.width) != (height, width):
        raise ConfigError(
            f"grid_map is {grid_map.height}x{grid_map.width} but the model's cells span "
            f"{height}x{width}"
        )
    # robot k's cell index row*width+col in every joint state
    local = [np.array([r * width + c for r, c in agent]) for agent in rows]
    table = component_table(source.n_local_states)
    where = np.stack([local[k][table[:, k]] for k in range(source.n_agents)], axis=1)
    return _GridLayout(height, width, where, grid_map)
