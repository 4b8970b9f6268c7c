"""The bottom-up MBDP passes (private to :mod:`~decpomdp.planning.mbdp.planner`).

:func:`_passes` runs the passes and keeps the best; one pass (:func:`_dp`) builds the stages
from the last to the first (:func:`_build_stage`): the full backup's candidates, the
selection of the kept trees at the stage's beliefs (:func:`_select_at`, one belief backup
each) and the kept trees' value vectors. When a budget runs out, the stage in progress and
the earlier ones are completed greedily (:class:`_PassState`; the planner's module docstring
says how).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from decpomdp.budget import Budget, BudgetExceeded, array_bytes
from decpomdp.models.joint import component_table, n_joint
from decpomdp.planning._budgeting import Meter
from decpomdp.planning.mbdp._options import _Options
from decpomdp.planning.mbdp.backup import Problem, enumeration_bytes, select, stage_values
from decpomdp.planning.mbdp.beliefs import policy_beliefs
from decpomdp.planning.mbdp.policy import MBDPPolicy, evaluate_mbdp


def _passes(
    P: Problem,
    H: int,
    beliefs: np.ndarray,
    opts: _Options,
    budget: Budget,
    meter: Meter,
    progress: Callable[[dict[str, Any]], None] | None,
) -> tuple[MBDPPolicy, dict[str, Any], list[float], str | None]:
    """The MBDP passes: the best pass's policy and stats, every pass's value, and the budget
    that cut a pass short or left passes unrun (else None)."""
    best: tuple[MBDPPolicy, dict[str, Any]] | None = None
    policy_points: list[list[np.ndarray]] | None = None
    values: list[float] = []
    cut_by: str | None = None
    for pass_ in range(opts.passes):
        if pass_ > 0:
            cut_by = cut_by or _spent(budget)
            if cut_by is not None:
                break
        points = [list(beliefs[t]) for t in range(H)]
        if policy_points is not None:  # the previous pass's own beliefs first
            points = [policy_points[t] + points[t] for t in range(H)]
        policy, stats = _dp(P, H, points, opts, budget, meter, progress, pass_)
        value = evaluate_mbdp(P.m, policy, P.gamma)
        values.append(value)
        stats["value"] = value
        cut_by = cut_by or stats["budget"]
        if best is None or value > best[1]["value"]:
            best = (policy, stats)
        if pass_ + 1 < opts.passes:
            policy_points = policy_beliefs(P.m, best[0], beliefs.shape[1])
    assert best is not None
    return best[0], best[1], values, cut_by


def _spent(budget: Budget) -> str | None:
    """The budget already used up (work before time: work is deterministic), else None."""
    if budget.out_of_work():
        return "work"
    if budget.out_of_time():
        return "time"
    return None


@dataclass
class _Stage:
    """Agent ``k``'s kept trees of one stage: ``actions[k] (K,)``, ``maps[k] (K, |Z^k|)``."""

    actions: list[np.ndarray]
    maps: list[np.ndarray]
    V: np.ndarray  # (K^1, ..., K^n, S) value vectors of every kept joint tree


@dataclass
class _PassState:
    """What one pass has met so far: the greedy completion's first stage and its cause."""

    greedy_from: int | None = None
    ended_by: str | None = None
    pruned: bool = False
    n_beliefs: int = 0


def _dp(
    P: Problem,
    H: int,
    points: list[list[np.ndarray]],
    opts: _Options,
    budget: Budget,
    meter: Meter,
    progress: Callable[[dict[str, Any]], None] | None,
    pass_: int = 0,
) -> tuple[MBDPPolicy, dict[str, Any]]:
    """One bottom-up MBDP pass with the beliefs ``points[t]`` of each stage.

    Returns the policy and its ``stats`` (see :func:`mbdp`).
    """
    n = P.n
    stages: list[_Stage] = []
    Vn = np.zeros((1,) * n + (P.S,))  # beyond the last stage: one empty tree, value 0
    state = _PassState()
    for t in range(H - 1, -1, -1):
        stage, nbytes = _build_stage(P, t, points, Vn, opts, budget, meter, state)
        stages.append(stage)
        Vn = stage.V
        if progress is not None:
            trees = [a.size for a in stage.actions]
            progress({"done": H - t, "stage": t, "trees": trees, "pass": pass_,
                      "work": budget.work, "bytes": nbytes})
    stages.reverse()
    start = np.zeros(n, dtype=np.int64)
    policy = MBDPPolicy(
        [st.actions for st in stages], [st.maps for st in stages[:-1]], start, P.A, P.Z
    )
    return policy, {
        "trees": [list(policy.n_trees(t)) for t in range(H)],
        "beliefs": state.n_beliefs,
        "pruned": state.pruned,
        "budget": state.ended_by,
        "greedy_from_stage": state.greedy_from,
        "dp_value": float(stages[0].V[tuple(start)] @ P.m.b0),
    }


def _build_stage(
    P: Problem,
    t: int,
    points: list[list[np.ndarray]],
    Vn: np.ndarray,
    opts: _Options,
    budget: Budget,
    meter: Meter,
    state: _PassState,
) -> tuple[_Stage, int]:
    """Stage ``t``'s kept trees and their value vectors (``Vn``: stage ``t + 1``'s), and the
    bytes of its largest array."""
    n = P.n
    K_next = Vn.shape[:-1]
    if state.greedy_from is None and budget.out_of_work():
        state.greedy_from, state.ended_by = t, "work"  # checked first: the same on any machine
    greedy = state.greedy_from is not None
    K = 1 if greedy else opts.max_trees
    M = 1 if greedy else opts.max_observations
    searched = [P.Z[k] if M is None else min(M, P.Z[k]) for k in range(n)]
    need = enumeration_bytes(K_next, P.Z, searched)
    if not greedy and not budget.fits(need):
        state.greedy_from, state.ended_by, K, M = t, "memory", 1, 1
        need = enumeration_bytes(K_next, P.Z, [1] * n)
    budget.reserve(need, f"the stage-{t} backup")
    n_cands = [P.A[k] * K_next[k] ** P.Z[k] for k in range(n)]
    keep_all = [n_cands[k] <= K and t > 0 for k in range(n)]
    if t > 0:
        state.pruned = state.pruned or any(n_cands[k] > K for k in range(n))
    chosen: list[dict[tuple, int]] = [{} for _ in range(n)]
    if not all(keep_all):
        stage_points = [P.m.b0] if t == 0 else points[t]
        _select_at(P, t, stage_points, Vn, K, M, keep_all, chosen, opts, budget, meter, state)
    actions, tree_maps = _kept_trees(P, K_next, keep_all, chosen)
    Q = int(np.prod([a.size for a in actions]))
    values_bytes = array_bytes((Q, n_joint(P.Z), P.S))
    budget.reserve(values_bytes, f"the stage-{t} values")
    V = stage_values(P, actions, tree_maps, Vn)
    return _Stage(actions, tree_maps, V), max(need, values_bytes)


def _select_at(
    P: Problem,
    t: int,
    stage_points: list[np.ndarray],
    Vn: np.ndarray,
    K: int,
    M: int | None,
    keep_all: list[bool],
    chosen: list[dict[tuple, int]],
    opts: _Options,
    budget: Budget,
    meter: Meter,
    state: _PassState,
) -> None:
    """Select stage ``t``'s trees at its beliefs until each agent has ``K`` or they run out.

    Each belief of the full search is one belief backup (``meter``). The stage's first one
    only spends work (:func:`_build_stage` saw work left), so that every agent gets a tree;
    from the second on, a budget that runs out ends the selection and starts the greedy
    completion (:class:`_PassState`).
    """
    n = P.n
    seen: set[bytes] = set()
    for b in stage_points:
        key = np.round(b, 12).tobytes()
        if key in seen and not opts.distinct:
            continue  # the same belief would select the same trees again
        seen.add(key)
        if state.greedy_from is None:
            if all(keep_all[k] or chosen[k] for k in range(n)):
                try:
                    meter.tick(f"selecting the trees of stage {t}")
                except BudgetExceeded as error:
                    state.greedy_from, state.ended_by = t, error.budget
                    break
            else:
                budget.spend(1, f"selecting the trees of stage {t}")
        state.n_beliefs += 1
        select(P, b, Vn, M, K, keep_all, chosen, opts.distinct and t > 0)
        if t == 0 or all(keep_all[k] or len(chosen[k]) >= K for k in range(n)):
            break


def _kept_trees(
    P: Problem, K_next: tuple[int, ...], keep_all: list[bool], chosen: list[dict[tuple, int]]
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Each agent's kept trees as ``actions (K,)`` and ``maps (K, |Z^k|)``: every candidate
    where ``keep_all``, else the ones ``chosen`` in the order they were chosen."""
    actions, tree_maps = [], []
    for k in range(P.n):
        if keep_all[k]:
            table = component_table((K_next[k],) * P.Z[k])
            acts_k = np.repeat(np.arange(P.A[k]), table.shape[0])
            maps_k = np.tile(table, (P.A[k], 1))
        else:
            trees = np.array(list(chosen[k]), dtype=np.int64).reshape(-1, 1 + P.Z[k])
            acts_k, maps_k = trees[:, 0], trees[:, 1:]
        actions.append(np.ascontiguousarray(acts_k, dtype=np.int64))
        tree_maps.append(np.ascontiguousarray(maps_k, dtype=np.int64))
    return actions, tree_maps
