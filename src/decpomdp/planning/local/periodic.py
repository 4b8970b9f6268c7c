"""Periodic JESP: a long horizon as short JESP policies run one after another on the shared clock.

The agents of a Dec-POMDP share the clock (every policy tree is indexed by the stage), so a
joint policy may reset every agent's memory at the same steps. Split the horizon ``H`` into
periods of ``k`` steps (the last one ``H mod k`` where that is not 0), starting at steps
``t_j = j k``. In period ``j`` every agent runs its tree of a horizon-``k`` joint policy
``pi_j`` from its root, whatever it saw before. The state at ``t_j`` is then independent of
the agents' new memories, so period ``j`` is the Dec-POMDP of horizon ``k`` from the state
distribution

    ``b_j(y) = P(s_{t_j} = y)``,  ``b_0 = b0``,  ``b_{j+1} = P(s_k = . | b_j, pi_j)``

(:func:`~decpomdp.planning.policies.evaluate.state_distribution`), and the value of the whole
policy is ``sum_j gamma^{t_j} V_k(pi_j; b_j)``. Each ``pi_j`` is JESP's
(:mod:`~decpomdp.planning.local.jesp`: alternating exact best responses, the best equilibrium
kept) for the period's own start distribution (``replan``; else the first period's policy
runs in every period): its search climbs first from every policy of the same length planned
so far, so that a period is never worse at its start than repeating one of them, then from
``restarts`` random policies. ``passes`` sweeps over the periods do this again with what the
earlier sweeps found, and the best sweep is kept.

The policy returned is one :class:`~decpomdp.planning.policies.trees.PolicyGraph` of horizon
``H`` (the periods' graphs concatenated,
:func:`~decpomdp.planning.policies.trees.concatenate`), and its value is computed on that
graph from ``b0`` by the library's exact evaluation
(:func:`~decpomdp.planning.policies.evaluate.evaluate_policy`), never from the sum above;
``stats["period_values"]`` has the periods' ``V_k(pi_j; b_j)``. It never exceeds the
optimum: it is the exact value of a decentralized policy.

Why: relay4's optimal policy of horizon 8 has both agents exchange at its last step, and only
there, having sensed and shuffled to be at the door by then: a meeting at an agreed time,
which the point-based selection of MBDP and stationary controllers of one or two nodes do not
represent (docs/relay4.md measures it). Policies of ``k`` steps run one after another on the
clock keep such a meeting every ``k`` steps.

The work unit is JESP's (one best response), spent from one budget across the periods; a
work limit stops the search at the same response on every machine. When a budget ends
during period ``j``, period ``j`` keeps the best policy found so far in it (or, before any,
the last period's policy, or action 0 everywhere) and every later period repeats the most
recent period's policy (its first stages where the period is shorter), so the policy is
always complete; no work is spent on those.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP
from decpomdp.planning._budgeting import Meter
from decpomdp.planning.harness import Outcome, Run, planner
from decpomdp.planning.local.jesp import _climb, _count, _Run, _search
from decpomdp.planning.policies.evaluate import evaluate_policy, state_distribution
from decpomdp.planning.policies.trees import JointPolicy, PolicyGraph, concatenate, truncate

__all__ = ["periodic", "period_lengths"]


def period_lengths(horizon: int, period: int) -> list[int]:
    """The periods' lengths: ``period`` each, the last ``horizon mod period`` if not 0."""
    full, rest = divmod(int(horizon), int(period))
    return [int(period)] * full + ([rest] if rest else [])


@planner("periodic", "best responses")
def periodic(run: Run, *, period: int = 8, restarts: int = 10, passes: int = 2,
             max_rounds: int = 100, replan: bool = True) -> Outcome:
    """JESP policies of ``period`` steps run one after another, memory reset on the clock.

    The vocabulary's arguments are the harness's (:func:`~decpomdp.planning.harness.planner`):
    ``discount`` in ``[0, 1]`` (default: the model's); ``seed`` draws every period's initial
    policies, in order; work counts JESP's best responses over all periods and passes, and a
    budget that runs out ends the search as the module docstring says; ``progress`` is called
    before each period with ``{"pass", "period", "periods", "work"}``.

    Parameters
    ----------
    period : int
        ``k >= 1``, the steps between two memory resets (a period's policy-tree horizon);
        ``k >= H`` is plain JESP.
    restarts : int
        JESP's random restarts for each period of the first pass.
    passes : int
        Sweeps over the periods. In every pass a period's search first climbs (JESP's best
        responses, from its own start distribution) from each policy of the same length that
        the run has planned so far, so that it is never worse there than repeating one of
        them; the first pass adds ``restarts`` random starts. The best pass is kept.
    max_rounds : int
        JESP's cap on rounds of best responses per start.
    replan : bool
        Plan each period for the state distribution it starts from (True), or run the first
        period's policy in every period (False: one search a pass; the last, shorter period runs its
        first stages). Periods of one pass whose lengths are equal and whose start
        distributions agree to 12 decimals share one search either way.

    Returns
    -------
    PlanResult
        ``policy`` a :class:`~decpomdp.planning.policies.trees.PolicyGraph` of horizon ``H``;
        ``value`` its exact value from ``b0``; ``upper`` nan, ``optimal`` False; ``settings``
        ``{"period", "restarts", "passes", "replan", "seed"}``; ``stats`` ``periods``
        (lengths), ``period_values`` (the best pass's ``V(pi_j; b_j)``, each from its own
        start distribution), ``pass_values``, ``searches`` (period searches run),
        ``completed_periods`` (of the last pass, before a budget ended), ``budget``.

    Raises
    ------
    ConfigError
        A bad horizon, discount, seed, period, restarts, passes, max_rounds, replan or budget.
    """
    flat, H, gamma = run.model, run.horizon, run.discount
    assert H is not None
    k = _count("period", period)
    n_restarts, n_passes = _count("restarts", restarts), _count("passes", passes)
    rounds = _count("max_rounds", max_rounds)
    if not isinstance(replan, bool | np.bool_):
        raise ConfigError(f"replan must be True or False, got {replan!r}")
    lengths = period_lengths(H, k)
    pool: dict[bytes, JointPolicy] = {}  # every period policy planned so far, by its tables
    best: tuple[float, PolicyGraph, list[float]] | None = None
    pass_values: list[float] = []
    searches = completed = 0
    for pass_ in range(n_passes):
        if pass_ > 0 and run.ended is not None:
            break
        graphs: list[PolicyGraph] = []
        values: list[float] = []
        memo: dict[tuple[int, bytes], PolicyGraph] = {}
        completed = 0
        b = np.asarray(flat.b0, dtype=float)
        for j, length in enumerate(lengths):
            start = dataclasses.replace(flat, b0=b, validate=False)  # b: computed, a distribution
            graph = None
            if run.ended is None:
                if run.progress is not None:
                    run.progress({"pass": pass_ + 1, "period": j + 1, "periods": len(lengths),
                                  "work": run.budget.work})
                key = (length, np.round(b, 12).tobytes())
                graph = memo.get(key) if replan else (truncate(graphs[0], length)
                                                      if graphs else None)
                if graph is None:
                    searches += 1
                    starts = [q for q in pool.values() if q.horizon == length]
                    found = _plan_period(run, start, length, starts,
                                         n_restarts, rounds)
                    if found is not None:
                        pool.setdefault(_identity(found), found)
                        graph = PolicyGraph.from_policy(found)
                if run.ended is None:
                    memo[key] = graph
                    completed += 1
            if graph is None:  # a budget ended: repeat the most recent period's policy
                graph = _repeated(graphs, length, flat)
            graphs.append(graph)
            values.append(float(evaluate_policy(start, graph, gamma)))
            if j + 1 < len(lengths):
                b = state_distribution(start, graph)
        policy = concatenate(graphs)
        value = float(evaluate_policy(flat, policy, gamma))
        pass_values.append(value)
        if best is None or value > best[0]:
            best = (value, policy, values)
    assert best is not None
    stats: dict[str, Any] = {
        "periods": lengths,
        "period_values": best[2],
        "pass_values": pass_values,
        "searches": searches,
        "completed_periods": completed,
        "budget": run.ended,
    }
    if run.ended is not None:
        stats["budget_message"] = run.message
    return Outcome(best[1], best[0], stats=stats,
                   settings={"period": k, "restarts": n_restarts, "passes": n_passes,
                             "replan": bool(replan)})


def _plan_period(run: Run, model: DecPOMDP, length: int, starts: list[JointPolicy],
                 restarts: int, rounds: int) -> JointPolicy | None:
    """One period's policy: JESP's climbs from ``starts``, then ``restarts`` random starts,
    on ``model`` (the period's start distribution as its ``b0``); the best equilibrium, or
    the best policy so far when a budget ends (``None``: none evaluated)."""
    found = _Run()
    with run.stoppable("running periodic JESP"):
        responses = Meter(run.budget, work=1)  # one unit per best response, as in JESP
        for policy in starts:
            value = evaluate_policy(model, policy, run.discount, budget=run.budget)
            found.offer(policy, value)
            _climb(model, policy, value, run.discount, rounds, responses, found)
        if restarts:
            _search(model, length, run.discount, run.rng, restarts, rounds, run.budget, None,
                    found)
    return found.best_policy


def _identity(policy: JointPolicy) -> bytes:
    """The policy's action tables as bytes (equal tables: the same policy)."""
    return b"|".join(np.asarray(t, np.int64).tobytes() for t in policy.actions)


def _repeated(graphs: list[PolicyGraph], length: int, model: DecPOMDP) -> PolicyGraph:
    """The most recent period's first ``length`` stages, or action 0 everywhere (no period
    yet)."""
    if graphs and graphs[-1].horizon >= length:
        return truncate(graphs[-1], length)
    n = model.n_agents
    return PolicyGraph(tuple((np.zeros(1, np.int64),) * length for _ in range(n)),
                       tuple((np.zeros((1, z), np.int64),) * (length - 1)
                             for z in model.n_observations),
                       model.n_actions, model.n_observations, length)
