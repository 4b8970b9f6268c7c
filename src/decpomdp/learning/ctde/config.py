"""Options of the ``ctde`` learner (docs/ctde.md): :class:`CtdeConfig`."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Literal

from decpomdp.errors import ConfigError

__all__ = ["CtdeConfig", "MAX_CRITIC_ENTRIES", "DEFAULT_STEPS", "PARTNERS", "PLANNER_INITS"]

#: The cap on ``|S| · B_k^K`` that limits each agent's window (docs/ctde.md, "Memory").
MAX_CRITIC_ENTRIES = 2**22
#: Learning steps per trial of the CLI and of a suite row that name none: the second
#: registration's budget (docs/ctde.md), that of the ``tuned`` and ``robust`` presets.
DEFAULT_STEPS = 100_000
#: The models of the other agents' actions the belief memory's own filter may assume.
PARTNERS = ("mirror", "uniform")
#: Where the actors and their memory start: uniform actors on the chosen memory, or a
#: planner's policy (docs/ctde.md, "Starting from a planner").
PLANNER_INITS = ("off", "mbdp", "controllers")


@dataclass(frozen=True)
class CtdeConfig:
    """Options of the window actor-critic with a centralized critic (docs/ctde.md).

    The defaults are the second registration's headline configuration (``K2-b0.03-zero``:
    the counterfactual critic from 0, rewards over the model's range, ``alpha = 1``,
    ``beta = 0.03``, windows of 2); the first registration's is ``CtdeConfig(window=1,
    alpha=0.05, beta=0.05, critic="state", reward_scale="none")``.
    """

    window: int = field(default=2, metadata={"doc": "K: own (action, observation) pairs "
                                             "each agent remembers (capped per agent)"})
    memory: Literal["window", "belief"] = field(
        default="window", metadata={"doc": "window: the last K own (action, observation) pairs; "
                                    "belief: the agent's own belief, discretised to at most "
                                    "--nodes nodes (docs/ctde.md, Memory)"})
    nodes: int = field(default=16, metadata={"doc": "memory=belief: the most nodes per agent "
                                            "(capped like the window)"})
    belief_partner: Literal["mirror", "uniform"] = field(
        default="mirror", metadata={"doc": "memory=belief: the other agents' actions the own "
                                    "filter assumes (mirror: the agent's own action index; "
                                    "uniform)"})
    alpha: float = field(default=1.0, metadata={"doc": "actor step (theta[m] += alpha times "
                                                 "the advantage, or w[m])"})
    beta: float = field(default=0.03, metadata={"doc": "critic step size beta"})
    episode: int = field(default=50, metadata={"doc": "steps of each learning episode from b0 "
                                               "(the test runs' length)"})
    critic: Literal["state", "counterfactual"] = field(
        default="counterfactual",
        metadata={"doc": "state: V(s, m) and the TD error as every agent's advantage; "
                  "counterfactual: Q(s, m, a) and each agent's advantage of each own "
                  "action, the others' held fixed"})
    critic_init: Literal["zero", "mmdp"] = field(
        default="zero", metadata={"doc": "the counterfactual critic's start: 0, or q0 = the "
                                  "MMDP's Q* (at the learner's discount, over the reward "
                                  "scale): optimism from the model, as the paper's actor has"})
    entropy: float = field(
        default=0.0, metadata={"doc": "lambda: the counterfactual actor's step is alpha (A(c) - "
                               "lambda (theta[m, c] - mean_c theta[m])), the natural gradient "
                               "of the advantage plus lambda times the policy's entropy"})
    reward_scale: Literal["none", "range"] = field(
        default="range", metadata={"doc": "the learner's rewards divided by the model's reward "
                                  "range (max - min), or as they are"})
    discount: float | None = field(
        default=None, metadata={"doc": "discount gamma in (0, 1] (default: the model's)"})
    planner_init: Literal["off", "mbdp", "controllers"] = field(
        default="off", metadata={"doc": "off: uniform actors on --memory; mbdp, controllers: "
                                 "each agent's memory is that planner's nodes (MBDP at the "
                                 "episode's horizon, or deterministic controllers) and its "
                                 "actor starts on the planner's actions (docs/ctde.md)"})
    planner_size: int = field(default=5, metadata={"doc": "planner_init: MBDP's max_trees or "
                                                   "the controllers' n_nodes"})
    planner_margin: float = field(default=5.0, metadata={"doc": "planner_init: theta's start "
                                                         "on the planner's action (0 elsewhere)"})

    def __post_init__(self) -> None:
        for name in ("window", "episode", "nodes", "planner_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"{name} must be an integer >= 1, got {value!r}")
        for name in ("alpha", "beta", "entropy", "planner_margin"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and value >= 0):
                raise ConfigError(f"{name} must be a finite number >= 0, got {value!r}")
        for name, allowed in (("critic", ("state", "counterfactual")),
                              ("critic_init", ("zero", "mmdp")),
                              ("memory", ("window", "belief")),
                              ("belief_partner", PARTNERS), ("planner_init", PLANNER_INITS),
                              ("reward_scale", ("none", "range"))):
            if getattr(self, name) not in allowed:
                raise ConfigError(f"{name} must be one of {', '.join(allowed)}, "
                                  f"got {getattr(self, name)!r}")
        if self.critic_init == "mmdp" and self.critic != "counterfactual":
            raise ConfigError("critic_init='mmdp' needs critic='counterfactual' (its q0 is the "
                              "MMDP's Q*[s, a])")
        if self.planner_init != "off" and self.memory != "window":
            raise ConfigError(f"planner_init={self.planner_init!r} makes the planner's nodes the "
                              f"memory: memory={self.memory!r} cannot be used with it")
        if self.entropy and self.critic != "counterfactual":
            raise ConfigError("entropy needs critic='counterfactual'")
        g = self.discount
        if g is not None and (isinstance(g, bool) or not isinstance(g, (int, float))
                              or not 0.0 < g <= 1.0):
            raise ConfigError(f"discount must be in (0, 1], got {g!r}")

    def replace(self, **changes: Any) -> CtdeConfig:
        """A copy with ``changes`` (checked as the constructor checks)."""
        unknown = set(changes) - set(self.to_dict())
        if unknown:
            raise ConfigError(f"unknown ctde option(s) {sorted(unknown)} "
                              f"(known: {', '.join(self.to_dict())})")
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
