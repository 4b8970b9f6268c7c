"""The planner harness (SPEC 10): the one signature, checks, seed, budget, clock and result.

A planner is written as its algorithm only, a function of a :class:`Run` (the checked
call) and its own keyword options that returns an :class:`Outcome`; :func:`planner` turns
it into the vocabulary's entry point

    ``planner(model, horizon, *, discount=None, seed=0, budget=None, work_limit=None,
    time_limit=None, memory_limit=None, progress=None, **its own options) -> PlanResult``

which checks the model, horizon and discount (:func:`~decpomdp.planning.result.check_problem`,
or the planner's own ``problem`` check), resolves the seed to a Generator and records it
(:func:`~decpomdp.planning.result.seed_record`: one rule for every planner), resolves the
budget (:func:`decpomdp.budget.resolve_budget`), runs the algorithm with single-threaded
BLAS where it asks for it, and builds the :class:`~decpomdp.planning.result.PlanResult`:
the method's name and work unit, the work spent, the wall-clock seconds and
``settings["seed"]``. :meth:`Run.stoppable` is the one way an algorithm lets a budget stop
it where it still holds its best policy: the budget that ended it is recorded on the run
and becomes the result's ``budget``.

>>> from decpomdp.planning.harness import Outcome, planner
>>> from decpomdp.planning.policies.trees import JointPolicy
>>> @planner("listen", "stages")
... def listen(run, *, action: int = 0) -> Outcome:
...     run.budget.spend(run.horizon, "listening")
...     policy = JointPolicy.constant(run.model, run.horizon, (action,) * run.model.n_agents)
...     from decpomdp.planning.policies.evaluate import evaluate_policy
...     return Outcome(policy, evaluate_policy(run.model, policy, run.discount))
>>> import decpomdp
>>> result = listen(decpomdp.load("dectiger"), 2, discount=1.0)
>>> result.method, result.value, result.work, result.work_unit, result.settings
('listen', -4.0, 2, 'stages', {'seed': 0})
"""

from __future__ import annotations

import contextlib
import functools
import inspect
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from decpomdp.budget import Budget, BudgetExceeded, resolve_budget
from decpomdp.errors import ConfigError
from decpomdp.planning._blas import single_threaded_blas
from decpomdp.planning.result import PlanResult, check_problem, resolve_seed
from decpomdp.policy import Policy

__all__ = ["Run", "Outcome", "planner", "VOCABULARY"]

#: The keyword arguments every planner takes (after ``model`` and ``horizon``), with defaults.
VOCABULARY: tuple[tuple[str, Any], ...] = (
    ("discount", None),
    ("seed", 0),
    ("budget", None),
    ("work_limit", None),
    ("time_limit", None),
    ("memory_limit", None),
    ("progress", None),
)

#: ``problem(model, horizon, discount, budget, progress) -> (flat model, H, gamma)``.
ProblemCheck = Callable[[Any, Any, Any, Budget, Any], tuple[Any, Any, float]]


@dataclass
class Run:
    """One planner call, checked: what the algorithm is given.

    Attributes
    ----------
    model : DecPOMDP
        The flat model.
    horizon : int or None
        ``H`` (``None``: the infinite horizon, for planners that allow it).
    discount : float
        ``gamma``.
    rng : numpy.random.Generator
        The call's ``seed`` as a Generator (a Generator given is used as it is).
    seed : int, list, or None
        The seed as the result records it (:func:`~decpomdp.planning.result.seed_record`).
    budget : Budget
        The call's budget; the result's ``work`` is what the algorithm spends of it.
    progress : callable or None
        The caller's progress callback.
    ended : str or None
        The budget that stopped the algorithm inside :meth:`stoppable` (else ``None``),
        with its ``message``.
    """

    model: Any
    horizon: int | None
    discount: float
    rng: np.random.Generator
    seed: Any
    budget: Budget
    progress: Callable[[dict[str, Any]], None] | None = None
    ended: str | None = None
    message: str = ""

    @contextlib.contextmanager
    def stoppable(self, doing: str) -> Iterator[None]:
        """Run the block until a budget stops it: a :class:`BudgetExceeded` (or a stray
        ``MemoryError``, as a memory stop) ends the block, and :attr:`ended` and
        :attr:`message` say which budget and why."""
        try:
            try:
                yield
            except MemoryError as error:
                raise BudgetExceeded("memory", f"out of memory while {doing}: {error}") from None
        except BudgetExceeded as error:
            self.ended, self.message = error.budget, error.message


@dataclass
class Outcome:
    """What an algorithm found; the harness adds the rest of the :class:`PlanResult`.

    Attributes
    ----------
    policy : Policy
        The best policy found.
    value : float
        Its exact value from ``b0``.
    upper : float
        An upper bound on the optimum (``nan``: none).
    optimal : bool
        Whether ``value`` is proven optimal.
    budget : str or None
        The budget that ended the run, when the algorithm caught it itself (``None``: the
        run's :attr:`Run.ended`, which :meth:`Run.stoppable` sets).
    stats, settings : dict
        The result's counters and the options as run (the harness adds ``seed`` to
        ``settings`` and ``budget`` to ``stats`` where they lack them).
    extra : object, optional
        The family's typed extra (:attr:`PlanResult.extra`).
    """

    policy: Policy
    value: float
    upper: float = math.nan
    optimal: bool = False
    budget: str | None = None
    stats: dict[str, Any] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)
    extra: Any = None


def planner(
    method: str,
    work_unit: str,
    *,
    default_work: int | None = None,
    max_discount: float = 1.0,
    allow_infinite: bool = False,
    single_threaded: bool = True,
    problem: ProblemCheck | None = None,
) -> Callable[[Callable[..., Outcome]], Callable[..., PlanResult]]:
    """Make ``solve(run, **options) -> Outcome`` the planner ``method`` of the vocabulary.

    The entry point has the vocabulary's signature followed by ``solve``'s own keyword
    options (their defaults included), and carries ``method``, ``work_unit`` and
    ``options`` (the own options' names) as attributes, which the registry reads.

    Parameters
    ----------
    method : the name the result carries (:attr:`PlanResult.method`, the registry's).
    work_unit : what its work budget counts.
    default_work : the work limit when the caller gives none (``None``: none).
    max_discount, allow_infinite : what :func:`check_problem` admits (below 1: the
        half-open ``[0, 1)``; ``horizon=None`` for the infinite horizon).
    single_threaded : run the algorithm under single-threaded BLAS
        (:func:`~decpomdp.planning._blas.single_threaded_blas`).
    problem : the planner's own check of ``(model, horizon, discount)`` instead of
        :func:`check_problem`, given the budget and the progress callback too (the
        centralized bound reserves the flat model's memory before it flattens).
    """

    def wrap(solve: Callable[..., Outcome]) -> Callable[..., PlanResult]:
        own = [p for p in inspect.signature(solve).parameters.values()][1:]
        for p in own:
            if p.kind is not inspect.Parameter.KEYWORD_ONLY:
                raise TypeError(f"{solve.__name__}: option {p.name} must be keyword-only")
        names = tuple(p.name for p in own)

        @functools.wraps(solve)
        def entry(model: Any, horizon: Any = None, *, discount: float | None = None,
                  seed: Any = 0, budget: Budget | None = None, work_limit: int | None = None,
                  time_limit: float | None = None, memory_limit: int | str | None = None,
                  progress: Callable[[dict[str, Any]], None] | None = None,
                  **options: Any) -> PlanResult:
            start = time.perf_counter()
            unknown = sorted(set(options) - set(names))
            if unknown:
                raise ConfigError(f"{method}: unknown option {unknown[0]!r}; its options are "
                                  f"{', '.join(names) or 'none'}")
            rng, seed_value = resolve_seed(seed)
            resolved = resolve_budget(budget, time_limit, memory_limit, work_limit,
                                      default_work=default_work)
            spent = resolved.work
            threads = single_threaded_blas() if single_threaded else contextlib.nullcontext()
            with threads:
                if problem is None:
                    flat, H, gamma = check_problem(model, horizon, discount,
                                                   max_discount=max_discount,
                                                   allow_infinite=allow_infinite)
                else:
                    flat, H, gamma = problem(model, horizon, discount, resolved, progress)
                run = Run(flat, H, gamma, rng, seed_value, resolved, progress)
                found = solve(run, **options)
            ended = found.budget if found.budget is not None else run.ended
            stats, settings = dict(found.stats), dict(found.settings)
            stats.setdefault("budget", ended)
            settings["seed"] = seed_value  # where the algorithm's settings place it, else last
            return PlanResult(
                policy=found.policy,
                value=float(found.value),
                upper=float(found.upper),
                horizon=H,
                discount=gamma,
                method=method,
                optimal=bool(found.optimal),
                seconds=time.perf_counter() - start,
                stats=stats,
                budget=ended,
                work=int(resolved.work - spent),
                work_unit=work_unit,
                settings=settings,
                extra=found.extra,
            )

        horizon_default = None if allow_infinite else inspect.Parameter.empty
        params = [
            inspect.Parameter("model", inspect.Parameter.POSITIONAL_OR_KEYWORD),
            inspect.Parameter("horizon", inspect.Parameter.POSITIONAL_OR_KEYWORD,
                              default=horizon_default),
            *(inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=default)
              for name, default in VOCABULARY),
            *own,
        ]
        entry.__signature__ = inspect.Signature(  # type: ignore[attr-defined]
            params, return_annotation="PlanResult")
        del entry.__wrapped__  # the signature above is the entry point's, not solve's
        entry.method, entry.work_unit, entry.options = method, work_unit, names  # type: ignore[attr-defined]
        return entry

    return wrap
