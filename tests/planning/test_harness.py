"""The planner harness (decpomdp.planning.harness): one signature, one set of checks, one
seed rule, one result type, and a registry that reads the planners' own declarations."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

import decpomdp
from decpomdp.budget import Budget, BudgetExceeded
from decpomdp.errors import ConfigError
from decpomdp.planning import PLANNERS, PlanResult, clear_caches, plan
from decpomdp.planning.harness import VOCABULARY, Outcome, Run, planner
from decpomdp.planning.policies.evaluate import evaluate_policy
from decpomdp.planning.policies.trees import JointPolicy
from decpomdp.planning.result import seed_record


@planner("listen", "stages")
def _listen(run: Run, *, action: int = 0) -> Outcome:
    """A toy planner: every agent repeats ``action``; one unit of work per stage, and a
    work budget stops it inside :meth:`Run.stoppable`."""
    done = 0
    with run.stoppable("listening"):
        for _ in range(run.horizon):
            run.budget.spend(1, "listening")
            done += 1
    policy = JointPolicy.constant(run.model, run.horizon, (action,) * run.model.n_agents)
    value = evaluate_policy(run.model, policy, run.discount)
    return Outcome(policy, value, stats={"done": done}, settings={"action": action})


@pytest.fixture(scope="module")
def tiger():
    return decpomdp.load("dectiger")


def test_the_harness_supplies_the_vocabulary_and_the_result(tiger):
    result = _listen(tiger, 3, discount=1.0, seed=4)
    assert type(result) is PlanResult
    assert (result.method, result.work_unit, result.work, result.horizon) == (
        "listen", "stages", 3, 3)
    assert result.value == pytest.approx(-6.0) and math.isnan(result.upper)
    assert result.settings == {"action": 0, "seed": 4}
    assert result.stats == {"done": 3, "budget": None} and result.budget is None
    assert result.seconds >= 0.0 and result.extra is None
    params = inspect.signature(_listen).parameters
    assert list(params)[:2] == ["model", "horizon"]
    assert [(n, params[n].default) for n, _ in VOCABULARY] == list(VOCABULARY)
    assert params["action"].kind is inspect.Parameter.KEYWORD_ONLY
    assert (_listen.method, _listen.work_unit, _listen.options) == (
        "listen", "stages", ("action",))


def test_a_budget_that_stops_the_algorithm_is_the_result_s(tiger):
    result = _listen(tiger, 5, discount=1.0, work_limit=2)
    assert result.budget == "work" and result.stats["budget"] == "work"
    assert result.work == 2 and result.stats["done"] == 2 and result.complete
    # work already spent on a ready budget is not the call's
    budget = Budget(work_limit=10)
    budget.spend(4)
    assert _listen(tiger, 3, discount=1.0, budget=budget).work == 3


@pytest.mark.parametrize(
    "kwargs,error,match",
    [
        ({"horizon": 0}, ConfigError, "horizon"),
        ({"discount": 1.5}, ConfigError, "discount"),
        ({"seed": None}, ConfigError, "seed"),
        ({"work_limit": 0}, ConfigError, "work_limit"),
        ({"actoin": 1}, ConfigError, "unknown option 'actoin'; its options are action"),
    ],
)
def test_the_harness_checks_every_shared_argument(tiger, kwargs, error, match):
    args = {"horizon": 2, "discount": 1.0, **kwargs}
    with pytest.raises(error, match=match):
        _listen(tiger, args.pop("horizon"), **args)
    with pytest.raises(TypeError, match="positional"):
        _listen(tiger, 2, 1.0)


def test_one_seed_rule():
    assert seed_record(7) == 7 and seed_record(np.int64(7)) == 7
    assert seed_record(np.random.SeedSequence(7)) == 7
    assert seed_record(np.random.SeedSequence(7).spawn(2)[1]) == [7, 1]
    assert seed_record(np.random.default_rng(7)) is None


def test_a_memory_error_is_a_memory_stop(tiger):
    @planner("greedy", "units")
    def greedy(run: Run) -> Outcome:
        with run.stoppable("allocating"):
            raise MemoryError("no room")
        policy = JointPolicy.constant(run.model, run.horizon, (0,) * run.model.n_agents)
        return Outcome(policy, 0.0)

    result = greedy(tiger, 1)
    assert result.budget == "memory" and not result.complete

    @planner("refuses", "units")
    def refuses(run: Run) -> Outcome:
        raise BudgetExceeded("memory", "nothing fits")

    with pytest.raises(BudgetExceeded):
        refuses(tiger, 1)


def test_options_must_be_keyword_only():
    with pytest.raises(TypeError, match="keyword-only"):
        planner("bad", "units")(lambda run, k=1: None)


@pytest.mark.parametrize("method", sorted(PLANNERS))
def test_the_registry_reads_the_planner_s_declarations(method):
    entry = PLANNERS[method]
    function = entry.function
    assert function.method == method and entry.work_unit == function.work_unit
    for option in entry.options:  # every CLI option is one of the planner's own
        assert option.name in function.options, (method, option.name)
    params = inspect.signature(function).parameters
    assert params["horizon"].default is (None if entry.infinite_horizon
                                          else inspect.Parameter.empty)


def test_every_result_is_a_plan_result_with_the_seed_recorded(tiger):
    for method, (H, gamma, options) in {
        "bruteforce": (2, 1.0, {}), "mmdp": (2, 1.0, {}), "mbdp": (2, 1.0, {"max_trees": 2}),
        "controllers": (2, 0.9, {"n_nodes": 1, "restarts": 1, "iterations": 2}),
        "bound": (2, 1.0, {}),
    }.items():
        result = plan(tiger, H, method, discount=gamma, seed=3, **options)
        assert type(result) is PlanResult and result.settings["seed"] == 3, method
        assert "budget" in result.stats
        assert result.to_dict()["upper_bound"] is result.to_dict()["upper"] or (
            math.isnan(result.upper))
    assert type(plan(tiger, 2, "controllers", discount=0.9, n_nodes=1, restarts=1,
                     iterations=2).extra).__name__ == "ControllerResult"


def test_the_planners_say_what_they_claim():
    proves = {m for m, p in PLANNERS.items() if p.proves_optima}
    bounds = {m for m, p in PLANNERS.items() if p.bounds}
    central = {m for m, p in PLANNERS.items() if not p.decentralized}
    assert proves == {"exact", "fbhsvi", "bruteforce", "bound", "mmdp"}
    assert bounds == {"exact", "fbhsvi", "bound", "mmdp"}
    assert central == {"bound", "mmdp"}


def test_applicable_says_why_from_the_sizes_alone(tiger):
    grid = decpomdp.load("paper-grid")  # a TI model: never flattened to answer
    ctl = PLANNERS["controllers"]
    assert ctl.applicable(tiger, (50, 0.95)) is None
    assert ctl.applicable(tiger, (4, 1.0)) == (
        "controllers optimise a discounted infinite-horizon value (gamma < 1)")
    assert "max_system 300" in ctl.applicable(grid, (50, 0.95), {"n_nodes": 2,
                                                                  "max_system": 300})
    assert ctl.applicable(grid, (50, 0.95), {"n_nodes": 2, "max_system": 324}) is None
    jesp = PLANNERS["jesp"]
    assert jesp.applicable(tiger, (10, 1.0), {"max_tree_nodes": 1023}) is None
    assert "2,047 nodes per agent" in jesp.applicable(tiger, (11, 1.0),
                                                      {"max_tree_nodes": 1023})
    mbdp = PLANNERS["mbdp"]
    assert "plain MBDP here" in mbdp.applicable(tiger, (4, 1.0), {"min_observations": 3,
                                                                  "max_observations": 2})
    assert mbdp.applicable(tiger, (4, 1.0), {"max_combinations": 25, "max_trees": 5}) is None
    assert "over this row's max_combinations 24" in mbdp.applicable(
        tiger, (4, 1.0), {"max_combinations": 24, "max_trees": 5})
    assert PLANNERS["exact"].applicable(grid, (50, 0.95)) is None


def test_the_suite_asks_the_registry(tiger):
    from decpomdp.suite.tasks import DECENTRALIZED, skip_reason

    assert {m for m, p in PLANNERS.items() if p.decentralized} <= DECENTRALIZED
    assert not {"bound", "mmdp"} & DECENTRALIZED
    assert skip_reason(tiger, "controllers", {}, 4, 1.0) == PLANNERS["controllers"].applicable(
        tiger, (4, 1.0))
    assert skip_reason(tiger, "jesp", {"max_horizon": 3}, 4, 1.0).startswith("horizon 4")
    assert skip_reason(tiger, "random", {}, 4, 1.0) is None


def test_clear_caches_drops_what_the_planners_keep(tiger):
    from decpomdp.planning.controllers import _system as controllers
    from decpomdp.planning.relaxations import mmdp

    plan(tiger, 2, "controllers", discount=0.9, n_nodes=1, restarts=1, iterations=1)
    mmdp.solve_mmdp(tiger, discount=0.9)
    assert controllers._TO_CACHE and mmdp._solve_mmdp.cache_info().currsize
    clear_caches()
    assert not controllers._TO_CACHE and mmdp._solve_mmdp.cache_info().currsize == 0
