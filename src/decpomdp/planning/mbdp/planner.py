"""Memory-bounded dynamic programming (MBDP) for finite-horizon Dec-POMDPs, with IMBDP's option.

Seuken and Zilberstein, "Memory-bounded dynamic programming for Dec-POMDPs", IJCAI 2007
(MBDP); "Improved memory-bounded dynamic programming for decentralized POMDPs", UAI 2007
(IMBDP: observation compression).

MBDP builds policy trees bottom-up, from the last stage ``t = H - 1`` to the first, and keeps
at most ``K = max_trees`` trees per agent per stage, so that a depth-``H`` joint policy costs
``O(H K |Z^k|)`` memory instead of the ``|A^k|^{(|Z^k|^H - 1)/(|Z^k| - 1)}`` trees of exact DP:

1. **Full backup.** Agent ``k``'s candidate trees at stage ``t`` are every action ``a^k``
   with every map ``z^k -> q'`` onto the ``K_{t+1}`` trees kept at stage ``t + 1``:
   ``|A^k| K_{t+1}^{|Z^k|}`` of them (the last stage's candidates are the actions).
2. **Evaluation.** A joint tree ``q = (q^1, ..., q^n)`` with joint action ``a`` and maps
   ``m^k`` has the value vector (Seuken and Zilberstein 2007, section 3)

   ``V_t(q)[s] = R[a, s] + gamma sum_{y, z} T[a, s, y] O[a, y, z] V_{t+1}(m(z))[y]``,
   with ``m(z) = (m^1(z^1), ..., m^n(z^n))`` the joint tree of stage ``t + 1`` after ``z``.

3. **Selection.** For each of up to ``K`` beliefs ``b`` of stage ``t``, sampled by the
   heuristic portfolio (:func:`~decpomdp.planning.mbdp.beliefs.sample_beliefs`: a trajectory
   from ``b0`` that follows the MMDP policy, or random joint actions, or the MMDP's Q on its
   belief, drawn with given weights; the belief is the joint Bayesian belief of that
   trajectory's actions and joint observations), keep the joint candidate
   ``argmax_q b . V_t(q)``; each agent keeps its component. Stage 0 keeps the best joint
   tree at ``b0``. The argmax over every candidate pair is exact but never forms their value
   vectors (:mod:`decpomdp.planning.mbdp.backup`).

**IMBDP** (``max_observations = M``): at each belief and joint action only agent ``k``'s
``M`` most likely observations get a subtree choice in the enumeration; the others map to the
default tree 0 (the first tree kept at stage ``t + 1``). The incomplete trees are then
completed by a local search (this library's reading of IMBDP's completion): each agent in
turn gives every branch its best subtree given the others' maps (one pass).

**Beyond the paper** (each an option; docs/mbdp.md says why): a share of the sampled
beliefs are one agent's own belief (``own_belief_probability``); an agent whose component of
the best joint tree is already kept keeps its best tree not yet kept (``distinct``); later
``passes`` also select at the beliefs the best policy so far reaches; and
``improve_rounds`` of best-response sweeps (:mod:`decpomdp.planning.mbdp.improve`) rebuild
each agent's trees against the others' at the multiagent beliefs of the policy's execution.
Plain MBDP is ``own_belief_probability=0, distinct=False, passes=1, improve_rounds=0``.

**Budgets** (:func:`decpomdp.budget.resolve_budget`). The work unit is the *belief backup*:
one selection at one belief (every candidate of every agent backed up and searched there),
in a pass or in a best-response sweep. Bottom-up DP holds no complete policy until stage 0 is
done, so when a budget ends a pass the stages still to build are completed greedily: the
stage in progress keeps the trees it selected so far, and every earlier stage keeps one tree
per agent, found with ``M = 1`` (linear cost; these backups are not counted, so that a work
budget of ``W`` always spends at most ``W``). No further passes run; a sweep that a budget
interrupts is dropped. The result says which budget ended it. If even the greedy completion
cannot fit in memory, :class:`~decpomdp.budget.BudgetExceeded` is raised.

The returned policy is the compact :class:`~decpomdp.planning.mbdp.policy.MBDPPolicy`,
evaluated exactly by forward propagation over (joint tree, state) per stage
(:func:`~decpomdp.planning.mbdp.policy.evaluate_mbdp`), never by enumerating histories. This
module re-exports the policy's names (:mod:`decpomdp.planning.mbdp.policy`) and the
portfolio's (:mod:`decpomdp.planning.mbdp.beliefs`). The passes and their stages are
:mod:`~decpomdp.planning.mbdp._passes`'s, the options' checks
:mod:`~decpomdp.planning.mbdp._options`'s.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from decpomdp.budget import Budget, array_bytes
from decpomdp.planning._budgeting import Meter, guarded
from decpomdp.planning.harness import Outcome, Run, planner
from decpomdp.planning.mbdp._options import _check_options, _Options
from decpomdp.planning.mbdp._passes import _passes
from decpomdp.planning.mbdp.backup import Problem
from decpomdp.planning.mbdp.beliefs import (
    DEFAULT_HEURISTICS,
    HEURISTICS,
    sample_beliefs,
)
from decpomdp.planning.mbdp.improve import improve
from decpomdp.planning.mbdp.policy import (
    MBDPPolicy,
    evaluate_mbdp,
    load_mbdp_policy,
    mbdp_stage_rewards,
    save_mbdp_policy,
)

__all__ = [
    "MBDPPolicy",
    "mbdp",
    "evaluate_mbdp",
    "mbdp_stage_rewards",
    "save_mbdp_policy",
    "load_mbdp_policy",
    "HEURISTICS",
    "DEFAULT_HEURISTICS",
    "WORK_UNIT",
]

#: What MBDP's work budget counts (:attr:`PlanResult.work_unit`).
WORK_UNIT = "belief backups"

#: Belief backups between two reads of the process's resident memory (a file read).
_MEMORY_EVERY = 8


@planner("mbdp", WORK_UNIT, single_threaded=False)
def mbdp(
    run: Run,
    *,
    max_trees: int = 5,
    max_observations: int | None = None,
    heuristics: dict[str, float] | None = None,
    belief_tries: int = 4,
    own_belief_probability: float = 0.5,
    distinct: bool = True,
    passes: int = 3,
    improve_rounds: int = 4,
) -> Outcome:
    """Memory-bounded dynamic programming (MBDP), or IMBDP with ``max_observations``.

    The vocabulary's arguments are the harness's (:func:`~decpomdp.planning.harness.planner`):
    ``horizon`` ``H >= 1`` stages; ``discount`` in ``[0, 1]`` (default: the model's);
    ``seed`` seeds the belief sampling; the work budget counts belief backups
    (deterministic; see the module docstring for what happens when a budget runs out);
    ``progress`` is called with ``{"doing": "sampling beliefs", "beliefs", "bytes"}``
    before the portfolio is sampled and after each stage of each pass with ``{"done",
    "stage", "trees", "pass", "work", "bytes"}`` (``bytes``: the stage's largest array).

    Parameters
    ----------
    max_trees : int
        ``K >= 1``, trees kept per agent per stage. A stage whose candidates number at most
        ``K`` for an agent keeps them all (no pruning), so a large ``K`` is exact DP.
    max_observations : int, optional
        IMBDP's ``M >= 1``: observations per agent searched at each belief (``None``: all,
        plain MBDP).
    heuristics : dict, optional
        The portfolio, ``{name: weight}`` over ``"mmdp"``, ``"qmdp"``, ``"random"``
        (:func:`~decpomdp.planning.mbdp.beliefs.sample_beliefs`); default
        :data:`DEFAULT_HEURISTICS`.
    belief_tries : int
        Beliefs sampled per kept tree: a stage stops selecting once every agent has ``K``
        distinct trees or ``belief_tries * K`` beliefs were tried.
    own_belief_probability : float
        The share of sampled trajectories whose belief is one agent's own (its observations
        only, the heuristic's joint actions known) instead of the joint one.
    distinct : bool
        When an agent's component of the best joint tree is already kept, keep its best tree
        not yet kept instead (:func:`~decpomdp.planning.mbdp.backup.select`); False is
        MBDP's plain rule.
    passes : int
        MBDP passes; pass ``i > 1`` selects first at the beliefs that the best policy so far
        reaches (:func:`~decpomdp.planning.mbdp.beliefs.policy_beliefs`), then at the
        portfolio's. The best pass is kept (``stats["pass_values"]`` lists them all).
    improve_rounds : int
        Rounds of best-response sweeps after the passes (0: none), each sweep kept only when
        it raises the exact value (:func:`~decpomdp.planning.mbdp.improve.improve`).

    Returns
    -------
    PlanResult
        ``policy`` the best :class:`MBDPPolicy` found; ``value`` its exact
        ``sum_{t<H} gamma^t E[r_t]`` from ``b0`` (:func:`evaluate_mbdp`); ``upper`` nan
        (MBDP proves no bound); ``optimal`` False (even when no stage was pruned);
        ``budget`` ``"work"``, ``"time"`` or ``"memory"`` when that budget cut a pass short
        (its remaining stages were then completed greedily; the policy returned is the
        best pass's), skipped passes or ended the best-response sweeps early; ``work`` in
        ``"belief backups"``; ``settings`` ``{"max_trees"`` (``K``), ``"max_observations"``
        (IMBDP's ``M``, ``None``: every observation), ``"seed"}``; ``stats`` ``trees``
        (kept trees per stage, ``(H, n)``), ``beliefs`` (beliefs selected at in the best
        pass, the greedy completion's included), ``pruned`` (whether any stage dropped
        candidates), ``budget``, ``greedy_from_stage`` (the stage the greedy completion
        began at, or ``None``), ``dp_value`` (``b0 . V_0`` of the best pass's backed-up
        value vectors), ``mbdp_value`` (the exact value of that pass's policy: equal to
        ``dp_value`` up to rounding, and at most ``value``, which the best-response sweeps
        may raise), ``pass_values``, ``improve_rounds``, ``seed``.

    Raises
    ------
    ConfigError
        A bad horizon, discount, option, seed or budget.

    Seuken and Zilberstein, IJCAI 2007 (Algorithm 1, MBDP); UAI 2007 (IMBDP).
    """
    H = run.horizon
    assert H is not None
    opts = _check_options(
        max_trees, max_observations, heuristics, belief_tries, own_belief_probability,
        distinct, passes, improve_rounds,
    )
    policy, stats, cut_by = _run(Problem(run.model, run.discount), H, opts, run.rng, run.budget,
                                 run.progress)
    return Outcome(
        policy,
        stats.pop("value"),
        budget=cut_by,
        stats={**stats, "seed": run.seed},
        settings={"max_trees": opts.max_trees, "max_observations": opts.max_observations},
    )


def _run(
    P: Problem,
    H: int,
    opts: _Options,
    gen: np.random.Generator,
    budget: Budget,
    progress: Callable[[dict[str, Any]], None] | None,
) -> tuple[MBDPPolicy, dict[str, Any], str | None]:
    """The portfolio, the passes and the sweeps: the policy, its stats (``value`` among them)
    and the budget that cut the run short (else None)."""
    meter = Meter(budget, every=_MEMORY_EVERY, work=1)  # one unit per belief backup
    with guarded("running MBDP"):
        beliefs = _portfolio(P, H, opts, gen, budget, progress)
        policy, stats, values, cut_by = _passes(P, H, beliefs, opts, budget, meter, progress)
        rounds_done = 0
        stats["mbdp_value"] = stats["value"]
        if P.n > 1 and cut_by is None:
            policy, value, rounds_done, cut_by = improve(
                P, policy, stats["value"], opts.max_trees, opts.improve_rounds, meter
            )
            stats["value"] = value
            stats["trees"] = [list(policy.n_trees(t)) for t in range(H)]
    stats["improve_rounds"] = rounds_done
    stats["budget"] = cut_by
    stats["pass_values"] = values
    return policy, stats, cut_by


def _portfolio(
    P: Problem,
    H: int,
    opts: _Options,
    gen: np.random.Generator,
    budget: Budget,
    progress: Callable[[dict[str, Any]], None] | None,
) -> np.ndarray:
    """``(H, K * belief_tries, S)``: the portfolio's beliefs, after saying their size."""
    n_traj = opts.max_trees * opts.belief_tries
    nbytes = array_bytes((H, n_traj, P.S))
    if progress is not None:
        progress({"doing": "sampling beliefs", "beliefs": H * n_traj, "bytes": nbytes})
    budget.reserve(nbytes, "the sampled beliefs")
    return sample_beliefs(P, H, n_traj, opts.weights, opts.own_belief_probability, gen)
