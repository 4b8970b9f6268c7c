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

from decpomdp.models import DecPOMDP
from decpomdp.planning._blas import blas_single_threaded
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
) -> PlanResult:
    """The optimal deterministic joint policy by enumeration.

    Parameters
    ----------
    model : flat Dec-POMDP.
    horizon : ``H >= 1``.
    discount : ``gamma`` (default: the model's).
    exhaustive : evaluate every joint policy instead of best-responding the last agent.
    max_evaluations : refuse (``ValueError``) when the enumeration is larger than this.
    """
    model = model.flatten()
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}")
    gamma = model.discount if discount is None else float(discount)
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
    per_agent = [
        list(itertools.product(range(a), repeat=length))
        for a, length in zip(model.n_actions, lengths)
    ]
    n = model.n_agents
    best_value: float = -np.inf
    best_policy: JointPolicy | None = None
    fixed_last = [np.zeros(lengths[-1], np.int64)]
    last_options = per_agent[-1] if exhaustive else fixed_last
    for combo in itertools.product(*per_agent[:-1]):
        for last in last_options:
            policy = JointPolicy(
                tuple(np.asarray(c, np.int64) for c in (*combo, last)),
                model.n_actions,
                model.n_observations,
                horizon,
            )
            if exhaustive:
                value = evaluate_policy(model, policy, gamma)
            else:
                policy, value = best_response(model, policy, n - 1, gamma)
            if value > best_value + 1e-12:
                best_value, best_policy = value, policy
    assert best_policy is not None  # at least one policy was evaluated
    return PlanResult(
        policy=best_policy,
        value=float(best_value),
        upper_bound=float(best_value),
        horizon=horizon,
        discount=gamma,
        method="bruteforce",
        optimal=True,
        seconds=time.perf_counter() - start,
        stats={"evaluations": total},
    )
