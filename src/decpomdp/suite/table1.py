"""Table 1 of the paper (paper §4; SPEC 6): the suite's methods on its two problems.

A *trial* is a fresh learner with its own seed that learns for ``steps`` steps; its
policies are then frozen and tested once for ``test_steps`` steps from a start state
drawn from ``b0`` (beliefs restarted at ``b0``, still updated). Its score is
``sum_{t<test_steps} gamma^t r_t``. Table 1 is the mean over ``trials`` independent
trials per problem, beside reference rows measured on the same score with the same
number of test runs and the same seeds. Each row is a suite method
(:mod:`decpomdp.suite.tasks`) at the criterion ``(test_steps, discount)``:

- the learned row: a ``learner`` row with the reproduction's learner settings;
- ``init_only``: an ``init`` row (the untrained optimistic initialisation, 0 steps);
- ``random``: a ``random`` row (uniform random policies, ``theta = 0``);
- ``mmdp_bound``: the fully observable, centralized optimum of the score (exact, by
  backward induction on the model as given; an upper bound), also simulated
  (:func:`decpomdp.simulate.run_state_policy`);
- ``pomdp_lower``, ``pomdp_upper``: a ``bound`` row (the centralized POMDP bound: all
  agents share their observations; an upper bound on every decentralized policy,
  tighter than the MMDP), bracketed by point-based lower and upper bounds;
- ``decentralized_upper``: an ``fbhsvi`` row's upper bound at ``b0``;
- ``planner``: the best of an ``mbdp`` row and ``controllers`` rows of each size: the
  exact score of the best decentralized policy the library's planners find.

Every reference row is a cell of the result cache (:mod:`decpomdp._cache`), keyed by
what its method depends on (the model's content, the criterion, the method's options,
trials and seed), so a second run pays only for learning; a row that a safety stop
(time, memory) ended depends on the machine and is not kept.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from decpomdp._cache import ResultCache
from decpomdp.budget import is_complete
from decpomdp.evaluation.report import PAPER_VALUES, ProblemRow, ProtocolConfig, Reproduction
from decpomdp.evaluation.statistics import Summary
from decpomdp.learning import LearnerConfig, LearnResult
from decpomdp.suite.tasks import SuiteTask, learned, planned, run_method

__all__ = ["table1_task", "reference_rows", "run_problem", "sample_run", "reproduce",
           "learner_options", "BOUND_MEMORY"]

#: The memory limit of the two bounds' rows (the planners' rows run on their defaults).
BOUND_MEMORY = 4 * 2**30
#: The MMDP simulation's own stream: child ``"mmdp"`` of the run's seed.
_MMDP_STREAM = 0x6D6D6470


def learner_options(learner: LearnerConfig, config: ProtocolConfig) -> dict[str, Any]:
    """The options of the sampled rows (learner, init, random) for ``learner``: its every
    field, and the protocol's reading and test actions."""
    return {"config": dataclasses.asdict(learner), "reading": config.reading,
            "greedy": config.greedy}


def table1_task(problem: str, config: ProtocolConfig, kind: str, options: dict[str, Any], *,
                trials: int = 0, time_limit: float | None = None,
                memory_limit: int | None = None) -> SuiteTask:
    """Method ``kind`` with ``options`` on ``problem`` (loaded at the protocol's discount)
    at Table 1's criterion."""
    return SuiteTask(problem, "table1", config.test_steps, config.discount, kind, kind,
                     options, trials, config.seed, time_limit, memory_limit,
                     label=f"{problem} table1 {kind}", model_discount=config.discount)


def _identity(model, config: ProtocolConfig, method: str, options: dict[str, Any],
              trials: int) -> dict[str, Any]:
    """What a reference cell depends on: the model's content, the criterion, the method."""
    return {"model": model.name, "content_hash": model.content_hash(),
            "horizon": config.test_steps, "discount": config.discount, "method": method,
            "options": options, "trials": trials, "seed": config.seed}


def _complete(value: Any) -> bool:
    """Whether no safety stop (time, memory) ended a planner cell behind ``value``."""
    return is_complete((value or {}).get("budget"))


def _planner_keys(result) -> dict[str, Any]:
    """The keys of one tried planner in ``planner_detail``: its score and budget."""
    return {"score": float(result.value), "seconds": float(result.seconds),
            "budget": result.budget, "complete": result.complete, "work": int(result.work),
            "work_unit": result.work_unit}


def _bound(task: SuiteTask) -> dict[str, Any]:
    result = planned(task)
    detail = result.to_dict()
    return {"budget": result.budget, "pomdp_lower": float(result.value),
            "pomdp_upper": float(result.upper),
            "pomdp_detail": {k: detail[k] for k in detail if k not in ("lower", "upper")}}


def _decentralized(task: SuiteTask) -> dict[str, Any]:
    result = planned(task)
    return {"budget": result.budget, "decentralized_upper": float(result.upper),
            "decentralized_detail": {
                "method": "fbhsvi", "value": float(result.value),
                "heuristic": result.settings.get("heuristic"), **_planner_keys(result)}}


def _mbdp(task: SuiteTask) -> dict[str, Any]:
    result = planned(task)
    return {"method": "mbdp", "max_trees": int(task.options["max_trees"]),
            **_planner_keys(result)}


def _controllers(task: SuiteTask) -> dict[str, Any]:
    result = planned(task)
    return {"method": "controllers", "n_nodes": int(task.options["n_nodes"]),
            "infinite_horizon_value": float(result.settings["infinite_horizon_value"]),
            "restarts": int(result.settings["restarts"]), **_planner_keys(result)}


def _mmdp(model, config: ProtocolConfig) -> dict[str, Any]:
    """The MMDP optimum of the score, by backward induction on ``model`` as given (a
    transition-independent model factor by factor), and its policy simulated ``trials``
    times on a stream of its own."""
    from decpomdp.planning import solve_mmdp_finite
    from decpomdp.simulate import run_state_policy

    solution = solve_mmdp_finite(model, config.test_steps, config.discount)
    scores = run_state_policy(model, solution.policy, discount=config.discount,
                              runs=config.trials,
                              rng=np.random.SeedSequence([config.seed, _MMDP_STREAM]))
    return {"mmdp_bound": solution.value, "mmdp_simulated": Summary.of(scores).to_dict()}


def reference_rows(
    model,
    config: ProtocolConfig,
    learner: LearnerConfig,
    cache: ResultCache | None = None,
    say: Callable[[str], None] | None = None,
    problem: str | None = None,
) -> dict[str, Any]:
    """Table 1's reference rows for ``model`` (loaded at the protocol's discount; the
    methods load it again as ``problem``, default its name), each cell computed once per
    model and settings.

    Returns a dict with ``init_only``, ``random`` and ``mmdp_simulated``
    (:class:`Summary`), ``mmdp_bound`` (float), ``pomdp_lower``, ``pomdp_upper`` and
    ``pomdp_detail`` (the centralized POMDP bound,
    :func:`~decpomdp.planning.relaxations.pomdp.pomdp_bound`), ``decentralized_upper`` and
    ``decentralized_detail`` (FB-HSVI's upper bound at ``b0``,
    :func:`~decpomdp.planning.occupancy.search.fbhsvi`), ``planner`` and
    ``planner_detail``. ``cache`` (default: the user's cache folder) keeps each cell;
    ``say`` is called with a line naming each row as it is computed.
    """
    cache = cache if cache is not None else ResultCache()
    say = say or (lambda msg: None)
    name = model.name
    problem = problem or name

    def cell(task: SuiteTask, compute: Callable[[SuiteTask], Any], said: list[str],
             complete: Callable[[Any], bool] | None = None) -> Any:
        def run() -> Any:
            while said:  # the row's line, before the first of its cells computed
                say(said.pop())
            return compute(task)

        identity = _identity(model, config, task.kind, task.options, task.trials)
        return cache.get_or_compute(task.kind, identity, run, complete)

    def sampled(task: SuiteTask, said: list[str]) -> Summary:
        record = cell(task, run_method, said)
        return Summary(mean=record["value"], stderr=record["stderr"], n=record["n"])

    untrained = [f"{name}: untrained and uniform random policies"]
    options = learner_options(learner, config)
    rows: dict[str, Any] = {
        "init_only": sampled(table1_task(problem, config, "init", options,
                                         trials=config.trials), untrained),
        "random": sampled(table1_task(problem, config, "random", options,
                                      trials=config.trials), untrained),
    }
    def mmdp_row() -> dict[str, Any]:
        say(f"{name}: MMDP bound")
        return _mmdp(model, config)

    mmdp = cache.get_or_compute("mmdp-simulated", _identity(model, config, "mmdp-simulated",
                                                            {}, config.trials), mmdp_row)
    rows["mmdp_bound"] = mmdp["mmdp_bound"]
    rows["mmdp_simulated"] = Summary(**{k: mmdp["mmdp_simulated"][k]
                                        for k in ("mean", "stderr", "n")})

    rows |= {"pomdp_lower": None, "pomdp_upper": None, "pomdp_detail": None}
    if config.bound_time_limit > 0:
        task = table1_task(problem, config, "bound", {"work_limit": config.bound_work_limit},
                           time_limit=config.bound_time_limit, memory_limit=BOUND_MEMORY)
        found = cell(task, _bound, [f"{name}: centralized POMDP bound "
                                    f"({config.bound_work_limit} point backups at most)"],
                     _complete)
        rows |= {k: found[k] for k in ("pomdp_lower", "pomdp_upper", "pomdp_detail")}

    rows |= {"decentralized_upper": None, "decentralized_detail": None}
    if config.decentralized_bound_work_limit > 0 and config.bound_time_limit > 0:
        task = table1_task(problem, config, "fbhsvi",
                           {"work_limit": config.decentralized_bound_work_limit},
                           time_limit=config.bound_time_limit, memory_limit=BOUND_MEMORY)
        found = cell(task, _decentralized, [
            f"{name}: decentralized upper bound (FB-HSVI, "
            f"{config.decentralized_bound_work_limit} BG solutions at most)"], _complete)
        rows |= {k: found[k] for k in ("decentralized_upper", "decentralized_detail")}

    rows["planner"], rows["planner_detail"] = _planner_row(problem, model, config, cell)
    return rows


def _planner_row(problem: str, model, config: ProtocolConfig,
                 cell: Callable[..., Any]) -> tuple[float | None, dict | None]:
    """The best decentralized policy the planners find for the ``test_steps``-step score.

    Tried: MBDP at horizon ``test_steps`` with ``mbdp_max_trees`` trees (deterministic for
    its settings and seed), and stochastic finite-state controllers of each size in
    ``planner_sizes`` (``planner_work_limit`` units each,
    :func:`~decpomdp.suite.tasks.controller_work`, random restarts seeded by the run's
    seed, ``planner_time_limit`` seconds as a safety stop). Every value is the exact
    ``test_steps``-step score of the policy found, so the row is an achievable
    decentralized value: a lower bound on the best one. (JESP is not tried: its policy
    trees at horizon 50 would need ``|Z^k|^49`` entries per agent.)
    """
    said = []
    if config.mbdp_max_trees or config.sizes():
        said = [f"{model.name}: decentralized planners (MBDP with {config.mbdp_max_trees} "
                f"trees, controllers of sizes {config.planner_sizes or 'none'})"]
    tried = []
    if config.mbdp_max_trees > 0:
        task = table1_task(problem, config, "mbdp", {"max_trees": config.mbdp_max_trees})
        tried.append(cell(task, _mbdp, said, _complete))
    if config.sizes() and model.n_agents == 2:
        for n_nodes in config.sizes():
            task = table1_task(problem, config, "controllers",
                               {"n_nodes": n_nodes, "work_limit": config.planner_work_limit},
                               time_limit=config.planner_time_limit)
            tried.append(cell(task, _controllers, said, _complete))
    if not tried:
        return None, None
    best = dict(max(tried, key=lambda r: r["score"]))  # a record of its own, beside tried's
    names = {"mbdp": f"MBDP ({best.get('max_trees')} trees)",
             "controllers": f"stochastic finite-state controllers ({best.get('n_nodes')} nodes)"}
    return best["score"], {"method": names[best["method"]], "best": best, "tried": tried}


def run_problem(
    problem: str,
    config: ProtocolConfig | None = None,
    learner: LearnerConfig | None = None,
    progress: bool = False,
    cache: ResultCache | None = None,
    say: Callable[[str], None] | None = None,
) -> ProblemRow:
    """Table 1's line for ``problem`` (a name :func:`decpomdp.load` takes): the learned row
    and every reference row (``config``: default ``ProtocolConfig()``, the paper's).

    ``cache``: where the reference rows are kept (default: the user's cache folder;
    ``ResultCache(enabled=False)`` recomputes them). ``say``: called with a line naming
    each reference row as it is computed.
    """
    from decpomdp.problems import load

    start = time.perf_counter()
    config = config or ProtocolConfig()
    model = load(problem, discount=config.discount).with_discount(config.discount)
    learner = dataclasses.replace(learner or LearnerConfig(), discount=config.discount)
    task = table1_task(problem, config, "learner",
                       {**learner_options(learner, config), "steps": config.steps},
                       trials=config.trials)
    result, scores, evaluate_seconds = learned(task, record_rewards=config.record_curves,
                                               progress=progress)
    tick = time.perf_counter()
    refs = reference_rows(model, config, learner, cache, say, problem)
    reference_seconds = time.perf_counter() - tick
    return ProblemRow(
        problem=problem,
        paper=PAPER_VALUES.get(problem),
        learned=Summary.of(scores),
        **refs,
        scores=scores,
        curve=result.rewards,
        sample_run=sample_run(model, result, config),
        diagnostics={
            "wolf_wins": int(np.sum(result.wins)),
            "wolf_losses": int(np.sum(result.losses)),
            "impossible_observations": int(np.sum(result.impossible)),
            "learn_seconds": float(result.seconds),
            "evaluate_seconds": evaluate_seconds,
            "reference_seconds": reference_seconds,
        },
        seconds=time.perf_counter() - start,
    )


def sample_run(model, result: LearnResult, config: ProtocolConfig) -> np.ndarray:
    """Per-step rewards ``(test_steps,)`` of the first trial's test run (the paper's Figure 3).

    A test run of ``t`` steps uses the first ``1 + t (n + 2)`` uniforms of the
    trial's testing stream (:mod:`decpomdp.evaluation.policies`), so the runs of
    length ``1 .. test_steps`` are prefixes of one run: ``r_t`` is the increment
    of the score from ``t`` to ``t + 1`` steps, divided by ``gamma^t``.
    """
    from decpomdp.evaluation import evaluate

    first = dataclasses.replace(
        result,
        trials=1,
        theta=result.theta[:1],
        theta_bar=result.theta_bar[:1],
        v=result.v[:1],
        w=result.w[:1],
        rewards=None,
        wins=result.wins[:1],
        losses=result.losses[:1],
        impossible=result.impossible[:1],
    )
    totals = [0.0] + [
        float(evaluate(model, first, test_steps=t, greedy=config.greedy)[0, 0])
        for t in range(1, config.test_steps + 1)
    ]
    return np.diff(totals) / config.discount ** np.arange(config.test_steps)


def reproduce(
    config: ProtocolConfig | None = None,
    learner: LearnerConfig | None = None,
    problems: Sequence[str] = ("paper-grid", "dectiger"),
    progress: bool = False,
    on_row: Callable[[ProblemRow], None] | None = None,
    cache: ResultCache | None = None,
    say: Callable[[str], None] | None = None,
) -> Reproduction:
    """Table 1 of the paper (SPEC 6) for ``problems``; ``cache``, ``say``: as in
    :func:`run_problem`; ``on_row`` is called with each row as it is done."""
    start = time.perf_counter()
    config = config or ProtocolConfig()
    learner = learner or LearnerConfig()
    rows = []
    for name in problems:
        row = run_problem(name, config, learner, progress, cache, say)
        rows.append(row)
        if on_row is not None:
            on_row(row)
    return Reproduction(rows, config, learner, time.perf_counter() - start)
