"""Optimal finite-horizon planning over occupancy states: heuristic search value iteration.

Implements the occupancy-MDP approach of Dibangoye, Amato, Buffet and Charpillet,
"Optimally solving Dec-POMDPs as continuous-state MDPs" (JAIR 55, 2016; IJCAI 2013),
FB-HSVI. (The paper's equations are cited by what they say, [OM-x] below; their numbers
in the paper were not at hand.)

- **The occupancy MDP** (:mod:`decpomdp.planning.occupancy._states`): the Dec-POMDP as a
  deterministic MDP whose states are occupancy states ``eta_t(s, theta_t)``, whose actions
  are decentralized decision rules ``d_t = (d^1_t, ..., d^n_t)``, ``d^k_t: theta^k_t -> a^k``,
  with the transition ``eta_{t+1} = P(eta_t, d_t)`` [OM-transition] and the reward
  ``R(eta_t, d_t) = sum_{s, theta} eta_t(s, theta) R(s, d_t(theta))`` [OM-reward]. Its
  optimal value obeys Bellman's equation over decision rules [OM-Bellman]:

      V*_t(eta_t) = max_{d_t} [ R(eta_t, d_t) + gamma V*_{t+1}(P(eta_t, d_t)) ],  V*_H = 0,

  and ``V*_0(b0)`` is the Dec-POMDP's optimum.
- **Lossless compression** [OM-equivalence]: the histories of an agent that are
  probabilistically equivalent are one type, and occupancy states equal up to relabelling
  are one state: the search runs over a graph, not a tree.
- **Upper bound** ``U_t``: a value per occupancy state visited (a point set over the
  occupancy simplex, looked up exactly), initialised from admissible heuristics and lowered
  by backups. A new occupancy state starts at the least of its MMDP value
  ``sum_s eta(s) V^MDP_{H-t}(s)``, the bound its parent's game implies for it, and, once
  visited, ``max_d sum_theta u(theta, d(theta))`` with ``u(theta, a) >= P(theta) Q*(theta, a)``
  (:mod:`decpomdp.planning.occupancy._bound`: the library's ``Q_BG``, ``Q_POMDP``, ``Q_MDP``
  or one Bellman step on the centralized POMDP bound; three stages from the end the exact
  ``Q`` with the joint history made public, and with ``recursion = K`` the same at every
  ``k <= K`` steps to go, each from a nested search), so that
  ``sum_theta u(theta, d(theta)) >= R(eta, d) + gamma V*_{t+1}(P(eta, d))``. The backup is
  [OM-Bellman] over the decision rules, with the game's bound for those not generated yet:

      U_t(eta) = max( L_t(eta), max_{d generated} [R(eta, d) + gamma U_{t+1}(P(eta, d))],
                      max_{d not generated} sum_theta u(theta, d(theta)) ).

- **Greedy decision rules**: the decision rules of an occupancy state are the policies of a
  collaborative Bayesian game over the types with payoffs ``u``;
  :class:`~decpomdp.planning.bayes.game.BGEnumerator` hands them out best first, one at a
  time (GMAA*-ICE's incremental expansion), so the greedy rule of the upper bound is found
  without enumerating the rest. The last two stages need no search: with two agents,
  stage ``H - 2`` is one game over two-step policy trees whose best policy is
  ``V*_{H-2}`` (:mod:`decpomdp.planning.occupancy._terminal`); else the last stage's game
  has the reward as payoff and its best policy is ``V*_{H-1}``. These best policies come
  from a compiled branch and bound (:mod:`decpomdp.planning.occupancy._kernels`), pruned
  below the value that would matter to the trajectory that asks.
- **Lower bound** ``L_t``: the exact value of the best policy known from each occupancy
  state (a decision rule and the best known continuation of its successor),
  ``L_t(eta) = max_d [R(eta, d) + gamma L_{t+1}(P(eta, d))]``, started at the best blind
  policy (every agent repeating one action;
  :func:`~decpomdp.planning.occupancy._states.blind_values`).
- **Exploration** (HSVI, Smith and Simmons, UAI 2004; FB-HSVI's trials): from
  ``eta_0 = b0``, follow the decision rule greedy on the upper bound while the gap
  ``U_t - L_t`` exceeds ``eps gamma^{-t}``, then back both bounds up along the
  trajectory, from its end to ``b0``. The run ends when ``U_0(b0) - L_0(b0) <= eps``
  (``eps = gap |U_0(b0)|``, and the rounding allowance ``1e-9 (1 + |U_0|)``), or when its
  work, time or memory budget runs out, with the best policy and the upper bound so far.

The work unit is one BG solution (a decision rule generated from a game, or a game of the
last stages solved), as in GMAA*-ICE; a work limit stops the search at the same step on
every machine. The policy comes back as a
:class:`~decpomdp.planning.policies.trees.PolicyGraph` over the types (a
:class:`~decpomdp.planning.policies.trees.JointPolicy` while its tables are small) and its
value is computed exactly (:func:`~decpomdp.planning.policies.evaluate.evaluate_policy`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP
from decpomdp.planning.harness import Outcome, Run, planner
from decpomdp.planning.occupancy._bound import PAYOFFS, choose_payoffs, choose_recursion
from decpomdp.planning.occupancy._search import _Search

__all__ = ["fbhsvi", "WORK_UNIT"]

#: What the work budget counts.
WORK_UNIT = "BG solutions"

def _check_options(model: DecPOMDP, heuristic: Any, gap: Any) -> tuple[str, float]:
    """The heuristic to run (``"auto"`` resolved) and the gap, or a :class:`ConfigError`."""
    if heuristic == "auto":
        kind = ""  # resolved with the horizon (choose_payoffs)
    elif heuristic not in PAYOFFS:
        raise ConfigError(f"unknown heuristic {heuristic!r}; choose auto, {', '.join(PAYOFFS)}")
    elif heuristic == "qbg" and model.n_agents != 2:
        raise ConfigError("the Q_BG heuristic is implemented for two agents; use qpomdp")
    else:
        kind = str(heuristic)
    try:
        value = float(gap)
    except (TypeError, ValueError):
        raise ConfigError(f"gap must be a number >= 0, got {gap!r}") from None
    if isinstance(gap, bool) or not (value >= 0.0 and math.isfinite(value)):
        raise ConfigError(f"gap must be a finite number >= 0, got {gap!r}")
    return kind, value


def _check_bound_work(limit: Any) -> int | None:
    """``bound_work_limit`` as an int >= 1 (or ``None``), or a :class:`ConfigError`."""
    if limit is None:
        return None
    if isinstance(limit, bool) or not isinstance(limit, (int, np.integer)) or limit < 1:
        raise ConfigError(f"bound_work_limit must be an integer >= 1 (point backups of the "
                          f"centralized bound), got {limit!r}")
    return int(limit)


def _check_bound_gap(gap: Any) -> float | None:
    """``bound_gap`` as a finite float > 0 (or ``None``), or a :class:`ConfigError`."""
    if gap is None:
        return None
    if isinstance(gap, bool) or not isinstance(gap, (int, float, np.floating)) or not (
            math.isfinite(float(gap)) and float(gap) > 0.0):
        raise ConfigError(f"bound_gap must be a finite number > 0 (the centralized bound's "
                          f"relative gap), got {gap!r}")
    return float(gap)


def _check_recursion(recursion: Any, horizon: int) -> int | None:
    """``recursion`` as 0 or an int >= 3, capped at ``H - 1`` (the root's payoffs are never
    recursive; 0 when that leaves less than 3), ``None`` for ``"auto"`` (resolved with the
    heuristic, :func:`~decpomdp.planning.occupancy._bound.choose_recursion`), or a
    :class:`ConfigError`."""
    if isinstance(recursion, str) and recursion == "auto":
        return None
    if (isinstance(recursion, bool) or not isinstance(recursion, (int, np.integer))
            or not (recursion == 0 or recursion >= 3)):
        raise ConfigError(f"recursion must be 'auto', 0 (off) or an integer >= 3 (steps to "
                          f"go), got {recursion!r}")
    depth = int(min(recursion, horizon - 1))
    return depth if depth >= 3 else 0


@planner("fbhsvi", WORK_UNIT)
def fbhsvi(
    run: Run,
    *,
    heuristic: str = "auto",
    gap: float = 0.0,
    bound_work_limit: int | None = None,
    recursion: int | str = "auto",
    bound_gap: float | None = None,
) -> Outcome:
    """The optimal joint policy for horizon ``H`` by HSVI over occupancy states (FB-HSVI).

    The vocabulary's arguments are the harness's (:func:`~decpomdp.planning.harness.planner`):
    ``discount`` in ``[0, 1]`` (default: the model's; 1 gives the literature's values);
    ``seed`` is recorded and unused (the search is deterministic); the work budget counts
    BG solutions (deterministic), time and memory are safety stops, and when one runs out
    the search stops with the best policy found so far, ``upper`` the upper bound at
    ``b0`` and ``budget`` naming it; ``progress`` is called at most every 0.5 s with
    ``{"lower", "upper", "trials", "nodes", "work"}``.

    Parameters
    ----------
    heuristic : str
        The upper bound's initial payoffs (:mod:`decpomdp.planning.occupancy._bound`):
        ``"qbg"``, ``"qpomdp"``, ``"qmdp"`` (memoised by belief), ``"bound"`` (one Bellman
        step on the centralized POMDP bound, run first to a relative gap of ``1e-3``), or
        ``"auto"``: ``qbg`` (two agents with small one-step BGs, else ``qpomdp``) while at most
        20 000 beliefs are reachable from ``b0`` within ``H - 2`` steps, else ``bound``.
    gap : float
        Stop when ``upper - lower <= gap * |upper|`` (0, the default: when they meet, to
        a rounding allowance of ``1e-9 (1 + |upper|)``).
    bound_work_limit : int, optional
        With the ``"bound"`` heuristic: the point backups the centralized POMDP bound may
        spend before the search starts (``None``, the default: until its relative gap is
        ``1e-3``, which can take minutes on large models). Its upper sets when the limit is
        reached are upper bounds all the same, so the search stays sound; a work limit
        makes the initial bound, and so a run with ``work_limit=1`` (the decentralized
        bound of Table 1 and the suite), the same on every machine. Ignored by the other
        heuristics.
    bound_gap : float, optional
        With the ``"bound"`` heuristic: the relative gap at which that centralized bound
        stops (default ``1e-3``). Its exploration depends on the gap, so
        ``bound_gap=0.01`` with ``bound_work_limit=N`` reruns exactly the
        ``plan(..., "bound", work_limit=N)`` of the same model: the upper bound is then at
        most that bound's upper end (the suite's ``fbhsvi-bound`` row).
    recursion : int or "auto"
        ``"auto"`` (the default; :func:`~decpomdp.planning.occupancy._bound.choose_recursion`:
        ``K = H - 1`` capped where a nested search would end with more than 64 observation
        histories per agent, 0 with the ``"bound"`` heuristic), 0 (off) or ``K >= 3``: with
        ``k`` steps to go, ``3 <= k <= K``, the payoffs
        are the recursive bound ``Q^dec_k(b, a) = R(b, a) + gamma V*_{k-1}(eta_1(b, a))``
        (the joint history made public, the next ``k - 1`` steps decentralized; Koops,
        Jansen, Junges and Simao, IJCAI 2023), each ``V*_{k-1}`` the upper bound of a nested
        search from ``eta_1(b, a)`` run until its bounds meet, memoised by ``(k, b)``, on
        this call's budget (its BG solutions count as work). Tighter than every other
        heuristic, at the cost of ``|A|`` nested searches per belief; with two agents
        ``k = 3`` is the two-stage game whatever ``recursion`` is.

    Returns
    -------
    PlanResult
        ``method="fbhsvi"``; ``value`` the exact value of ``policy`` (a
        :class:`JointPolicy`, or a :class:`PolicyGraph` over the types when tables would
        exceed ``2**22`` entries); ``upper`` a bound on the optimum; ``optimal`` True when
        they meet; ``work`` in ``"BG solutions"``; ``stats["trace"]`` the
        ``(trial, work, lower, upper)`` at ``b0`` after each trial; ``settings``
        ``{"heuristic"`` (the one that ran), ``"gap"``, ``"seed"}``.

    Raises
    ------
    ConfigError
        A bad horizon, discount, heuristic, gap, seed or budget.

    Examples
    --------
    >>> import decpomdp
    >>> from decpomdp.planning.occupancy.search import fbhsvi
    >>> result = fbhsvi(decpomdp.load("dectiger"), 3, discount=1.0)
    >>> round(result.value, 4), result.optimal
    (5.1908, True)
    """
    flat, H, gamma = run.model, run.horizon, run.discount
    assert H is not None
    kind, gap_value = _check_options(flat, heuristic, gap)
    bound_work = _check_bound_work(bound_work_limit)
    depth = _check_recursion(recursion, H)
    bound_gap = _check_bound_gap(bound_gap)
    kind = kind or choose_payoffs(flat, H)
    if depth is None:
        depth = choose_recursion(flat, H, kind)
    search = _Search(flat, H, gamma, kind, gap_value, run.budget, bound_work, depth,
                     bound_gap=bound_gap)
    ended = search.run(run.progress)
    policy, value, upper = search.outcome(ended)
    optimal = upper - value <= 1e-9 * (1.0 + abs(upper))
    search.stats["converged"] = upper - value <= gap_value * abs(upper) + 1e-9 * (1 + abs(upper))
    return Outcome(
        policy,
        value,
        value if optimal else upper,
        optimal=optimal,
        budget=ended,
        stats=search.stats,
        settings={"heuristic": kind, "gap": gap_value, "seed": run.seed,
                  "bound_work_limit": bound_work, "recursion": depth,
                  "bound_gap": bound_gap},
    )
