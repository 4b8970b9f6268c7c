"""Brute force over deterministic joint policies: the test oracle for tiny cases.

Agent ``k`` has ``|A^k| ** sum_{t<H} |Z^k|^t`` policy trees. ``exhaustive=True``
evaluates every joint policy exactly; the default enumerates the trees of all
agents but the last and lets the last agent respond optimally
(:func:`best_response`), which visits the same maximum with far fewer
evaluations (``max_{pi^1..pi^n} V = max_{pi^1..pi^{n-1}} max_{pi^n} V``).

The work unit is one evaluation (a joint policy evaluated, or the others' trees
answered by the last agent's best response); :data:`DEFAULT_WORK_LIMIT` is the default
work limit, so an enumeration too large for it stops there, deterministically, with the
best policy of the part enumerated and ``budget="work"``.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from decpomdp.budget import Budget, BudgetExceeded, array_bytes
from decpomdp.models import DecPOMDP
from decpomdp.planning._budgeting import Meter, guarded
from decpomdp.planning.harness import Outcome, Run, planner
from decpomdp.planning.policies.best_response import best_response
from decpomdp.planning.policies.evaluate import evaluate_policy
from decpomdp.planning.policies.trees import JointPolicy, history_offsets

__all__ = ["brute_force", "count_policies", "DEFAULT_WORK_LIMIT"]

#: Seconds between two progress reports (reading the clock is all a skipped one costs).
_REPORT_EVERY = 0.5


def count_policies(model: DecPOMDP, horizon: int) -> list[int]:
    """Number of policy trees of each agent for ``horizon`` (Python ints: exact)."""
    return [
        int(a) ** int(history_offsets(z, horizon)[-1])
        for a, z in zip(model.n_actions, model.n_observations)
    ]


def _trees(n_actions: tuple[int, ...], lengths: list[int]) -> Iterator[tuple[tuple[int, ...], ...]]:
    """Every combination of the agents' action tables, the first agent slowest.

    The order of ``itertools.product`` over the lists of each agent's tables, without
    the lists: an enumeration that its work limit ends early never builds them.
    """
    if not n_actions:
        yield ()
        return
    for head in itertools.product(range(n_actions[0]), repeat=lengths[0]):
        for rest in _trees(n_actions[1:], lengths[1:]):
            yield (head, *rest)


#: The work limit of :func:`brute_force` when the caller gives none: evaluations.
DEFAULT_WORK_LIMIT = 2_000_000


@planner("bruteforce", "evaluations", default_work=DEFAULT_WORK_LIMIT)
def brute_force(run: Run, *, exhaustive: bool = False) -> Outcome:
    """The optimal deterministic joint policy by enumeration.

    The vocabulary's arguments are the harness's (:func:`~decpomdp.planning.harness.planner`):
    ``discount`` in ``[0, 1]`` (default: the model's); ``seed`` is recorded and unused
    (the enumeration is deterministic); work is counted in evaluations, ``work_limit``
    defaulting to :data:`DEFAULT_WORK_LIMIT`; when a budget runs out, the best policy
    enumerated so far is returned with ``optimal=False``, ``upper`` nan and ``budget``
    naming the limit; ``progress`` is called at most every 0.5 s with ``{"done",
    "total", "best"}`` (evaluations done, the enumeration's size, the best value so far).

    Parameters
    ----------
    exhaustive : bool
        Evaluate every joint policy instead of best-responding the last agent.

    Returns
    -------
    PlanResult
        ``method="bruteforce"``; ``stats`` ``{"evaluations"`` (the enumeration's size),
        ``"evaluated"``, ``"budget"}``; ``work`` in ``"evaluations"``; ``settings``
        ``{"seed"}``.

    Raises
    ------
    ConfigError
        A bad horizon, discount, seed or budget.
    """
    flat, H, gamma = run.model, run.horizon, run.discount
    assert H is not None
    counts = count_policies(flat, H)
    total = math.prod(counts if exhaustive else counts[:-1])
    best_value, best_policy, done, ended = _enumerate(
        flat, H, gamma, bool(exhaustive), run.budget, run.progress, total
    )
    if best_policy is None:
        best_policy = JointPolicy.constant(flat, H, (0,) * flat.n_agents)
        best_value = evaluate_policy(flat, best_policy, gamma)
    optimal = ended is None
    return Outcome(
        best_policy,
        float(best_value),
        float(best_value) if optimal else float("nan"),
        optimal=optimal,
        budget=ended,
        stats={"evaluations": total, "evaluated": done, "budget": ended},
    )


def _enumerate(
    model: DecPOMDP,
    horizon: int,
    gamma: float,
    exhaustive: bool,
    budget: Budget,
    progress: Callable[[dict[str, Any]], None] | None,
    total: int,
) -> tuple[float, JointPolicy | None, int, str | None]:
    """The enumeration: the best value and policy, the evaluations done and the budget
    that stopped it (``None``: none did)."""
    lengths = [int(history_offsets(z, horizon)[-1]) for z in model.n_observations]
    n = model.n_agents
    free = n if exhaustive else n - 1  # the agents whose trees are enumerated
    # the last agent's table when it responds: a placeholder its best response replaces
    fixed = () if exhaustive else (tuple([0] * lengths[-1]),)
    best_value: float = -np.inf
    best_policy: JointPolicy | None = None
    done = 0
    meter = Meter(budget, work=1)  # one unit per evaluation, spent (work first) before it
    last_report = time.perf_counter()
    try:
        with guarded("enumerating policies"):
            # two joint policies' tables are held at once (the best and the current one)
            budget.reserve(2 * array_bytes(sum(lengths), np.int64), "the policy tables")
            for combo in _trees(model.n_actions[:free], lengths[:free]):
                meter.tick("enumerating policies")
                policy = JointPolicy(
                    tuple(np.asarray(c, np.int64) for c in (*combo, *fixed)),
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
                if progress is not None and time.perf_counter() - last_report > _REPORT_EVERY:
                    last_report = time.perf_counter()
                    progress({"done": done, "total": total, "best": best_value})
    except BudgetExceeded as error:
        return best_value, best_policy, done, error.budget
    return best_value, best_policy, done, None
