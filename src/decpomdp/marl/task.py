"""A Dec-POMDP as a BenchMARL task (imports BenchMARL, TorchRL and torch).

:class:`DecPOMDPTask` is BenchMARL's ``TaskClass`` over :class:`~decpomdp.marl.env.
DecPOMDPTorchEnv`: one group ``agents`` of every agent (parameter sharing, the agent id in
each agent's input), discrete actions, episodes of the criterion's horizon, and the model's
state as BenchMARL's ``state`` (read by MAPPO's critic and QMIX's mixer only).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from benchmarl.environments.common import TaskClass
from torchrl.data import Composite
from torchrl.envs import EnvBase

from decpomdp.marl.env import DecPOMDPTorchEnv
from decpomdp.models import DecPOMDP

__all__ = ["DecPOMDPTask"]


class DecPOMDPTask(TaskClass):
    """BenchMARL's task for a flat Dec-POMDP ``model`` at horizon ``max_steps``.

    ``config`` holds what names the task in BenchMARL's records: the model's name and
    content hash and the horizon; the model itself is kept on the instance.
    """

    def __init__(self, model: DecPOMDP, max_steps: int) -> None:
        super().__init__(name=model.name, config={
            "model": model.name, "content_hash": model.content_hash(), "max_steps": max_steps})
        self.model = model
        self._max_steps = int(max_steps)

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None,
                    device: Any) -> Callable[[], EnvBase]:
        """A batched environment of ``num_envs`` copies, seeded with ``seed``."""
        model, horizon = self.model, self._max_steps
        return lambda: DecPOMDPTorchEnv(model, max_steps=horizon, num_envs=num_envs, seed=seed)

    def supports_continuous_actions(self) -> bool:
        """No: a Dec-POMDP's actions are discrete."""
        return False

    def supports_discrete_actions(self) -> bool:
        """Yes."""
        return True

    def max_steps(self, env: EnvBase) -> int:
        """The criterion's horizon."""
        return self._max_steps

    def has_render(self, env: EnvBase) -> bool:
        """No rendering (BenchMARL would record videos)."""
        return False

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        """One group of every agent."""
        return env.group_map

    def observation_spec(self, env: EnvBase) -> Composite:
        """Each agent's input (its own history's last step), under ``agents``."""
        spec = env.full_observation_spec_unbatched.clone()
        if "state" in spec.keys():
            del spec["state"]
        return spec

    def info_spec(self, env: EnvBase) -> Composite | None:
        """None: the environment has no info entries."""
        return None

    def state_spec(self, env: EnvBase) -> Composite | None:
        """The model's state (centralized training only)."""
        spec = env.full_observation_spec_unbatched
        if "state" in spec.keys():
            return Composite({"state": spec["state"].clone()})
        return None

    def action_spec(self, env: EnvBase) -> Composite:
        """Each agent's discrete action, under ``agents``."""
        return env.full_action_spec_unbatched

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        """None: every action is available in every state."""
        return None

    @staticmethod
    def env_name() -> str:
        """BenchMARL's environment name for these tasks."""
        return "decpomdp"

    def __repr__(self) -> str:
        return f"DecPOMDPTask({self.model.name!r}, max_steps={self._max_steps})"


