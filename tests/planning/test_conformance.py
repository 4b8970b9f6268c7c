"""One conformance test for every registered planner (SPEC 10).

Each planner of :data:`decpomdp.planning.PLANNERS` is called in the vocabulary's one
signature and must return a :class:`PlanResult` whose policy is a
:class:`decpomdp.policy.Policy` that acts within the model's actions, survives a
policy-file round trip, and whose exact ``value`` the one Monte Carlo path
(:func:`decpomdp.evaluation.evaluate`) confirms within its confidence interval. Bad
settings raise ``ConfigError``; a work-budgeted run does not depend on the clock.
The checks are :mod:`decpomdp.planning.conformance`'s, which a planner of one's own
meets the same way (docs/extending.md).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import decpomdp
import decpomdp.budget
from decpomdp.evaluation import evaluate
from decpomdp.planning import PLANNERS, conformance, plan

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
    conformance.check_signature(method)


@pytest.mark.parametrize("method", sorted(CASES))
def test_result_and_policy_conform(method, results, tiger):
    H, gamma, _, _ = CASES[method]
    conformance.check_result(results[method], tiger, method, H, gamma)


@pytest.mark.parametrize("method", sorted(CASES))
def test_evaluate_confirms_the_exact_value(method, results, tiger):
    conformance.check_value(results[method], tiger, episodes=6000, seed=3)


@pytest.mark.parametrize("method", sorted(CASES))
def test_policy_file_round_trip(method, results, tiger):
    conformance.check_round_trip(results[method], tiger)


@pytest.mark.parametrize("method", sorted(CASES))
def test_bad_settings_raise_config_error(method, tiger):
    H, gamma, options, _ = CASES[method]
    conformance.check_bad_settings(method, tiger, H, discount=gamma, options=options)


def test_the_checks_are_the_ones_evaluate_makes(results, tiger):
    """check_value's test runs are evaluate's, digit for digit (the one Monte Carlo path)."""
    result = results["mbdp"]
    H, gamma, _, _ = CASES["mbdp"]
    direct = evaluate(tiger, result.policy, test_steps=H, episodes=50, discount=gamma, seed=3)
    np.testing.assert_array_equal(direct[0], conformance._scores(tiger, result, 50, 3))


def test_a_planner_that_breaks_the_contract_fails_its_check(results, tiger):
    H, gamma, _, _ = CASES["mbdp"]
    wrong = dataclasses.replace(results["mbdp"], value=results["mbdp"].value + 10.0)
    with pytest.raises(AssertionError, match="test runs score"):
        conformance.check_value(wrong, tiger, episodes=500)
    with pytest.raises(AssertionError, match="exact: the result says method 'mbdp'"):
        conformance.check_result(wrong, tiger, "exact", H, gamma)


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
