"""JESP: joint equilibrium-based search for policies, with random restarts.

Nair, Tambe, Yokoo, Pynadath and Marsella, "Taming decentralized POMDPs: towards
efficient policy computation for multiagent settings", IJCAI 2003, section 4
(DP-JESP). From a random joint policy, each agent in turn replaces its policy
tree by an exact best response to the others' (:func:`best_response`, the
dynamic program over its own action-observation histories) until no agent can
improve: a Nash equilibrium of the joint policy, a local optimum. Random restarts
(seeded) keep the best equilibrium found. Every value reported is the exact
value of a real joint policy, so it never exceeds the optimum.
"""

from __future__ import annotations

import time

import numpy as np

from decpomdp._rng import RngLike, resolve_rng
from decpomdp.budget import Budget, BudgetExceeded, array_bytes
from decpomdp.models import DecPOMDP
from decpomdp.planning._blas import blas_single_threaded
from decpomdp.planning._budgeting import guarded, resolve_budget
from decpomdp.planning.best_response import best_response
from decpomdp.planning.evaluate import evaluate_policy
from decpomdp.planning.policy_tree import JointPolicy, history_offsets
from decpomdp.planning.result import PlanResult

__all__ = ["jesp", "random_policy"]


def random_policy(model: DecPOMDP, horizon: int, rng: RngLike = None) -> JointPolicy:
    """A joint policy with every action drawn uniformly at random."""
    gen = resolve_rng(rng)
    tables = tuple(
        gen.integers(0, a, size=int(history_offsets(z, horizon)[-1]))
        for a, z in zip(model.n_actions, model.n_observations)
    )
    return JointPolicy(tables, model.n_actions, model.n_observations, horizon)


@blas_single_threaded
def jesp(
    model: DecPOMDP,
    horizon: int,
    discount: float | None = None,
    *,
    restarts: int = 10,
    rng: RngLike = 0,
    max_rounds: int = 100,
    time_limit: float | None = None,
    memory_limit: int | None = None,
    budget: Budget | None = None,
) -> PlanResult:
    """Best Nash-equilibrium joint policy over ``restarts`` random starts (DP-JESP).

    Parameters
    ----------
    model : flat Dec-POMDP.
    horizon : ``H >= 1``.
    discount : ``gamma`` (default: the model's).
    restarts : number of random initial joint policies (at least 1).
    rng : seed or Generator for the initial policies.
    max_rounds : cap on rounds of best responses per restart (each round lets
        every agent respond once); convergence usually takes a few.
    time_limit : seconds; memory_limit : bytes (default: half of the machine's); or
        ``budget``. Checked inside the best responses; when one runs out, the best
        policy so far (a finished restart's, or the current restart's latest
        improvement) is returned with ``budget`` naming the limit.
    """
    model = model.flatten()
    if int(horizon) < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}")
    if int(restarts) < 1:
        raise ValueError(f"restarts must be >= 1, got {restarts}")
    gamma = model.discount if discount is None else float(discount)
    budget = resolve_budget(budget, time_limit, memory_limit)
    gen = resolve_rng(rng)
    start = time.perf_counter()
    best_value: float = -np.inf
    best_policy: JointPolicy | None = None
    values: list[float] = []
    rounds_used: list[int] = []
    ended: str | None = None
    message = ""
    # the action tables of one joint policy, several held at once
    tables = sum(int(history_offsets(z, horizon)[-1]) for z in model.n_observations)
    try:
        with guarded("running JESP"):
            budget.reserve(8 * array_bytes(tables, np.int64), "JESP's policy tables")
            for _ in range(int(restarts)):
                budget.check_time("starting a JESP restart")
                policy = random_policy(model, horizon, gen)
                value = evaluate_policy(model, policy, gamma, budget=budget)
                if best_policy is None:
                    best_value, best_policy = value, policy
                rounds = 0
                for rounds in range(1, max_rounds + 1):  # noqa: B007 (kept: rounds used)
                    improved = False
                    for agent in range(model.n_agents):
                        candidate, v = best_response(model, policy, agent, gamma, budget=budget)
                        if v > value + 1e-10 * max(1.0, abs(value)):
                            policy, value, improved = candidate, v, True
                            if value > best_value:
                                best_value, best_policy = value, policy
                    if not improved:
                        break
                values.append(float(value))
                rounds_used.append(rounds)
                if value > best_value:
                    best_value, best_policy = value, policy
    except BudgetExceeded as error:
        ended, message = error.budget, error.message
    if best_policy is None:
        # the budget ran out before the first random policy was evaluated
        best_policy = JointPolicy.constant(model, horizon, (0,) * model.n_agents)
    stats: dict = {"restarts": len(values), "restart_values": values, "rounds": rounds_used}
    stats["budget"] = ended
    if ended is not None:
        stats["budget_message"] = message
    return PlanResult(
        policy=best_policy,
        value=float(evaluate_policy(model, best_policy, gamma)),
        upper_bound=float("nan"),
        horizon=int(horizon),
        discount=gamma,
        method="jesp",
        optimal=False,
        seconds=time.perf_counter() - start,
        stats=stats,
        budget=ended,
    )
