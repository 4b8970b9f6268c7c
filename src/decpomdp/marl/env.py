"""A Dec-POMDP as a batched TorchRL environment (imports torch and TorchRL).

One step of :class:`DecPOMDPTorchEnv` is one step of the model in each of its ``B`` copies,
drawn by the one simulator (:func:`decpomdp.simulate.step_rows`) from uniforms of a NumPy
PCG64 Generator: ``y ~ T[a, s, .]``, ``z ~ O[a, y, .]``, and every agent gets the same
realized reward ``r`` (``R_obs``, else ``R_next``, else ``R``), as the learner sees them.

What each agent sees (:class:`Features`) is its own history only, one step at a time:

- ``("agents", "observation")``, ``(B, n, d)``: agent ``k``'s last own observation
  (one-hot; a last slot for "none yet" at the start), its last own action (one-hot, a last
  slot for "none yet"), its id (one-hot: the agents share one network) and the time
  ``t / H``;
- ``"state"``, ``(B, |S| + 1)``: the model's state one-hot and ``t / H``. Only the
  centralized critic of MAPPO and the mixer of QMIX read it, during training
  (centralized training, decentralized execution); the agents never do.

Episodes are ``max_steps`` steps long (the criterion's horizon), then every copy is
truncated and resets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from decpomdp import simulate
from decpomdp._rng import resolve_rng
from decpomdp.errors import ConfigError
from decpomdp.marl import action_sets_differ
from decpomdp.models import DecPOMDP
from decpomdp.models.joint import component_table, joint_indices

__all__ = ["DecPOMDPTorchEnv", "Features", "GROUP"]

#: The one agent group (parameter sharing: every agent is in it).
GROUP = "agents"


@dataclass(frozen=True)
class Features:
    """The layout of an agent's input vector (width ``dim``), shared by the environment and
    the extracted policy (:class:`decpomdp.marl.policy.MarlPolicy`)."""

    n_agents: int
    n_actions: int  # every agent's (parameter sharing needs one action set)
    n_observations: int  # the largest agent's
    horizon: int

    @property
    def dim(self) -> int:
        """``(|Z| + 1) + (|A| + 1) + n + 1``."""
        return self.n_observations + 1 + self.n_actions + 1 + self.n_agents + 1

    def encode(self, k: int, t: int, last_obs: int | None, last_action: int | None,
               out: np.ndarray | None = None) -> np.ndarray:
        """Agent ``k``'s input at step ``t`` from its own last observation and action
        (``None`` before its first step)."""
        x = np.zeros(self.dim, dtype=np.float32) if out is None else out
        x[:] = 0.0
        z0 = 0
        a0 = self.n_observations + 1
        i0 = a0 + self.n_actions + 1
        x[z0 + (self.n_observations if last_obs is None else int(last_obs))] = 1.0
        x[a0 + (self.n_actions if last_action is None else int(last_action))] = 1.0
        x[i0 + k] = 1.0
        x[-1] = t / self.horizon
        return x

    def encode_batch(self, t: np.ndarray, last_obs: np.ndarray,
                     last_action: np.ndarray) -> np.ndarray:
        """``(B, n, dim)`` inputs: ``t`` ``(B,)``; ``last_obs``, ``last_action`` ``(B, n)``
        with ``-1`` for "none yet"."""
        B, n = last_obs.shape
        x = np.zeros((B, n, self.dim), dtype=np.float32)
        rows = np.arange(B)[:, None]
        agents = np.arange(n)[None, :]
        z = np.where(last_obs < 0, self.n_observations, last_obs)
        a = np.where(last_action < 0, self.n_actions, last_action)
        x[rows, agents, z] = 1.0
        x[rows, agents, self.n_observations + 1 + a] = 1.0
        x[rows, agents, self.n_observations + 1 + self.n_actions + 1 + agents] = 1.0
        x[..., -1] = (t / self.horizon)[:, None]
        return x


def features_of(model: DecPOMDP, horizon: int) -> Features:
    """The input layout for ``model`` (a ConfigError when the agents' action sets differ)."""
    reason = action_sets_differ(model)
    if reason is not None:
        raise ConfigError(f"{model.name}: {reason}")
    return Features(model.n_agents, int(model.n_actions[0]), int(max(model.n_observations)),
                    int(horizon))


class DecPOMDPTorchEnv(EnvBase):
    """``B`` copies of a flat Dec-POMDP as one batched TorchRL environment.

    Parameters
    ----------
    model : the flat :class:`~decpomdp.DecPOMDP`.
    max_steps : the episode length ``H``.
    num_envs : ``B``, the copies stepped side by side.
    seed : the NumPy Generator's seed (``set_seed`` reseeds it).
    state : whether to expose the model's state (for MAPPO's critic and QMIX's mixer).
    """

    def __init__(self, model: DecPOMDP, *, max_steps: int, num_envs: int = 1,
                 seed: int | None = None, state: bool = True) -> None:
        super().__init__(device="cpu", batch_size=torch.Size([int(num_envs)]))
        self.model = model
        self.max_steps = int(max_steps)
        self.features = features_of(model, self.max_steps)
        self.has_state = bool(state)
        self._T, self._O = np.asarray(model.T), np.asarray(model.O)
        self._reward = simulate.realized_reward_table(model)
        self._z_table = component_table(model.n_observations)
        B, n = int(num_envs), model.n_agents
        self._s = np.zeros(B, dtype=np.int64)
        self._t = np.zeros(B, dtype=np.int64)
        self._last_obs = -np.ones((B, n), dtype=np.int64)
        self._last_action = -np.ones((B, n), dtype=np.int64)
        self._rng = resolve_rng(seed)
        self._make_specs()

    # -- specs -------------------------------------------------------------
    def _make_specs(self) -> None:
        B, n, f = self.batch_size[0], self.model.n_agents, self.features
        agents = {"observation": Bounded(0.0, 1.0, shape=(B, n, f.dim), dtype=torch.float32)}
        observation = {GROUP: Composite(agents, shape=(B, n))}
        if self.has_state:
            observation["state"] = Bounded(0.0, 1.0, shape=(B, self.model.n_states + 1),
                                           dtype=torch.float32)
        self.observation_spec = Composite(observation, shape=(B,))
        self.action_spec = Composite(
            {GROUP: Composite({"action": Categorical(f.n_actions, shape=(B, n),
                                                     dtype=torch.int64)}, shape=(B, n))},
            shape=(B,))
        self.reward_spec = Composite(
            {GROUP: Composite({"reward": Unbounded(shape=(B, n, 1))}, shape=(B, n))},
            shape=(B,))
        self.done_spec = Composite(
            {key: Categorical(2, shape=(B, 1), dtype=torch.bool)
             for key in ("done", "terminated", "truncated")}, shape=(B,))

    @property
    def group_map(self) -> dict[str, list[str]]:
        """The one group of every agent (``agent_0 .. agent_{n-1}``)."""
        return {GROUP: [f"agent_{k}" for k in range(self.model.n_agents)]}

    # -- dynamics ----------------------------------------------------------
    def _observation(self, out: dict) -> dict:
        x = self.features.encode_batch(self._t, self._last_obs, self._last_action)
        out[GROUP] = TensorDict({"observation": torch.from_numpy(x)},
                                batch_size=(len(self._s), self.model.n_agents))
        if self.has_state:
            state = np.zeros((len(self._s), self.model.n_states + 1), dtype=np.float32)
            state[np.arange(len(self._s)), self._s] = 1.0
            state[:, -1] = self._t / self.max_steps
            out["state"] = torch.from_numpy(state)
        return out

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        B = self.batch_size[0]
        mask = np.ones(B, dtype=bool)
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(B).cpu().numpy().astype(bool)
        rows = np.flatnonzero(mask)
        u = self._rng.random(len(rows))
        self._s[rows] = simulate.sample_rows(np.broadcast_to(self.model.b0, (len(rows),
                                                                              self.model.n_states)),
                                             u)
        self._t[rows] = 0
        self._last_obs[rows] = -1
        self._last_action[rows] = -1
        flags = torch.zeros((B, 1), dtype=torch.bool)
        out = self._observation({"done": flags, "terminated": flags.clone(),
                                 "truncated": flags.clone()})
        return TensorDict(out, batch_size=self.batch_size)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = tensordict.get((GROUP, "action")).cpu().numpy().astype(np.int64)
        if actions.ndim == 3:  # one-hot actions
            actions = actions.argmax(-1)
        a = joint_indices(actions, self.model.n_actions)
        u = self._rng.random((len(a), 2))
        y, z, r = simulate.step_rows(self._T, self._O, self._reward, self._s, a, u[:, 0], u[:, 1])
        self._s = y
        self._t = self._t + 1
        self._last_obs = self._z_table[z].astype(np.int64)
        self._last_action = actions
        B, n = self.batch_size[0], self.model.n_agents
        truncated = torch.from_numpy(self._t >= self.max_steps).reshape(B, 1)
        reward = torch.from_numpy(np.repeat(r.astype(np.float32)[:, None, None], n, axis=1))
        out = self._observation({"done": truncated.clone(),
                                 "terminated": torch.zeros((B, 1), dtype=torch.bool),
                                 "truncated": truncated})
        out[GROUP].set("reward", reward)
        return TensorDict(out, batch_size=self.batch_size)

    def _set_seed(self, seed: int | None) -> None:
        self._rng = resolve_rng(None if seed is None else int(seed))
