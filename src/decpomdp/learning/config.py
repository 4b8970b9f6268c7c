"""Configuration of the learner (SPEC 4-5): every option, with one line of doc per field."""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

from decpomdp.errors import ConfigError

__all__ = [
    "LearnerConfig",
    "Preset",
    "PRESETS",
    "get_preset",
    "MAX_PRESET_STEPS",
    "ADDED_FIELDS",
    "SWEEP_NOTE",
    "check_choices",
    "selection_field",
    "check_selection",
]

#: Where the step-size defaults come from (``experiments/step_size_sweep.py``, docs/learner.md).
SWEEP_NOTE = (
    "chosen by experiments/step_size_sweep.py (seed 1000, 100 trials x 10^4 steps per cell, "
    "paper-grid and dectiger at discount 0.95; docs/learner.md)"
)


#: The selection fields both learners have: default and doc (issue 23).
_SELECTION_FIELDS = {
    "candidates": (1, "K >= 1 learners per trial, the best by selection runs kept; every step "
                      "counted (beyond the paper; 1 = off)"),
    "selection_runs": (20, "M >= 1 test runs per candidate that choose among them "
                           "(candidates > 1)"),
    "selection_steps": (50, "steps of each selection test run (candidates > 1)"),
}


def selection_field(name: str, doc: str | None = None) -> Any:
    """The dataclass field ``name`` of the selection options (``candidates``,
    ``selection_runs``, ``selection_steps``), with its default and doc (or ``doc``)."""
    default, text = _SELECTION_FIELDS[name]
    return field(default=default, metadata={"doc": text if doc is None else doc})


def check_selection(config: Any) -> None:
    """Raise :class:`ConfigError` unless the selection options are integers >= 1."""
    for name in _SELECTION_FIELDS:
        value = getattr(config, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigError(f"{name} must be an integer >= 1, got {value!r}")


def check_choices(config: Any) -> None:
    """Raise :class:`ConfigError` for a field of the dataclass ``config`` whose type is a
    ``Literal`` and whose value is none of its choices (the message lists them)."""
    hints = typing.get_type_hints(type(config))
    for f in dataclasses.fields(config):
        if typing.get_origin(hints[f.name]) is Literal:
            allowed = typing.get_args(hints[f.name])
            if getattr(config, f.name) not in allowed:
                raise ConfigError(
                    f"{f.name} must be one of {', '.join(allowed)}; "
                    f"got {getattr(config, f.name)!r}"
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
    init: Literal["optimistic", "zero", "pomdp"] = field(
        default="optimistic",
        metadata={"doc": "initial theta: Q*/tau (paper 3.2), 0 (uniform random policy), or "
                  "Q_fit/tau (beyond the paper), the least-squares fit b @ Q_fit ~ the "
                  "centralized POMDP's one-step look-ahead on its lower bound, over fixed "
                  "sampled beliefs (learning.init_pomdp; Q* of the action estimate stays the "
                  "MMDP's; not an option of the factored learner)"},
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
    value_features: Literal["belief", "belief+const", "quadratic", "hat"] = field(
        default="belief",
        metadata={
            "doc": "critic features xi(b) (paper 3.4, SPEC 8): the belief b (SPEC), b and a "
            "constant 1, b and products of belief entries (quadratic), or b and hat functions "
            "of each marginal entry on hat_knots knots (hat); docs/learner.md"
        },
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
    hat_knots: int = field(
        default=5,
        metadata={"doc": "G >= 2 knots 0, 1/(G-1), .., 1 of the hat features "
                  "(value_features = hat)"},
    )
    entropy_bonus: float = field(
        default=0.0,
        metadata={"doc": "eta >= 0, beyond the paper: the TD error sees r_t + eta H(pi_k(b_t)), "
                  "the entropy of the agent's own policy (an entropy-regularised return; "
                  "0 = off, SPEC)"},
    )
    candidates: int = selection_field(
        "candidates",
        "K >= 1, beyond the paper: each trial runs K learners and keeps the one whose mean "
        "score over selection_runs held-out test runs is highest, every step counted in the "
        "trial's budget (decpomdp.learning.selection; 1 = off)",
    )
    selection_runs: int = selection_field("selection_runs")
    selection_steps: int = selection_field("selection_steps")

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
        check_choices(self)
        if not isinstance(self.reward_beliefs, bool):
            raise ConfigError(f"reward_beliefs must be True or False, got {self.reward_beliefs!r}")
        if self.discount is not None and not 0.0 <= float(self.discount) < 1.0:
            raise ConfigError(f"discount must lie in [0, 1), got {self.discount!r}")
        eta = self.entropy_bonus
        if isinstance(eta, bool) or not isinstance(eta, (int, float)) or not (
                math.isfinite(eta) and eta >= 0):
            raise ConfigError(f"entropy_bonus must be a finite number >= 0, got {eta!r}")
        check_selection(self)
        if (isinstance(self.hat_knots, bool) or not isinstance(self.hat_knots, int)
                or self.hat_knots < 2):
            raise ConfigError(f"hat_knots must be an integer >= 2, got {self.hat_knots!r}")

    @classmethod
    def preset(cls, name: str) -> LearnerConfig:
        """The config of the preset ``name`` (:data:`PRESETS`); ``"paper"`` is ``LearnerConfig()``.

        A preset may also fix the number of learning steps: :func:`get_preset` gives it.
        """
        return get_preset(name).config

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



#: Fields added after the sweep format fixed cell identities (docs/sweeps.md), with their
#: defaults. A cell identity that leaves these out at these values keeps the seeds that
#: earlier sweep files (sweeps/step_sizes.toml) had; ``decpomdp.sweeps.cells`` may use it.
ADDED_FIELDS: dict[str, Any] = {"hat_knots": 5, "entropy_bonus": 0.0, "candidates": 1,
                                "selection_runs": 20, "selection_steps": 50}

#: The most learning steps a preset may set (issue 10: "at most 10^5").
MAX_PRESET_STEPS = 100_000


@dataclass(frozen=True)
class Preset:
    """A named setting of the learner: the fields it changes from SPEC's defaults, and its steps.

    Attributes
    ----------
    name : the preset's name (``decpomdp learn --preset NAME``).
    description : one line: where it comes from.
    changes : the :class:`LearnerConfig` fields it sets (the others keep SPEC's defaults).
    steps : the learning steps used when ``--steps`` is not given (``None``: the protocol's
        ``10^4``), at most :data:`MAX_PRESET_STEPS`.
    """

    name: str
    description: str
    changes: Mapping[str, Any] = field(default_factory=dict)
    steps: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "changes", MappingProxyType(dict(self.changes)))
        if self.steps is not None and (
            isinstance(self.steps, bool) or not isinstance(self.steps, int)
            or not 1 <= self.steps <= MAX_PRESET_STEPS
        ):
            raise ConfigError(f"preset {self.name!r}: steps must be an integer in "
                              f"[1, {MAX_PRESET_STEPS}] or None, got {self.steps!r}")
        self.config.validate()  # a preset with a bad field fails when it is defined

    @property
    def config(self) -> LearnerConfig:
        """``LearnerConfig(**changes)``."""
        try:
            return LearnerConfig(**self.changes)
        except TypeError as error:
            raise ConfigError(f"preset {self.name!r}: {error}") from None


#: The registry. ``paper`` is SPEC 4-6 exactly; ``tuned`` is the fidelity study's winner
#: (docs/fidelity.md), chosen by its pre-registered rule on selection seeds 7000 and 7100;
#: ``robust`` the departures study's (docs/departures.md), on selection seed 9100.
PRESETS: dict[str, Preset] = {
    "paper": Preset(
        name="paper",
        description="the paper's algorithm as SPEC 4-6 read it: LearnerConfig()'s defaults, "
        "10^4 steps",
    ),
    "tuned": Preset(
        name="tuned",
        description="the fidelity study's winner (docs/fidelity.md): the best normalised "
        "reading of sweeps/fidelity.toml at discount 0.95 over paper-grid and dectiger (hat "
        "critic features, uniform estimate, reward-conditioned beliefs, tau 3), with the best "
        "Dec-Tiger cell of the follow-up sweeps/fidelity_tuned.toml (entropy bonus 0.5, "
        "10^5 steps); selection seeds 7000 and 7100, never seed 0",
        changes={"value_features": "hat", "action_estimate": "uniform",
                 "reward_beliefs": True, "tau": 3.0, "entropy_bonus": 0.5},
        steps=100_000,
    ),
    "robust": Preset(
        name="robust",
        description="issue 23's winner (docs/departures.md): the best average normalised "
        "score of the pre-registered cells over paper-grid and dectiger, cell tunednrb-4: "
        "tuned's hat critic features, uniform estimate, tau 3 and entropy bonus 0.5 without "
        "its reward-conditioned beliefs, and selection of the best of 4 candidates by 20 "
        "test runs of 50 steps, 10^5 environment steps per trial in all; selection seed "
        "9100, never seed 0",
        changes={"value_features": "hat", "action_estimate": "uniform", "tau": 3.0,
                 "entropy_bonus": 0.5, "candidates": 4, "selection_runs": 20,
                 "selection_steps": 50},
        steps=100_000,
    ),
}


def get_preset(name: str) -> Preset:
    """The preset ``name`` from :data:`PRESETS`; an unknown name lists the known ones."""
    if name not in PRESETS:
        raise ConfigError(f"preset: unknown preset {name!r} (known: {', '.join(PRESETS)})")
    return PRESETS[name]
