"""register_kind / unregister_kind: a method kind of one's own in a suite file.

A registered planner becomes a kind whose rows run as every planner row does; any
function of a SuiteTask becomes a kind too (sampled or not). Its rows are parsed, run,
recorded and checked as the built-in kinds' are, and unregistering leaves the suite's
tables as they were. Bad input is a ConfigError that says what is wrong.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

import decpomdp
from decpomdp.engine import Backend
from decpomdp.errors import ConfigError
from decpomdp.planning import PLANNERS, plan, register_planner
from decpomdp.planning.harness import Outcome, planner
from decpomdp.planning.policies.evaluate import evaluate_policy
from decpomdp.planning.policies.trees import JointPolicy
from decpomdp.suite import parse_suite, register_kind, run_suite, spec, tasks, unregister_kind


@planner("always", "stages")
def always(run, *, action: int = 0) -> Outcome:
    """Every agent takes its action ``action`` at every stage (a unit of work per stage)."""
    policy = JointPolicy.constant(run.model, run.horizon, (action,) * run.model.n_agents)
    with run.stoppable("choosing"):
        for _ in range(run.horizon):
            run.budget.spend(1, "choosing")
    return Outcome(policy, evaluate_policy(run.model, policy, run.discount))


class InProcess(Backend):
    """Runs every cell here, in this process (where the kinds were registered)."""

    name = "in-process"

    def map_unordered(self, fn, calls):
        for i, args in enumerate(calls):
            yield i, fn(*args)


def _tables():
    return (copy.deepcopy(spec.KINDS), set(spec.SAMPLED_KINDS), set(spec.REGISTERED_KINDS),
            set(tasks.DECENTRALIZED), dict(tasks._REGISTERED), dict(PLANNERS))


@pytest.fixture
def restore():
    """Whatever a test registers, the tables are as they were after it."""
    before = _tables()
    yield
    kinds, sampled, registered, decentralized, runners, planners = before
    spec.KINDS.clear(), spec.KINDS.update(kinds)
    spec.SAMPLED_KINDS.clear(), spec.SAMPLED_KINDS.update(sampled)
    spec.REGISTERED_KINDS.clear(), spec.REGISTERED_KINDS.update(registered)
    tasks.DECENTRALIZED.clear(), tasks.DECENTRALIZED.update(decentralized)
    tasks._REGISTERED.clear(), tasks._REGISTERED.update(runners)
    PLANNERS.clear(), PLANNERS.update(planners)


SUITE = """
[suite]
name = "mine"
trials = 30
time_limit = 60
memory_limit = "16G"  # the budget counts the whole pytest process, not the cell
[criteria.short]
horizon = 3
discount = 1.0
[methods.always-open]
kind = "always"
action = 1
work_limit = 10
[methods.coin]
kind = "coin"
[methods.mmdp]
[problems.dectiger]
"""


def _coin(task):
    """A sampled kind: ``trials`` fair coin flips' worth of reward, from the suite's seed."""
    rng = np.random.default_rng(task.seed)
    scores = rng.choice([-1.0, 1.0], size=task.trials)
    return {"value": float(scores.mean()), "stderr": float(scores.std(ddof=1) / task.trials**0.5),
            "ci95": [-1.0, 1.0], "n": task.trials, "sampled": True}


def test_registered_kinds_run_as_suite_rows(restore, tmp_path):
    register_planner("always", always, summary="one action at every stage")
    register_kind("always")
    register_kind("coin", _coin, sampled=True, decentralized=False)
    assert spec.KINDS["always"]["action"] == "an option of the planner 'always'"
    assert {"work_limit", "max_horizon", "min_horizon"} <= set(spec.KINDS["always"])
    suite = parse_suite(SUITE)
    assert [m.sampled for m in suite.methods] == [False, True, False]
    outcome = run_suite(suite, tmp_path / "out", backend=InProcess())
    rows = {r["method"]: r for r in outcome.records}
    mine = rows["always-open"]
    assert (mine["kind"], mine["status"], mine["decentralized"]) == ("always", "ok", True)
    alone = plan(decpomdp.load("dectiger"), 3, "always", discount=1.0, action=1)
    assert mine["value"] == alone.value  # both open the left door, three times
    assert mine["work"] == 3 and mine["work_unit"] == "stages" and mine["budget"] is None
    assert rows["coin"]["trials"] == 30 and rows["coin"]["decentralized"] is False
    assert not outcome.failed_checks  # and its value is held under the MMDP's, as any row's
    assert any(c["method"] == "always-open" for c in outcome.checks)


def test_a_row_option_the_suite_reads_is_checked(restore):
    register_planner("always", always, summary="one action at every stage")
    register_kind("always")
    with pytest.raises(ConfigError, match=r"\[methods.always-open\] work_limit: expected an "
                                          r"integer >= 1, got 0"):
        parse_suite(SUITE.replace("work_limit = 10", "work_limit = 0"))
    with pytest.raises(ConfigError, match="not an option of kind 'always'"):
        parse_suite(SUITE.replace("action = 1", "size = 1"))


def test_unregister_leaves_the_tables_as_they_were(restore):
    before = _tables()
    register_planner("always", always, summary="one action at every stage")
    register_kind("always", options={"work_limit": "an integer >= 1"})
    register_kind("coin", _coin, sampled=True)
    unregister_kind("always"), unregister_kind("coin")
    PLANNERS.pop("always")
    assert _tables() == before
    with pytest.raises(ConfigError, match="unknown kind 'always'"):
        parse_suite(SUITE)


def test_an_unknown_kind_in_a_worker_says_why():
    task = tasks.SuiteTask("dectiger", "short", 3, 1.0, "x", "nowhere", {}, 0, 0, None, None,
                           label="dectiger x")
    with pytest.raises(ConfigError, match="unknown kind 'nowhere' .*in the process that"):
        tasks.run_method(task)


@pytest.mark.parametrize("args, kwargs, message", [
    (("",), {}, "name must be letters"),
    (("mbdp",), {}, "'mbdp': a built-in kind; choose another name"),
    (("learner", _coin), {}, "a built-in kind"),
    (("nothing",), {}, "no run function given, and no planner of that name is registered"),
    (("coin", 3), {}, "run must be a function run\\(task\\) -> measured keys, got int"),
    (("coin", _coin), {"options": {"kind": "x"}}, "options maps option names"),
    (("coin", _coin), {"options": {"steps": 3}}, "options maps option names"),
    (("coin", _coin), {"sampled": "yes"}, "sampled must be True or False"),
])
def test_bad_registrations(restore, args, kwargs, message):
    with pytest.raises(ConfigError, match=message):
        register_kind(*args, **kwargs)


def test_taken_and_planner_kinds(restore):
    register_kind("coin", _coin, sampled=True)
    with pytest.raises(ConfigError, match=r"already registered; unregister_kind\('coin'\)"):
        register_kind("coin", _coin)
    register_planner("always", always, summary="one action at every stage")
    with pytest.raises(ConfigError, match="a planner's rows are not sampled"):
        register_kind("always", sampled=True)
    for name, message in (("random", "'random' is a built-in kind"),
                          ("nothing", "'nothing' is not a registered kind")):
        with pytest.raises(ConfigError, match=message):
            unregister_kind(name)
