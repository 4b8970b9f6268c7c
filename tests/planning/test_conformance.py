"""One conformance test for every registered planner (SPEC 10).

Each planner of :data:`decpomdp.planning.PLANNERS` is called in the vocabulary's one
signature and must return a :class:`PlanResult` whose policy is a
:class:`decpomdp.policy.Policy` that acts within the model's actions, survives a
policy-file round trip, and whose exact ``value`` the one Monte Carlo path
(:func:`decpomdp.evaluation.evaluate`) confirms within its confidence interval. Bad
settings raise ``ConfigError``; a work-budgeted run does not depend on the clock.
"""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

import decpomdp
import decpomdp.budget
from decpomdp.errors import ConfigError
from decpomdp.evaluation import evaluate
from decpomdp.planning import PLANNERS, PlanResult, plan
from decpomdp.planning.policies.acting import policy_from_record, policy_record
from decpomdp.policy import Policy

# (method, horizon, discount, own options, work limit that binds)
CASES = {
    "exact": (3, 1.0, {}, 3),
    "fbhsvi": (3, 1.0, {}, 1),
    "jesp": (3, 1.0, {"restarts": 2}, 3),
    "periodic": (6, 1.0, {"period": 3, "restarts": 2}, 3),
    "bruteforce": (2, 1.0, {}, 20),
    "mbdp": (4, 1.0, {"max_trees": 2}, 5),
    "controllers": (10, 0.9, {"n_nodes": 2, "restarts": 2, "iterations": 15}, 12),
    "bound": (3, 1.0, {}, 4),
    "mmdp": (3, 1.0, {}, None),
}


def test_every_registered_planner_has_a_case():
    assert set(CASES) == set(PLANNERS)


@pytest.fixture(scope="module")
def tiger():
    return decpomdp.load("dectiger")


class _Results(dict):
    """Each planner's result on Dec-Tiger, computed when a test first asks for it."""

    def __init__(self, model):
        super().__init__()
        self.model = model

    def __missing__(self, method):
        H, gamma, options, _ = CASES[method]
        self[method] = plan(self.model, H, method, discount=gamma, seed=0, **options)
        return self[method]


@pytest.fixture(scope="module")
def results(tiger):
    return _Results(tiger)


@pytest.mark.parametrize("method", sorted(CASES))
def test_signature_is_the_vocabulary(method):
    params = inspect.signature(PLANNERS[method].function).parameters
    names = list(params)
    assert names[:2] == ["model", "horizon"]
    for keyword in ("discount", "seed", "budget", "work_limit", "time_limit", "memory_limit",
                    "progress"):
        assert params[keyword].kind is inspect.Parameter.KEYWORD_ONLY, keyword
    assert params["seed"].default == 0 and params["budget"].default is None


@pytest.mark.parametrize("method", sorted(CASES))
def test_result_and_policy_conform(method, results, tiger):
    result = results[method]
    H, gamma, _, _ = CASES[method]
    assert isinstance(result, PlanResult)
    assert result.method == method and result.horizon == H and result.discount == gamma
    assert isinstance(result.policy, Policy)
    assert math.isnan(result.upper) or result.upper >= result.value - 1e-9
    if result.optimal:
        assert result.upper == pytest.approx(result.value, abs=1e-9)
    assert result.budget in (None, "work", "time", "memory")
    assert result.work_unit == PLANNERS[method].work_unit and result.work >= 1
    record = result.to_dict()
    for key in ("method", "horizon", "discount", "value", "optimal", "upper_bound", "upper",
                "seconds", "budget", "work", "work_unit", "complete"):
        assert key in record
    # reset / act / observe by hand: actions within range, one per agent
    policy = result.policy
    policy.reset(np.random.default_rng(0))
    if getattr(policy, "sees_state", False):
        policy.see_state(0)
    acts = np.asarray(policy.act(np.full(tiger.n_agents, 0.5)))
    assert acts.shape == (tiger.n_agents,)
    assert all(0 <= a < n for a, n in zip(acts, tiger.n_actions))
    policy.observe(acts, np.zeros(tiger.n_agents, dtype=np.int64), 0.0)


@pytest.mark.parametrize("method", sorted(CASES))
def test_evaluate_confirms_the_exact_value(method, results, tiger):
    result = results[method]
    H, gamma, _, _ = CASES[method]
    scores = evaluate(tiger, result.policy, test_steps=H, episodes=6000, discount=gamma, seed=3)
    mean, stderr = scores.mean(), scores.std(ddof=1) / math.sqrt(scores.size)
    assert abs(mean - result.value) <= 4.0 * stderr + 1e-9, (mean, stderr, result.value)


@pytest.mark.parametrize("method", sorted(CASES))
def test_policy_file_round_trip(method, results, tiger):
    result = results[method]
    H, gamma, _, _ = CASES[method]
    record = policy_record(result.policy, tiger)
    again = policy_from_record(record, tiger)
    a = evaluate(tiger, result.policy, test_steps=H, episodes=300, discount=gamma, seed=5)
    b = evaluate(tiger, again, test_steps=H, episodes=300, discount=gamma, seed=5)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("method", sorted(CASES))
@pytest.mark.parametrize(
    "bad", [{"horizon": 0}, {"discount": 1.5}, {"work_limit": 0}, {"time_limit": -1.0}]
)
def test_bad_settings_raise_config_error(method, bad, tiger):
    H, gamma, options, _ = CASES[method]
    kwargs = {"discount": gamma, **options, **bad}
    horizon = kwargs.pop("horizon", H)
    with pytest.raises(ConfigError):
        plan(tiger, horizon, method, **kwargs)


@pytest.mark.parametrize("method", sorted(m for m, case in CASES.items() if case[3]))
def test_work_budget_ignores_the_clock(method, tiger, slow_machine):
    """The same work-budgeted run on a machine 1000x slower (a clock that runs fast) gives
    the same digits; the safety time limit is far enough not to stop either run."""
    H, gamma, options, work = CASES[method]

    def run():
        r = plan(tiger, H, method, discount=gamma, seed=1, work_limit=work, time_limit=1e7,
                 **options)
        return r.value, r.upper, r.budget, r.work, policy_fingerprint(r, tiger, H, gamma)

    fast = run()
    slow_machine(1000.0)
    slow = run()
    assert fast[2] == "work" and fast[3] <= work
    np.testing.assert_equal(fast, slow)


def policy_fingerprint(result, model, H, gamma):
    return evaluate(model, result.policy, test_steps=H, episodes=50, discount=gamma,
                    seed=9).tolist()
