"""register_planner / unregister_planner: a planner of one's own in the one table (SPEC 10).

A registered planner runs by name through ``plan``, meets the conformance checks every
built-in planner meets, and leaves the table as it found it once unregistered; bad input
is a ConfigError that says what is wrong.
"""

from __future__ import annotations

import numpy as np
import pytest

import decpomdp
from decpomdp.errors import ConfigError
from decpomdp.planning import PLANNERS, Option, plan, register_planner, unregister_planner
from decpomdp.planning.conformance import check_planner
from decpomdp.planning.harness import Outcome, planner
from decpomdp.planning.policies.evaluate import evaluate_policy
from decpomdp.planning.policies.trees import JointPolicy


@planner("always", "stages")
def always(run, *, action: int = 0) -> Outcome:
    """Every agent takes its action ``action`` at every stage (a unit of work per stage)."""
    policy = JointPolicy.constant(run.model, run.horizon, (action,) * run.model.n_agents)
    with run.stoppable("choosing"):
        for _ in range(run.horizon):
            run.budget.spend(1, "choosing")
    return Outcome(policy, evaluate_policy(run.model, policy, run.discount))


@pytest.fixture
def registered():
    """``always`` registered for one test, and the table restored after it."""
    before = dict(PLANNERS)
    entry = register_planner("always", always, summary="one action at every stage",
                             options=(Option("action", int, "the action every agent takes"),))
    yield entry
    PLANNERS.clear()
    PLANNERS.update(before)


@pytest.fixture(scope="module")
def tiger():
    return decpomdp.load("dectiger")


def test_a_registered_planner_runs_by_name_and_conforms(registered, tiger):
    assert PLANNERS["always"] is registered and registered.function is always
    assert registered.work_unit == "stages" and registered.decentralized
    result = plan(tiger, 3, "always", discount=1.0)
    assert result.method == "always" and result.value == pytest.approx(-6.0)  # listen thrice
    checked = check_planner("always", tiger, 3, discount=1.0, options={"action": 1},
                            work_limit=2, episodes=2000)
    assert checked.settings == {"seed": 0}


def test_unregister_leaves_the_table_as_it_was(tiger):
    before = list(PLANNERS.items())
    entry = register_planner("always", always, summary="one action at every stage")
    assert list(PLANNERS)[-1] == "always"
    assert unregister_planner("always") is entry
    assert list(PLANNERS.items()) == before
    with pytest.raises(ConfigError, match="unknown planning method 'always'"):
        plan(tiger, 2, "always")


def test_a_target_string_is_imported_and_checked(tmp_path, monkeypatch, tiger):
    (tmp_path / "my_planners.py").write_text(
        "from decpomdp.planning.harness import Outcome, planner\n"
        "from decpomdp.planning.policies.evaluate import evaluate_policy\n"
        "from decpomdp.planning.policies.trees import JointPolicy\n"
        "@planner('listen', 'stages')\n"
        "def listen(run):\n"
        "    run.budget.spend(1, 'choosing')\n"
        "    policy = JointPolicy.constant(run.model, run.horizon, (0, 0))\n"
        "    return Outcome(policy, evaluate_policy(run.model, policy, run.discount))\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    entry = register_planner("listen", "my_planners:listen", summary="listen")
    try:
        assert entry.function.__module__ == "my_planners"
        assert plan(tiger, 2, "listen", discount=1.0).value == pytest.approx(-4.0)
    finally:
        unregister_planner("listen")
    with pytest.raises(ConfigError, match="names its results 'exact'"):
        register_planner("gmaa", "decpomdp.planning.exact.gmaa:gmaa_ice", summary="x")
    with pytest.raises(ConfigError, match="cannot import 'no.such.module:f'"):
        register_planner("x", "no.such.module:f", summary="x")
    with pytest.raises(ConfigError, match="expected a planner or 'module:function'"):
        register_planner("x", "gmaa_ice", summary="x")


@pytest.mark.parametrize("name, message", [
    ("", "name must be letters"),
    ("two words", "name must be letters"),
    (3, "name must be letters"),
    ("mbdp", "'mbdp' is a built-in planner; choose another name"),
])
def test_bad_names(name, message):
    with pytest.raises(ConfigError, match=message):
        register_planner(name, always, summary="x")


def test_a_taken_name(registered):
    with pytest.raises(ConfigError, match=r"'always' is already registered; "
                                          r"unregister_planner\('always'\) first"):
        register_planner("always", always, summary="again")


def _plain(model, horizon, *, discount=None, seed=0, budget=None, work_limit=None,
           time_limit=None, memory_limit=None, progress=None):
    raise AssertionError("never called")


@pytest.mark.parametrize("function, message", [
    (42, "the planner must be callable, got int"),
    (np.sum, "'sum' has no method: write it as solve\\(run, \\*\\*options\\) -> Outcome and "
             "decorate it with decpomdp.planning.harness.planner"),
    (_plain, "'_plain' has no method"),
])
def test_a_callable_not_made_by_the_harness(function, message):
    with pytest.raises(ConfigError, match=message):
        register_planner("always", function, summary="x")


def test_a_planner_named_otherwise():
    with pytest.raises(ConfigError, match="names its results 'always'.*register it as "
                                          "'always', or build it with planner\\('other'"):
        register_planner("other", always, summary="x")


def test_a_signature_not_the_vocabulary():
    def odd(problem, horizon, **options):
        raise AssertionError("never called")

    odd.method, odd.work_unit, odd.options = "odd", "steps", ()
    with pytest.raises(ConfigError, match="its signature is not the vocabulary's"):
        register_planner("odd", odd, summary="x")


@pytest.mark.parametrize("kwargs, message", [
    ({"summary": ""}, "summary must be a non-empty string"),
    ({"summary": "x", "options": ["action"]}, "options must be Option entries, got str"),
    ({"summary": "x", "options": [Option("size", int, "h")]},
     "option 'size' is not a keyword option of the planner \\(its options: action\\)"),
    ({"summary": "x", "decentralized": "yes"}, "decentralized must be True or False"),
    ({"summary": "x", "refuses": "never"}, "refuses must be None or a function"),
])
def test_bad_arguments(kwargs, message):
    before = dict(PLANNERS)
    with pytest.raises(ConfigError, match=message):
        register_planner("always", always, **kwargs)
    assert PLANNERS == before  # a refused registration leaves nothing behind


def test_built_in_planners_stay():
    with pytest.raises(ConfigError, match="'mbdp' is a built-in planner"):
        unregister_planner("mbdp")
    with pytest.raises(ConfigError, match="unknown planning method 'nothing'"):
        unregister_planner("nothing")
    assert "mbdp" in PLANNERS
