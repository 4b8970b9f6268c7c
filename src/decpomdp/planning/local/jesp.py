"""JESP: joint equilibrium-based search for policies, with random restarts.

Nair, Tambe, Yokoo, Pynadath and Marsella, "Taming decentralized POMDPs: towards
efficient policy computation for multiagent settings", IJCAI 2003, section 4
(DP-JESP). From a random joint policy, each agent in turn replaces its policy
tree by an exact best response to the others' (:func:`best_response`, the
dynamic program over its own action-observation histories) until no agent can
improve: a Nash equilibrium of the joint policy, a local optimum. Random restarts
(seeded) keep the best equilibrium found. Every value reported is the exact
value of a real joint policy, so it never exceeds the optimum.

The work unit is one best response: a work limit stops the search after the same
response on every machine (SPEC 10).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from decpomdp._rng import RngLike, resolve_rng
from decpomdp.budget import Budget, array_bytes
from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP
from decpomdp.planning._budgeting import Meter
from decpomdp.planning.harness import Outcome, Run, planner
from decpomdp.planning.policies.best_response import best_response
from decpomdp.planning.policies.evaluate import evaluate_policy
from decpomdp.planning.policies.trees import JointPolicy, history_offsets

__all__ = ["jesp", "random_policy"]

#: Seconds between two progress reports (reading the clock is all a skipped one costs).
_REPORT_EVERY = 0.5


def random_policy(model: DecPOMDP, horizon: int, rng: RngLike = None) -> JointPolicy:
    """A joint policy with every action drawn uniformly at random."""
    gen = resolve_rng(rng)
    tables = tuple(
        gen.integers(0, a, size=int(history_offsets(z, horizon)[-1]))
        for a, z in zip(model.n_actions, model.n_observations)
    )
    return JointPolicy(tables, model.n_actions, model.n_observations, horizon)


def _count(name: str, value: Any) -> int:
    """``value`` as an int >= 1, or a :class:`ConfigError` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ConfigError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


@dataclass
class _Run:
    """What JESP has found so far: the best policy and each finished restart's outcome."""

    best_value: float = -np.inf
    best_policy: JointPolicy | None = None
    values: list[float] = field(default_factory=list)
    rounds: list[int] = field(default_factory=list)

    def offer(self, policy: JointPolicy, value: float) -> None:
        """Keep ``policy`` when it beats the best so far."""
        if value > self.best_value:
            self.best_value, self.best_policy = value, policy


@planner("jesp", "best responses")
def jesp(run: Run, *, restarts: int = 10, max_rounds: int = 100) -> Outcome:
    """Best Nash-equilibrium joint policy over ``restarts`` random starts (DP-JESP).

    The vocabulary's arguments are the harness's (:func:`~decpomdp.planning.harness.planner`):
    ``discount`` in ``[0, 1]`` (default: the model's); ``seed`` draws the initial policies
    (a Generator is advanced); work is counted in best responses, and when a budget runs
    out the best policy so far (a finished restart's, or the current restart's latest
    improvement) is returned with ``budget`` naming it; ``progress`` is called once with
    the size of the policy tables, then at the start of a restart at most every 0.5 s
    with ``{"restart", "restarts", "best", "work"}``.

    Parameters
    ----------
    restarts : int
        Number of random initial joint policies (at least 1).
    max_rounds : int
        Cap on rounds of best responses per restart (each round lets every agent
        respond once); convergence usually takes a few.

    Returns
    -------
    PlanResult
        ``method="jesp"``, ``upper`` nan, ``optimal`` False; ``stats`` the restarts
        finished, each one's value and rounds; ``settings`` ``{"restarts", "seed"}`` (the
        restarts finished; the seed by :func:`~decpomdp.planning.result.seed_record`).

    Raises
    ------
    ConfigError
        A bad horizon, discount, seed, restarts, max_rounds or budget.
    """
    flat, H, gamma = run.model, run.horizon, run.discount
    assert H is not None
    n_restarts, max_rounds = _count("restarts", restarts), _count("max_rounds", max_rounds)
    found = _Run()
    with run.stoppable("running JESP"):
        _search(flat, H, gamma, run.rng, n_restarts, max_rounds, run.budget, run.progress, found)
    if found.best_policy is None:
        # the budget ran out before the first random policy was evaluated
        found.best_policy = JointPolicy.constant(flat, H, (0,) * flat.n_agents)
    value = float(evaluate_policy(flat, found.best_policy, gamma))
    stats: dict[str, Any] = {
        "restarts": len(found.values),
        "restart_values": found.values,
        "rounds": found.rounds,
        "budget": run.ended,
    }
    if run.ended is not None:
        stats["budget_message"] = run.message
    return Outcome(found.best_policy, value, stats=stats,
                   settings={"restarts": len(found.values)})


def _search(
    model: DecPOMDP,
    horizon: int,
    gamma: float,
    gen: np.random.Generator,
    restarts: int,
    max_rounds: int,
    budget: Budget,
    progress: Callable[[dict[str, Any]], None] | None,
    run: _Run,
) -> None:
    """Every restart in turn, into ``run`` (a budget raises out of it, ``run`` kept)."""
    # the action tables of one joint policy, several held at once
    tables = sum(int(history_offsets(z, horizon)[-1]) for z in model.n_observations)
    nbytes = 8 * array_bytes(tables, np.int64)
    if progress is not None:
        progress({"building": "JESP's policy tables", "entries": tables, "bytes": nbytes})
    budget.reserve(nbytes, "JESP's policy tables")
    responses = Meter(budget, work=1)  # one unit per best response, spent before it
    last_report = time.perf_counter()
    for i in range(restarts):
        if budget.out_of_work():
            budget.spend(1, "starting a JESP restart")  # raises: work is checked before time
        budget.check_time("starting a JESP restart")
        if progress is not None and time.perf_counter() - last_report > _REPORT_EVERY:
            last_report = time.perf_counter()
            progress({"restart": i + 1, "restarts": restarts, "best": run.best_value,
                      "work": budget.work})
        policy = random_policy(model, horizon, gen)
        value = evaluate_policy(model, policy, gamma, budget=budget)
        if run.best_policy is None:
            run.best_value, run.best_policy = value, policy
        policy, value, rounds = _climb(model, policy, value, gamma, max_rounds, responses, run)
        run.values.append(float(value))
        run.rounds.append(rounds)
        run.offer(policy, value)


def _climb(
    model: DecPOMDP,
    policy: JointPolicy,
    value: float,
    gamma: float,
    max_rounds: int,
    responses: Meter,
    run: _Run,
) -> tuple[JointPolicy, float, int]:
    """Best responses from ``policy`` until no agent improves (or ``max_rounds`` rounds):
    the equilibrium, its value and the rounds used. Each improvement is offered to
    ``run`` at once, so that a budget that stops the climb keeps it."""
    rounds = 0
    for rounds in range(1, max_rounds + 1):  # noqa: B007 (kept: rounds used)
        improved = False
        for agent in range(model.n_agents):
            responses.tick("computing a best response")
            candidate, v = best_response(model, policy, agent, gamma, budget=responses.budget)
            if v > value + 1e-10 * max(1.0, abs(value)):
                policy, value, improved = candidate, v, True
                run.offer(policy, value)
        if not improved:
            break
    return policy, value, rounds
