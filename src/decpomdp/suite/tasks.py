"""What one cell of the suite runs: one method on one problem at one criterion (SPEC 11).

Every function here takes a :class:`SuiteTask` and returns the cell's measured keys
(``value``, its CI where sampled, the budget, the work); the runner adds who, where and
when. Sampled rows are the protocol's (SPEC 6): ``trials`` independent trials from the
suite's seed, each tested once on its own testing stream, so the ``paper`` row of
``paper-grid`` at the paper's criterion is Table 1's learned row, digit for digit.
Learners learn at the criterion's discount, or at SPEC 3's 0.95 where it is 1 (a
discount of 1 has no infinite-horizon TD target); they are tested at the criterion's.
Table 1 (:mod:`decpomdp.suite.table1`) runs these methods in its own process:
:func:`run_method`, :func:`learned` and :func:`planned`. :func:`register_kind` adds a kind
of one's own (a registered planner, or any function of a :class:`SuiteTask`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from decpomdp.errors import ConfigError, DecPOMDPError
from decpomdp.planning.registry import PLANNERS
from decpomdp.statistics import Summary
from decpomdp.suite import spec

__all__ = ["SuiteTask", "run_suite_cell", "run_method", "learned", "planned", "skip_reason",
           "learn_discount", "controller_work", "memory_estimate", "DECENTRALIZED",
           "register_kind", "unregister_kind"]

#: The kinds whose policies agents that see only their own observations can run: the
#: learners' and every planner's that the registry calls decentralized (and the
#: registered kinds that say so, :func:`register_kind`).
DECENTRALIZED = ({"random", "init", "learner", "factored", "ctde", "marl"}
                 | {p.name for p in PLANNERS.values() if p.decentralized})
#: The discount learners learn at where the criterion's is 1 (SPEC 3).
LEARN_DISCOUNT = 0.95
#: Size of the linear system of a controller row's work unit: one evaluation of a 2-node
#: controller pair on an 81-state model (the grid) solves ``2**2 * 81`` equations.
_UNIT_SYSTEM = 2**2 * 81


@dataclass(frozen=True)
class SuiteTask:
    """What a worker needs to run one cell (picklable).

    Attributes
    ----------
    problem : the problem's name (for :func:`decpomdp.load`).
    criterion, horizon, discount : the criterion's name, ``H`` and ``gamma``.
    method, kind, options : the row's name, its kind and options (spec.KINDS).
    trials : trials (learners) or test runs (random, init) of a sampled row.
    seed : the suite's seed.
    time_limit, memory_limit : the cell's safety stops (``None``: the planner's defaults).
    threads, label : CPU threads it may use; the cell in words.
    store : a folder where learned policies are kept for the cells that learn the same
        trials (the criteria whose learners learn at one discount), ``""``: none.
    heavy : the cell's model is large (:func:`memory_estimate`): the runner runs it alone,
        and the worker drops its cached models afterwards.
    model_discount : the discount the problem is loaded at (``None``: its own; Table 1
        loads its problems at the protocol's).
    """

    problem: str
    criterion: str
    horizon: int
    discount: float
    method: str
    kind: str
    options: dict[str, Any]
    trials: int
    seed: int
    time_limit: float | None
    memory_limit: int | None
    threads: int = 1
    label: str = ""
    store: str = ""
    heavy: bool = False
    model_discount: float | None = None


def memory_estimate(model) -> int:
    """Bytes a cell on ``model`` may hold at its peak, from the sizes alone: three times the
    flat transition array (its copy while it is frozen, the simulator's and the planners'
    per-action working arrays; measured 10.0 GB for twoCorridors_2's learner, whose joint
    ``T`` is 3.1 GB)."""
    if hasattr(model, "flat_nbytes"):
        return 3 * int(model.flat_nbytes())
    return 3 * 8 * math.prod(model.n_actions) * int(model.n_states) ** 2


def _release() -> None:
    """Drop every model this worker holds (the suite's caches and the planners')."""
    import gc

    from decpomdp.planning import clear_caches

    _model.cache_clear()
    _flat.cache_clear()
    clear_caches()
    gc.collect()


def controller_work(limit: int, n_nodes: int, n_states: int) -> int:
    """Evaluations of ``n_nodes``-node controllers on ``n_states`` states that ``limit``
    units buy (a ``controllers`` row's ``work_limit``): an evaluation solves ``N**2 S``
    equations, at a cost cubic in their number, so ``limit // ceil((N**2 S / 324)**3)``
    (at least 1)."""
    scale = math.ceil((n_nodes**2 * n_states / _UNIT_SYSTEM) ** 3)
    return max(1, int(limit) // max(1, scale))


def learn_discount(discount: float) -> float:
    """The discount a learner learns at for a criterion of discount ``discount``."""
    return float(discount) if discount < 1.0 else LEARN_DISCOUNT


@functools.lru_cache(maxsize=4)
def _model(name: str, discount: float | None = None):
    from decpomdp.problems import load

    return load(name, discount=discount)


@functools.lru_cache(maxsize=4)
def _flat(name: str, discount: float | None = None):
    return _model(name, discount).flatten()


def _model_of(task: SuiteTask):
    return _model(task.problem, task.model_discount)


def _flat_of(task: SuiteTask):
    return _flat(task.problem, task.model_discount)


def skip_reason(model, kind: str, options: dict[str, Any], horizon: int,
                discount: float) -> str | None:
    """Why row ``kind`` with ``options`` cannot run on ``model`` at ``(horizon, discount)``,
    or ``None`` when it can. Decided from sizes alone, before anything runs."""
    if "max_horizon" in options and horizon > options["max_horizon"]:
        return f"horizon {horizon} is beyond this row's max_horizon {options['max_horizon']}"
    if "min_horizon" in options and horizon < options["min_horizon"]:
        return f"horizon {horizon} is below this row's min_horizon {options['min_horizon']}"
    if kind == "factored":
        if not all(hasattr(model, a) for a in ("cells", "local_R", "neighbours")):
            return "the factored learner needs local and pairwise reward pieces (robot-grid)"
        if discount >= 1.0:
            return "the factored learner's test score is discounted (gamma < 1)"
    if kind == "marl":
        return _marl_skip(model, options)
    if kind in PLANNERS:
        return PLANNERS[kind].applicable(model, (horizon, discount), options)
    return None


def _marl_skip(model, options: dict[str, Any]) -> str | None:
    from decpomdp.marl import MAX_STATES, refuses

    return refuses(model, int(options.get("max_states", MAX_STATES)))


def run_suite_cell(task: SuiteTask) -> dict[str, Any]:
    """Run one cell; returns its measured keys (see the module docstring), or
    ``{"status": "error", "reason": ...}`` when the library refuses the cell with a
    :class:`~decpomdp.errors.DecPOMDPError` (a memory budget it would exceed, say)."""
    from decpomdp.engine.cells import set_threads

    set_threads(task.threads)
    runner = _method(task)
    try:
        return runner(task)
    except DecPOMDPError as error:
        # the library refused (a memory budget, an argument this model cannot take): the
        # cell's record says so, and the run goes on; any other exception is a bug and stops it
        return {"status": "error", "reason": f"{type(error).__name__}: {error}", "value": None}
    finally:
        if task.heavy:
            _release()


def _method(task: SuiteTask):
    runner = _SAMPLED.get(task.kind) or _PLANNED.get(task.kind) or _REGISTERED.get(task.kind)
    if runner is None:
        raise ConfigError(f"cell {task.label}: unknown kind {task.kind!r} (a kind that "
                          "register_kind added exists in the process that added it only: run "
                          "such a suite on a backend that runs its cells in that process)")
    return runner


def run_method(task: SuiteTask) -> dict[str, Any]:
    """The measured keys of ``task``'s method, run here as it is (the threads left as they
    are, a :class:`~decpomdp.errors.DecPOMDPError` raised): Table 1's reference rows."""
    return _method(task)(task)


def _sampled(scores: np.ndarray, **extra: Any) -> dict[str, Any]:
    summary = Summary.of(np.asarray(scores, dtype=np.float64).ravel())
    return {"value": summary.mean, "stderr": summary.stderr, "ci95": list(summary.ci95),
            "n": summary.n, "sampled": True, **extra}


def _learner_config(task: SuiteTask):
    from decpomdp.learning import get_preset

    preset = get_preset(task.options.get("preset", "paper"))
    config = dataclasses.replace(preset.config, **task.options.get("config", {}))
    config = dataclasses.replace(config, discount=learn_discount(task.discount))
    steps = task.options.get("steps", preset.steps if preset.steps is not None else 10_000)
    return config, int(steps)


def _one_policy(task: SuiteTask) -> bool:
    """The ``one-policy`` reading (SPEC 6): one learned policy tested ``trials`` times."""
    return task.options.get("reading", "trials") == "one-policy"


def _learn_trials(task: SuiteTask) -> int:
    return 1 if _one_policy(task) else task.trials


def _evaluate(task: SuiteTask, result) -> np.ndarray:
    from decpomdp.evaluation import evaluate

    episodes = task.trials if _one_policy(task) else 1
    return np.asarray(evaluate(
        _model_of(task), result, test_steps=task.horizon, episodes=episodes,
        greedy=bool(task.options.get("greedy", False)), discount=task.discount)).ravel()


def _random(task: SuiteTask) -> dict[str, Any]:
    from decpomdp.learning import LearnerConfig, learn

    config = LearnerConfig(**{**task.options.get("config", {}), "init": "zero",
                              "discount": learn_discount(task.discount)})
    result = learn(_model_of(task), config=config, steps=0, trials=_learn_trials(task),
                   seed=task.seed)
    return _sampled(_evaluate(task, result), steps_per_trial=0)


def _init(task: SuiteTask) -> dict[str, Any]:
    from decpomdp.learning import learn

    config, _ = _learner_config(task)
    result = learn(_model_of(task), config=config, steps=0, trials=_learn_trials(task),
                   seed=task.seed)
    return _sampled(_evaluate(task, result), steps_per_trial=0,
                    learner=_config_dict(config))


def learned(task: SuiteTask, *, record_rewards: bool = False, progress: bool = False):
    """A ``learner`` row's learners, trained and tested: ``(LearnResult, test scores,
    seconds the tests took)``. ``record_rewards``: keep every learning step's reward (the
    learning curves); ``progress``: a progress bar."""
    from decpomdp.learning import learn

    config, steps = _learner_config(task)
    result = _shared(task, config, steps, lambda: learn(
        _model_of(task), config=config, steps=steps, trials=_learn_trials(task),
        seed=task.seed, record_rewards=record_rewards, progress=progress))
    tick = time.perf_counter()
    scores = _evaluate(task, result)
    return result, scores, time.perf_counter() - tick


def _learner(task: SuiteTask) -> dict[str, Any]:
    config, steps = _learner_config(task)
    start = time.perf_counter()
    result, scores, tested = learned(task)
    learned_seconds = time.perf_counter() - start - tested
    return _sampled(scores, steps_per_trial=steps,
                    learner=_config_dict(config), learn_seconds=learned_seconds,
                    diagnostics={"wolf_wins": int(np.sum(result.wins)),
                                 "wolf_losses": int(np.sum(result.losses)),
                                 "impossible_observations": int(np.sum(result.impossible))})


def _shared(task: SuiteTask, config, steps: int, compute):
    """``compute()``'s LearnResult, learned once per (model, config, steps, trials, seed):
    the first cell to need it learns and saves it under ``task.store`` while holding a lock,
    the others wait and load it (the file holds every array exactly, so the scores are the
    same either way)."""
    if not task.store:
        return compute()
    import fcntl
    import hashlib
    import json
    from pathlib import Path

    from decpomdp.learning import LearnResult

    model = _model_of(task)
    identity = json.dumps({"model": model.content_hash(), "config": _config_dict(config),
                           "steps": steps, "trials": task.trials, "seed": task.seed},
                          sort_keys=True)
    name = hashlib.sha256(identity.encode()).hexdigest()[:24]
    store = Path(task.store)
    store.mkdir(parents=True, exist_ok=True)
    path = store / f"{name}.npz"
    with open(store / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if path.exists():
            try:
                return LearnResult.load(path, model)
            except (OSError, ValueError, KeyError):
                pass  # a damaged file: learn again
        result = compute()
        result.save(path)
        return result


def _factored(task: SuiteTask) -> dict[str, Any]:
    from decpomdp.learning.factored import FactoredConfig, learn_factored

    config = FactoredConfig(**{**task.options.get("config", {}),
                               "discount": learn_discount(task.discount)})
    steps = int(task.options.get("steps", 10_000))
    result = learn_factored(_model_of(task), config, steps=steps, trials=task.trials,
                            seed=task.seed, test_steps=task.horizon)
    return _sampled(result.scores, steps_per_trial=steps, learner=config.to_dict())


def _ctde(task: SuiteTask) -> dict[str, Any]:
    """The ctde learner (docs/ctde.md): ``trials`` trials of ``steps`` steps (default
    ``DEFAULT_STEPS``), each tested once for the criterion's horizon."""
    from decpomdp.learning.ctde import CtdeConfig, learn_ctde
    from decpomdp.learning.ctde.config import DEFAULT_STEPS

    config = CtdeConfig().replace(**{**task.options.get("config", {}),
                                     "discount": learn_discount(task.discount)})
    steps = int(task.options.get("steps", DEFAULT_STEPS))
    chunk = 2**31 if task.memory_limit is None else min(2**31, int(task.memory_limit))
    result = learn_ctde(_model_of(task), config, steps=steps, trials=task.trials,
                        seed=task.seed, test_steps=task.horizon, memory_limit=chunk,
                        keep_limit=0)
    return _sampled(result.scores, steps_per_trial=steps, learner=config.to_dict())


def _config_dict(config) -> dict[str, Any]:
    return {f.name: getattr(config, f.name) for f in dataclasses.fields(config)}


def _marl(task: SuiteTask) -> dict[str, Any]:
    """``seeds`` BenchMARL runs of ``frames`` environment steps each (seed ``j``: child ``j``
    of the suite's seed, whose child 0 seeds BenchMARL and child 1 the test runs), each
    policy tested on ``ceil(trials / seeds)`` runs of the criterion's horizon; the value is
    the mean of every test run (its CI is over test runs, given the trained policies)."""
    from decpomdp._rng import resolve_rng, spawn_seeds
    from decpomdp.evaluation import evaluate
    from decpomdp.marl import train

    seeds = int(task.options.get("seeds", 3))
    frames = int(task.options.get("frames", 1_000_000))
    runs = -(-task.trials // seeds)
    settings = {"experiment": task.options.get("experiment", {}),
                "algorithm": task.options.get("algorithm_config", {}),
                "model": task.options.get("model", {})}
    model = _model_of(task)
    scores, per_seed, trained, seconds, result = [], [], [], 0.0, None
    for child in spawn_seeds(task.seed, seeds):
        train_seed, test_seed = spawn_seeds(child, 2)
        result = train(model, task.options.get("algorithm", task.method), frames=frames,
                       horizon=task.horizon, discount=learn_discount(task.discount),
                       seed=int(train_seed.generate_state(1)[0]), settings=settings,
                       greedy=bool(task.options.get("greedy", False)),
                       # the replay buffer may take half of the cell's memory limit
                       memory_limit=(task.memory_limit or 2**33) // 2)
        s = np.asarray(evaluate(model, result.policy, test_steps=task.horizon, episodes=runs,
                                discount=task.discount, seed=resolve_rng(test_seed))).ravel()
        scores.append(s)
        per_seed.append(float(s.mean()))
        trained.append(result.frames)
        seconds += result.seconds
    assert result is not None
    return _sampled(np.concatenate(scores), steps_per_trial=frames, seeds=seeds,
                    test_runs_per_policy=runs, per_seed=per_seed, frames_trained=trained,
                    learn_seconds=seconds, algorithm=result.algorithm,
                    library=result.library, marl_settings=result.settings)


_SAMPLED = {"random": _random, "init": _init, "learner": _learner, "factored": _factored,
            "ctde": _ctde, "marl": _marl}

#: Suite options that are the suite's, not the planner's.
_ROW_OPTIONS = ("work_limit", "max_horizon", "min_horizon", "max_tree_nodes", "min_observations",
                "max_system", "max_combinations")


def _plan(task: SuiteTask, horizon: int, work_limit: int | None, time_limit: float | None):
    from decpomdp.planning import plan

    options = {k: v for k, v in task.options.items() if k not in _ROW_OPTIONS}
    return plan(_flat_of(task), horizon, task.kind, discount=task.discount,
                seed=task.seed, work_limit=work_limit, time_limit=time_limit,
                memory_limit=task.memory_limit, **options)


def _planned(result) -> dict[str, Any]:
    upper = float(result.upper)
    return {"value": float(result.value), "upper": None if math.isnan(upper) else upper,
            "optimal": bool(result.optimal), "budget": result.budget,
            "complete": bool(result.complete), "work": int(result.work),
            "work_unit": result.work_unit, "sampled": False,
            "settings": {k: v for k, v in result.settings.items()
                         if isinstance(v, (int, float, str, bool, type(None)))}}


def planned(task: SuiteTask):
    """A planner row's :class:`~decpomdp.planning.PlanResult` at the criterion's horizon
    (a ``controllers`` row's ``work_limit`` in units of :func:`controller_work`)."""
    work = task.options.get("work_limit")
    if task.kind == "controllers" and work is not None:
        # as in Table 1's planner row: units of a 2-node evaluation on 81 states
        work = controller_work(work, int(task.options.get("n_nodes", 2)),
                               _flat_of(task).n_states)
    return _plan(task, task.horizon, work, task.time_limit)


def _planner(task: SuiteTask) -> dict[str, Any]:
    out = _planned(planned(task))
    if task.kind == "bound":
        out["lower"] = out["value"]
    return out


def _exact(task: SuiteTask) -> dict[str, Any]:
    """GMAA*-ICE at horizons 1, 2, ... up to the criterion's, on one work budget: the
    longest horizon proven, each proven value, and the value at ``H`` if it got there."""
    limit = task.options.get("work_limit")
    spent, start = 0, time.perf_counter()
    proven: list[list[float]] = []
    result = None
    for h in range(1, task.horizon + 1):
        left = None if limit is None else limit - spent
        if left is not None and left <= 0:
            break
        result = _plan(task, h, left, max(1e-3, task.time_limit - (time.perf_counter() - start)))
        spent += int(result.work)
        if not result.optimal:
            break
        proven.append([h, float(result.value)])
    assert result is not None
    reached = int(result.horizon) == task.horizon
    out = _planned(result) if reached else {
        "value": None, "upper": None, "optimal": False, "budget": result.budget,
        "complete": bool(result.complete), "sampled": False, "work_unit": result.work_unit,
        "settings": {}}
    out["work"] = spent
    out["longest_proven"] = int(proven[-1][0]) if proven else 0
    out["proven"] = proven
    if not reached:
        out["note"] = (f"proven to horizon {out['longest_proven']} within the budget; "
                       f"horizon {task.horizon} not reached")
    return out


_PLANNED = {"exact": _exact, "fbhsvi": _planner,
            "jesp": _planner, "periodic": _planner, "mbdp": _planner, "controllers": _planner,
            "bound": _planner, "mmdp": _planner}

#: The kinds :func:`register_kind` added: kind -> run(task) -> measured keys.
_REGISTERED: dict[str, Callable[[SuiteTask], dict[str, Any]]] = {}
_KIND_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


def register_kind(name: str, run: Callable[[SuiteTask], dict[str, Any]] | None = None, *,
                  options: Mapping[str, str] | None = None, sampled: bool = False,
                  decentralized: bool | None = None) -> None:
    """Make ``name`` a method kind that suite files may use (``kind = "name"``).

    The kind lasts as long as the process that registered it: the ``local`` backend's
    workers are fresh processes, so a suite with such a kind runs on a backend that runs
    cells in this process (docs/extending.md shows one).

    Parameters
    ----------
    name : the kind; letters, digits, ``_``, ``-`` and ``.``, not a kind already.
    run : ``run(task) -> dict``: the cell's measured keys (at least ``value``; a sampled
        kind's also ``stderr``, ``ci95``, ``n`` and ``sampled: True``, a planner's
        ``upper``, ``budget``, ``work``, ``work_unit``), given the :class:`SuiteTask`.
        ``None``: ``name`` is a planner that
        :func:`~decpomdp.planning.register_planner` added, and its rows run as every
        planner row does (:func:`planned` at the criterion, under the row's
        ``work_limit``).
    options : the options a row of this kind may give, each with one line of what it
        must be. The suite checks ``work_limit``, ``max_horizon`` and ``min_horizon`` (its
        own: a row skips horizons outside them); the others go to the kind unchecked.
        Default for a planner: those three and the planner's own keyword options.
    sampled : the row's value is a mean of test runs (its cells then get ``trials``).
    decentralized : agents that see only their own observations can run its policies
        (default: the planner's claim, else True).
    """
    where = f"register_kind {name!r}"
    if not isinstance(name, str) or not _KIND_NAME.fullmatch(name):
        raise ConfigError(f"register_kind: name must be letters, digits, '_', '-' or '.', "
                          f"starting with a letter or digit; got {name!r}")
    if name in spec.KINDS:
        built_in = name not in spec.REGISTERED_KINDS
        raise ConfigError(f"{where}: " + ("a built-in kind; choose another name" if built_in
                          else f"already registered; unregister_kind({name!r}) first"))
    if run is None:
        if name not in PLANNERS:
            raise ConfigError(f"{where}: no run function given, and no planner of that name "
                              "is registered (register_planner first, or give run)")
        if sampled:
            raise ConfigError(f"{where}: a planner's rows are not sampled")
        planner = PLANNERS[name]
        if options is None:
            helps = {o.name: o.help for o in planner.options}
            options = {"work_limit": "an integer >= 1",
                       "max_horizon": "an integer >= 1 (skip longer horizons)",
                       "min_horizon": "an integer >= 1 (skip shorter horizons)",
                       **{o: helps.get(o, f"an option of the planner {name!r}")
                          for o in getattr(planner.function, "options", ())}}
        if decentralized is None:
            decentralized = planner.decentralized
        run = _planner
    elif not callable(run):
        raise ConfigError(f"{where}: run must be a function run(task) -> measured keys, got "
                          f"{type(run).__name__}")
    options = dict(options or {})
    for key, what in options.items():
        if not isinstance(key, str) or not isinstance(what, str) or key in ("kind",
                                                                            "problems"):
            raise ConfigError(f"{where}: options maps option names (not kind or problems) "
                              f"to what each must be, in words; got {key!r}: {what!r}")
    for flag, value in (("sampled", sampled), ("decentralized", decentralized)):
        if value is not None and not isinstance(value, bool):
            raise ConfigError(f"{where}: {flag} must be True or False, got {value!r}")
    spec.KINDS[name] = options
    spec.REGISTERED_KINDS.add(name)
    if sampled:
        spec.SAMPLED_KINDS.add(name)
    if decentralized is None or decentralized:
        DECENTRALIZED.add(name)
    _REGISTERED[name] = run


def unregister_kind(name: str) -> None:
    """Take the kind ``name`` that :func:`register_kind` added out of the suite's table
    (the built-in kinds stay)."""
    if name not in spec.REGISTERED_KINDS:
        what = "a built-in kind" if name in spec.KINDS else "not a registered kind"
        raise ConfigError(f"unregister_kind: {name!r} is {what}")
    spec.REGISTERED_KINDS.discard(name)
    spec.SAMPLED_KINDS.discard(name)
    DECENTRALIZED.discard(name)
    del spec.KINDS[name], _REGISTERED[name]
