"""The contract every registered planner meets (SPEC 10), as plain functions.

The test suite holds every planner of :data:`~decpomdp.planning.PLANNERS` to these checks
(``tests/planning/test_conformance.py``); a planner of one's own, added with
:func:`~decpomdp.planning.register_planner`, is held to them by calling
:func:`check_planner` on a small model. Each check raises ``AssertionError`` with what
failed; each returns nothing otherwise.

- :func:`check_signature`: the vocabulary's signature, ``planner(model, horizon, *,
  discount, seed=0, budget=None, work_limit, time_limit, memory_limit, progress)``;
- :func:`check_result`: a :class:`~decpomdp.planning.PlanResult` that carries the method's
  name, horizon, discount and work unit, whose ``upper`` is at least its ``value``, whose
  record has the keys every planner's has, and whose policy acts within the model's actions;
- :func:`check_value`: the result's exact ``value`` lies within 4 standard errors of the
  mean of ``episodes`` test runs of its policy (:func:`decpomdp.simulate.run_episodes`,
  the path :func:`decpomdp.evaluation.evaluate` takes for any policy);
- :func:`check_round_trip`: the policy survives a policy-file round trip unchanged;
- :func:`check_bad_settings`: a horizon of 0, a discount of 1.5, a work limit of 0 and a
  negative time limit each raise :class:`~decpomdp.errors.ConfigError`;
- :func:`check_work_budget`: a run that its work limit stops says so, spends at most the
  limit, and gives the same digits when run again.
"""

from __future__ import annotations

import inspect
import math
from typing import Any

import numpy as np

from decpomdp import simulate
from decpomdp._rng import resolve_rng
from decpomdp.errors import ConfigError
from decpomdp.planning.policies.acting import policy_from_record, policy_record
from decpomdp.planning.registry import get_planner, plan
from decpomdp.planning.result import PlanResult
from decpomdp.policy import Policy

__all__ = ["check_planner", "check_signature", "check_result", "check_value",
           "check_round_trip", "check_bad_settings", "check_work_budget", "BAD_SETTINGS",
           "RECORD_KEYS"]

#: Settings every planner must refuse with a ConfigError.
BAD_SETTINGS: tuple[dict[str, Any], ...] = (
    {"horizon": 0}, {"discount": 1.5}, {"work_limit": 0}, {"time_limit": -1.0})
#: The keys of every planner's JSON record (:meth:`PlanResult.to_dict`).
RECORD_KEYS = ("method", "horizon", "discount", "value", "optimal", "upper_bound", "upper",
               "seconds", "budget", "work", "work_unit", "complete")
_VOCABULARY = ("discount", "seed", "budget", "work_limit", "time_limit", "memory_limit",
               "progress")


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise AssertionError(message)


def check_planner(method: str, model: Any, horizon: int | None, *,
                  discount: float | None = None, options: dict[str, Any] | None = None,
                  work_limit: int | None = None, episodes: int = 6000,
                  seed: int = 3) -> PlanResult:
    """Run every check of this module on the registered planner ``method``.

    Parameters
    ----------
    method : a name in :data:`~decpomdp.planning.PLANNERS`.
    model : a small model to plan on (Dec-Tiger, say).
    horizon, discount : the criterion to plan for.
    options : the planner's own options for the run.
    work_limit : a work limit that stops the planner before it ends (``None``: skip
        :func:`check_work_budget`, for a planner that no budget stops on ``model``).
    episodes, seed : the test runs of :func:`check_value`.

    Returns
    -------
    PlanResult
        The checked run's result (seed 0, no budget).
    """
    options = dict(options or {})
    check_signature(method)
    result = plan(model, horizon, method, discount=discount, seed=0, **options)
    check_result(result, model, method, horizon, discount)
    check_value(result, model, episodes=episodes, seed=seed)
    check_round_trip(result, model)
    check_bad_settings(method, model, horizon, discount=discount, options=options)
    if work_limit is not None:
        check_work_budget(method, model, horizon, discount=discount, options=options,
                          work_limit=work_limit)
    return result


def check_signature(method: str) -> None:
    """The planner ``method`` takes ``(model, horizon, *, <the vocabulary>, **options)``."""
    params = inspect.signature(get_planner(method).function).parameters
    _require(list(params)[:2] == ["model", "horizon"],
             f"{method}: the first two parameters must be model and horizon, not "
             f"{list(params)[:2]}")
    for keyword in _VOCABULARY:
        _require(keyword in params and params[keyword].kind is inspect.Parameter.KEYWORD_ONLY,
                 f"{method}: {keyword} must be a keyword-only parameter")
    _require(params["seed"].default == 0 and params["budget"].default is None,
             f"{method}: seed must default to 0 and budget to None")


def check_result(result: PlanResult, model: Any, method: str, horizon: int | None,
                 discount: float | None = None) -> None:
    """``result`` is what planner ``method`` must return for ``(model, horizon, discount)``
    (``discount=None``: the model's)."""
    gamma = model.discount if discount is None else discount
    _require(isinstance(result, PlanResult), f"{method}: returned {type(result).__name__}, "
                                             "not a PlanResult")
    _require(result.method == method, f"{method}: the result says method {result.method!r}")
    _require(result.horizon == horizon and result.discount == gamma,
             f"{method}: the result is for (H, gamma) = ({result.horizon}, {result.discount}),"
             f" not ({horizon}, {gamma})")
    _require(isinstance(result.policy, Policy), f"{method}: its policy "
             f"{type(result.policy).__name__} does not implement decpomdp.policy.Policy")
    _require(math.isnan(result.upper) or result.upper >= result.value - 1e-9,
             f"{method}: upper {result.upper} is below value {result.value}")
    if result.optimal:
        _require(abs(result.upper - result.value) <= 1e-9,
                 f"{method}: optimal, but upper {result.upper} != value {result.value}")
    _require(result.budget in (None, "work", "time", "memory"),
             f"{method}: budget {result.budget!r} is not None, work, time or memory")
    unit = get_planner(method).work_unit
    _require(result.work_unit == unit and result.work >= 1,
             f"{method}: work {result.work} {result.work_unit!r}, expected >= 1 {unit!r}")
    record = result.to_dict()
    missing = [key for key in RECORD_KEYS if key not in record]
    _require(not missing, f"{method}: its record lacks {missing}")
    # reset / act / observe by hand: actions within range, one per agent
    policy = result.policy
    policy.reset(np.random.default_rng(0))
    if getattr(policy, "sees_state", False):
        policy.see_state(0)  # type: ignore[attr-defined]
    acts = np.asarray(policy.act(np.full(model.n_agents, 0.5)))
    _require(acts.shape == (model.n_agents,),
             f"{method}: act gave shape {acts.shape}, expected ({model.n_agents},)")
    _require(all(0 <= a < n for a, n in zip(acts, model.n_actions)),
             f"{method}: act gave {acts.tolist()}, outside the actions {model.n_actions}")
    policy.observe(acts, np.zeros(model.n_agents, dtype=np.int64), 0.0)


def _scores(model: Any, result: PlanResult, episodes: int, seed: int,
            policy: Policy | None = None) -> np.ndarray:
    if result.horizon is None:
        raise AssertionError(f"{result.method}: the checks test runs of a finite horizon; "
                             "plan with a horizon")
    return simulate.run_episodes(model, result.policy if policy is None else policy,
                                 test_steps=result.horizon, episodes=episodes,
                                 discount=result.discount, rng=resolve_rng(seed))


def check_value(result: PlanResult, model: Any, *, episodes: int = 6000, seed: int = 3) -> None:
    """``result.value`` lies within 4 standard errors (plus 1e-9) of the mean score of
    ``episodes`` test runs of ``result.policy`` of ``result.horizon`` steps."""
    scores = _scores(model, result, episodes, seed)
    mean, stderr = scores.mean(), scores.std(ddof=1) / math.sqrt(scores.size)
    _require(abs(mean - result.value) <= 4.0 * stderr + 1e-9,
             f"{result.method}: value {result.value}, but {episodes} test runs score "
             f"{mean} ± {stderr}")


def check_round_trip(result: PlanResult, model: Any, *, episodes: int = 300,
                     seed: int = 5) -> None:
    """The policy read back from its policy-file record acts as the policy written."""
    again = policy_from_record(policy_record(result.policy, model), model)
    _require(np.array_equal(_scores(model, result, episodes, seed),
                            _scores(model, result, episodes, seed, again)),
             f"{result.method}: the policy read back from its file scores differently")


def check_bad_settings(method: str, model: Any, horizon: int | None, *,
                       discount: float | None = None,
                       options: dict[str, Any] | None = None) -> None:
    """Each of :data:`BAD_SETTINGS` makes planner ``method`` raise a ConfigError."""
    for bad in BAD_SETTINGS:
        kwargs = {"discount": discount, **(options or {}), **bad}
        h = kwargs.pop("horizon", horizon)
        try:
            plan(model, h, method, **kwargs)
        except ConfigError:
            continue
        raise AssertionError(f"{method}: {bad} did not raise ConfigError")


def check_work_budget(method: str, model: Any, horizon: int | None, *, work_limit: int,
                      discount: float | None = None,
                      options: dict[str, Any] | None = None) -> None:
    """``work_limit`` stops planner ``method`` (``budget == "work"``, ``work <=
    work_limit``), and a second run gives the same value, bound and work."""

    def run() -> tuple[float, float, str | None, int]:
        r = plan(model, horizon, method, discount=discount, seed=1, work_limit=work_limit,
                 time_limit=1e7, **(options or {}))
        return r.value, r.upper, r.budget, r.work

    first = run()
    _require(first[2] == "work" and first[3] <= work_limit,
             f"{method}: work limit {work_limit} gave budget {first[2]!r}, work {first[3]}")
    np.testing.assert_equal(run(), first, err_msg=f"{method}: a second run differs")
