"""Brute force over deterministic joint policies: the test oracle for tiny cases.

Agent ``k`` has ``|A^k| ** sum_{t<H} |Z^k|^t`` policy trees. ``exhaustive=True``
evaluates every joint policy exactly; the default enumerates the trees of all
agents but the last and lets the last agent respond optimally
(:func:`best_response`), which visits the same maximum with far fewer
evaluations (``max_{pi^1..pi^n} V = max_{pi^1..pi^{n-1}} max_{pi^n} V``).
"""

from __future__ import annotations

import itertools
import time

import numpy as np

from decpomdp.budget import Budget, BudgetExceeded
from decpomdp.models import DecPOMDP
from decpomdp.planning._blas import blas_single_threaded
from decpomdp.planning._budgeting import guarded, resolve_budget
from decpomdp.planning.best_response import best_response
from decpomdp.planning.evaluate import evaluate_policy
from decpomdp.planning.policy_tree import JointPolicy, history_offsets
from decpomdp.planning.result import PlanResult

__all__ = ["brute_force", "count_policies"]


def count_policies(model: DecPOMDP, horizon: int) -> list[int]:
    """Number of policy trees of each agent for ``horizon``."""
    return [
        int(a) ** int(history_offsets(z, horizon)[-1])
        for a, z in zip(model.n_actions, model.n_observations)
    ]


@blas_single_threaded
def brute_force(
    model: DecPOMDP,
    horizon: int,
    discount: float | None = None,
    *,
    exhaustive: bool = False,
    max_evaluations: int = 2_000_000,
    time_limit: float | None = None,
    memory_limit: int | None = None,
    budget: Budget | None = None,
) -> PlanResult:
    """The optimal deterministic joint policy by enumeration.

    Parameters
    ----------
    model : flat Dec-POMDP.
    horizon : ``H >= 1``.
    discount : ``gamma`` (default: the model's).
    exhaustive : evaluate every joint policy instead of best-responding the last agent.
    max_evaluations : refuse (``ValueError``) when the enumeration is larger than this.
    time_limit : seconds; memory_limit : bytes (default: half of the machine's); or
        ``budget``. When one runs out, the best policy enumerated so far is returned
        with ``optimal=False``, ``upper_bound`` nan and ``budget`` naming the limit.
    """
    model = model.flatten()
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}")
    gamma = model.discount if discount is None else float(discount)
    budget = resolve_budget(budget, time_limit, memory_limit)
    counts = count_policies(model, horizon)
    enumerated = counts if exhaustive else counts[:-1]
    total = int(np.prod(np.asarray(enumerated, dtype=float)))
    if total > max_evaluations:
        raise ValueError(
            f"brute force would enumerate {total:.3g} policies (over max_evaluations="
            f"{max_evaluations}); use --method exact"
        )
    start = time.perf_counter()
    lengths = [int(history_offsets(z, horizon)[-1]) for z in model.n_observations]
    n = model.n_agents
    best_value: float = -np.inf
    best_policy: JointPolicy | None = None
    ended: str | None = None
    done = 0
    try:
        with guarded("enumerating policies"):
            # every agent's trees as tuples (~8 bytes per entry plus a tuple header each)
            listed = counts if exhaustive else counts[:-1]
            budget.reserve(
                sum(c * (length * 8 + 64) for c, length in zip(listed, lengths)),
                "the policy trees to enumerate",
            )
            per_agent = [
                list(itertools.product(range(a), repeat=length))
                for a, length in zip(model.n_actions[:n - 1], lengths[:n - 1])
            ]
            last_options = (
                list(itertools.product(range(model.n_actions[-1]), repeat=lengths[-1]))
                if exhaustive
                else [tuple([0] * lengths[-1])]
            )
            for combo in itertools.product(*per_agent):
                for last in last_options:
                    budget.check_time("enumerating policies")
                    policy = JointPolicy(
                        tuple(np.asarray(c, np.int64) for c in (*combo, last)),
                        model.n_actions,
                        model.n_observations,
                        horizon,
                    )
                    if exhaustive:
                        value = evaluate_policy(model, policy, gamma, budget=budget)
                    else:
                        policy, value = best_response(model, policy, n - 1, gamma, budget=budget)
                    done += 1
                    if value > best_value + 1e-12:
                        best_value, best_policy = value, policy
    except BudgetExceeded as error:
        ended = error.budget
    if best_policy is None:
        best_policy = JointPolicy.constant(model, horizon, (0,) * n)
        best_value = evaluate_policy(model, best_policy, gamma)
    optimal = ended is None
    return PlanResult(
        policy=best_policy,
        value=float(best_value),
        upper_bound=float(best_value) if optimal else float("nan"),
        horizon=horizon,
        discount=gamma,
        method="bruteforce",
        optimal=optimal,
        seconds=time.perf_counter() - start,
        stats={"evaluations": total, "evaluated": done, "budget": ended},
        budget=ended,
    )
