"""Brute force over deterministic joint policies: the test oracle for tiny cases.

Agent ``k`` has ``|A^k| ** sum_{t<H} |Z^k|^t`` policy trees. ``exhaustive=True``
evaluates every joint policy exactly; the default enumerates the trees of all
agents but the last and lets the last agent respond optimally
(:func:`best_response`), which visits the same maximum with far fewer
evaluations (``max_{pi^1..pi^n} V = max_{pi^1..pi^{n-1}} max_{pi^n} V``).

The work unit is one evaluation (a joint policy evaluated, or the others' trees
answered by the last agent's best response); ``max_evaluations`` is the default work
limit, so an enumeration too large for it stops there, deterministically, with the
best policy of the part enumerated and ``budget="work"``.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from decpomdp._rng import RngLike
from decpomdp.budget import Budget, BudgetExceeded, array_bytes
from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP
from decpomdp.planning._blas import single_threaded_blas
from decpomdp.planning._budgeting import Meter, guarded, resolve_budget
from decpomdp.planning.policies.best_response import best_response
from decpomdp.planning.policies.evaluate import evaluate_policy
from decpomdp.planning.policies.trees import JointPolicy, history_offsets
from decpomdp.planning.result import PlanResult, check_problem, legacy_positional, resolve_seed

__all__ = ["brute_force", "count_policies"]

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


def brute_force(
    model: DecPOMDP,
    horizon: int,
    *legacy: Any,
    discount: float | None = None,
    seed: RngLike = 0,
    budget: Budget | None = None,
    work_limit: int | None = None,
    time_limit: float | None = None,
    memory_limit: int | str | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    exhaustive: bool = False,
    max_evaluations: int = 2_000_000,
) -> PlanResult:
    """The optimal deterministic joint policy by enumeration.

    Parameters
    ----------
    model, horizon : DecPOMDP or TIDecPOMDP (flattened), int
        The model and ``H >= 1``.
    *legacy
        ``discount`` given positionally, the call form of earlier releases (deprecated).
    discount : float, optional
        ``gamma`` in ``[0, 1]`` (default: the model's).
    seed : int, SeedSequence or Generator
        Accepted for the planner vocabulary; unused (the enumeration is deterministic).
    budget, work_limit, time_limit, memory_limit
        The budget (:func:`decpomdp.budget.resolve_budget`); work is counted in
        evaluations, ``work_limit`` defaulting to ``max_evaluations``. When one runs
        out, the best policy enumerated so far is returned with ``optimal=False``,
        ``upper`` nan and ``budget`` naming the limit.
    progress : callable, optional
        Called at most every 0.5 s with ``{"done", "total", "best"}`` (evaluations
        done, the enumeration's size, the best value so far).
    exhaustive : bool
        Evaluate every joint policy instead of best-responding the last agent.
    max_evaluations : int
        The work limit when neither ``work_limit`` nor ``budget`` is given.

    Returns
    -------
    PlanResult
        ``method="bruteforce"``; ``stats`` ``{"evaluations"`` (the enumeration's size),
        ``"evaluated"``, ``"budget"}``; ``work`` in ``"evaluations"``; no settings.

    Raises
    ------
    ConfigError
        A bad horizon, discount, seed, max_evaluations or budget.
    """
    (discount,) = legacy_positional("brute_force", legacy, ("discount",), {"discount": discount})
    flat, H, gamma = check_problem(model, horizon, discount)
    assert H is not None
    resolve_seed(seed)
    budget = resolve_budget(
        budget, time_limit, memory_limit, work_limit, default_work=_limit(max_evaluations)
    )
    spent_before = budget.work
    counts = count_policies(flat, H)
    total = math.prod(counts if exhaustive else counts[:-1])
    start = time.perf_counter()
    with single_threaded_blas():
        best_value, best_policy, done, ended = _enumerate(
            flat, H, gamma, bool(exhaustive), budget, progress, total
        )
        if best_policy is None:
            best_policy = JointPolicy.constant(flat, H, (0,) * flat.n_agents)
            best_value = evaluate_policy(flat, best_policy, gamma)
    optimal = ended is None
    return PlanResult(
        policy=best_policy,
        value=float(best_value),
        upper=float(best_value) if optimal else float("nan"),
        horizon=H,
        discount=gamma,
        method="bruteforce",
        optimal=optimal,
        seconds=time.perf_counter() - start,
        stats={"evaluations": total, "evaluated": done, "budget": ended},
        budget=ended,
        work=budget.work - spent_before,
        work_unit="evaluations",
        settings={},
    )


def _limit(max_evaluations: Any) -> int:
    """``max_evaluations`` as the default work limit, or a :class:`ConfigError`."""
    if (
        isinstance(max_evaluations, bool)
        or not isinstance(max_evaluations, int | np.integer)
        or max_evaluations < 1
    ):
        raise ConfigError(f"max_evaluations must be an integer >= 1, got {max_evaluations!r}")
    return int(max_evaluations)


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
