"""Configuration of the learner (SPEC 4-5): every option, with one line of doc per field."""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from typing import Literal

from decpomdp.errors import ConfigError

__all__ = ["LearnerConfig", "SWEEP_NOTE"]

#: Where the step-size defaults come from (``experiments/step_size_sweep.py``, docs/learner.md).
SWEEP_NOTE = (
    "chosen by experiments/step_size_sweep.py (seed 1000, 100 trials x 10^4 steps per cell, "
    "paper-grid and dectiger at discount 0.95; docs/learner.md)"
)


@dataclass(frozen=True)
class LearnerConfig:
    """Options of the natural actor-critic of Melo (ECAI 2008), as fixed by SPEC 4-5.

    Stored as given; :meth:`validate` (run on construction) raises
    :class:`~decpomdp.errors.ConfigError` naming the offending field.
    """

    beta: float = field(
        default=0.05,
        metadata={"doc": "critic step size beta for v and w (SPEC 4.5); " + SWEEP_NOTE},
    )
    alpha_win: float = field(
        default=0.001,
        metadata={"doc": "actor step size when winning (SPEC 4.6); " + SWEEP_NOTE},
    )
    alpha_lose: float = field(
        default=0.002,
        metadata={"doc": "actor step size when losing, > alpha_win (SPEC 4.6); " + SWEEP_NOTE},
    )
    tau: float = field(
        default=1.0, metadata={"doc": "temperature of the optimistic initialisation theta = Q*/tau"}
    )
    init: Literal["optimistic", "zero"] = field(
        default="optimistic",
        metadata={"doc": "initial theta: Q*/tau (paper 3.2) or 0 (uniform random policy)"},
    )
    actor: Literal["natural", "vanilla"] = field(
        default="natural",
        metadata={"doc": "actor step: theta += alpha*w (natural) or theta += alpha*delta*phi"},
    )
    step_rule: Literal["wolf", "win", "lose"] = field(
        default="wolf",
        metadata={"doc": "WoLF step size (paper 3.3), or always alpha_win, or always alpha_lose"},
    )
    schedule: Literal["constant", "decaying"] = field(
        default="constant",
        metadata={
            "doc": "constant step sizes, or all of beta, alpha_* scaled by "
            "1/(1 + t/schedule_scale)^schedule_power at step t"
        },
    )
    schedule_scale: float = field(
        default=1000.0, metadata={"doc": "steps over which a decaying schedule halves (power 1)"}
    )
    schedule_power: float = field(
        default=0.75, metadata={"doc": "exponent of the decaying schedule, in (0, 1]"}
    )
    value_features: Literal["belief", "belief+const"] = field(
        default="belief",
        metadata={"doc": "critic features xi(b): the belief, or the belief and a constant 1"},
    )
    tracking: Literal["auto", "joint", "independent"] = field(
        default="auto",
        metadata={
            "doc": "belief tracking (SPEC 5): auto = independent for TI models, joint otherwise"
        },
    )
    action_estimate: Literal["optimistic", "paper-literal", "uniform"] = field(
        default="optimistic",
        metadata={"doc": "estimate of the other agents' actions in the belief update (SPEC 5)"},
    )
    reward_beliefs: bool = field(
        default=False,
        metadata={"doc": "condition the belief on the observed shared reward too (SPEC 5)"},
    )
    discount: float | None = field(
        default=None, metadata={"doc": "discount gamma in [0, 1) (default: the model's)"}
    )

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first invalid field."""
        for name in ("beta", "alpha_win", "alpha_lose", "tau", "schedule_scale"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")
        if not self.alpha_lose > self.alpha_win:
            raise ConfigError(
                f"alpha_lose ({self.alpha_lose}) must be greater than alpha_win "
                f"({self.alpha_win}) (WoLF: learn fast when losing)"
            )
        if not 0.0 < self.schedule_power <= 1.0:
            raise ConfigError(f"schedule_power must lie in (0, 1], got {self.schedule_power!r}")
        hints = typing.get_type_hints(type(self))
        for f in dataclasses.fields(self):
            if typing.get_origin(hints[f.name]) is Literal:
                allowed = typing.get_args(hints[f.name])
                if getattr(self, f.name) not in allowed:
                    raise ConfigError(
                        f"{f.name} must be one of {', '.join(allowed)}; "
                        f"got {getattr(self, f.name)!r}"
                    )
        if not isinstance(self.reward_beliefs, bool):
            raise ConfigError(f"reward_beliefs must be True or False, got {self.reward_beliefs!r}")
        if self.discount is not None and not 0.0 <= float(self.discount) < 1.0:
            raise ConfigError(f"discount must lie in [0, 1), got {self.discount!r}")

    def replace(self, **changes) -> LearnerConfig:
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The fields as a plain dict (JSON-ready)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> LearnerConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise :class:`ConfigError`."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ConfigError(f"unknown LearnerConfig fields: {', '.join(unknown)}")
        return cls(**values)

