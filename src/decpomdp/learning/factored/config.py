"""Options of the factored learner (SPEC 9): :class:`FactoredConfig`."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Literal

from decpomdp.errors import ConfigError
from decpomdp.learning.config import SWEEP_NOTE, check_choices, check_selection, selection_field

__all__ = ["FactoredConfig"]


@dataclass(frozen=True)
class FactoredConfig:
    """Options of the factored learner (SPEC 9); step sizes as :class:`LearnerConfig`'s."""

    beta: float = field(default=0.05, metadata={"doc": "critic step size beta; " + SWEEP_NOTE})
    alpha_win: float = field(default=0.001, metadata={"doc": "actor step when winning"})
    alpha_lose: float = field(default=0.002, metadata={"doc": "actor step when losing"})
    tau: float = field(default=1.0, metadata={"doc": "temperature: theta_k = Q*_k / tau"})
    init: Literal["optimistic", "zero"] = field(
        default="optimistic",
        metadata={"doc": "initial theta: single-agent Q*/tau and interaction rewards, or 0"},
    )
    interactions: bool = field(
        default=True,
        metadata={"doc": "pairwise terms theta_kj (False: independent learners)"},
    )
    pair_init: Literal["reward", "zero"] = field(
        default="reward",
        metadata={"doc": "initial theta_kj: expected interaction reward / tau, or 0"},
    )
    action_estimate: Literal["optimistic", "uniform"] = field(
        default="optimistic",
        metadata={"doc": "others' actions in tracking: their single-agent greedy, or uniform"},
    )
    step_rule: Literal["wolf", "win", "lose"] = field(
        default="wolf", metadata={"doc": "WoLF step size, or always alpha_win / alpha_lose"}
    )
    reward_signal: Literal["shared", "own", "difference"] = field(
        default="shared",
        metadata={"doc": "reward in each agent's TD error: the shared team reward (the paper), "
                  "its own share r_k + 1/2 Σ_j r_kj, or its difference reward "
                  "r - r_{-k} = r_k + Σ_j r_kj (beyond the paper)"},
    )
    candidates: int = selection_field("candidates")
    selection_runs: int = selection_field("selection_runs")
    selection_steps: int = selection_field("selection_steps")
    discount: float | None = field(
        default=None, metadata={"doc": "discount gamma in [0, 1) (default: the model's)"}
    )

    def __post_init__(self) -> None:
        for name in ("beta", "alpha_win", "alpha_lose", "tau"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                math.isfinite(value) and value > 0
            ):
                raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")
        if not self.alpha_lose > self.alpha_win:
            raise ConfigError(
                f"alpha_lose ({self.alpha_lose}) must be greater than alpha_win ({self.alpha_win})"
            )
        check_choices(self)
        if not isinstance(self.interactions, bool):
            raise ConfigError(f"interactions must be True or False, got {self.interactions!r}")
        if self.discount is not None and not 0.0 <= float(self.discount) < 1.0:
            raise ConfigError(f"discount must lie in [0, 1), got {self.discount!r}")
        check_selection(self)

    def replace(self, **changes) -> FactoredConfig:
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The fields as a plain dict (JSON-ready)."""
        return dataclasses.asdict(self)
