"""MBDP's budgets (work, time, memory), its call forms, its result and its progress reports."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import decpomdp
import decpomdp.budget
from decpomdp.budget import Budget, BudgetExceeded, resident_memory
from decpomdp.errors import ConfigError
from decpomdp.planning.mbdp.planner import evaluate_mbdp, mbdp
from decpomdp.planning.result import PlanResult


@pytest.fixture(scope="module")
def tiger():
    return decpomdp.load("dectiger")


def _same(a: PlanResult, b: PlanResult) -> None:
    """Bit-identical results: value, policy, budget, work and stats."""
    assert a.value == b.value and a.policy.to_dict() == b.policy.to_dict()
    assert (a.budget, a.work) == (b.budget, b.work)
    assert a.stats == b.stats


# -- the work budget ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def unlimited(tiger):
    return mbdp(tiger, 10, discount=0.95, max_trees=3, seed=0)


def test_the_work_is_the_number_of_belief_backups(tiger, unlimited, monkeypatch):
    import importlib

    search = importlib.import_module("decpomdp.planning.mbdp._passes")
    improve = importlib.import_module("decpomdp.planning.mbdp.improve")
    calls = {"select": 0, "sweep": 0}

    def counted(module, name, key):
        inner = getattr(module, name)

        def wrapper(*args, **kwargs):
            calls[key] += 1
            return inner(*args, **kwargs)

        monkeypatch.setattr(module, name, wrapper)

    counted(search, "select", "select")  # one selection at one belief in a pass
    counted(improve, "_best_tree", "sweep")  # one best response at one belief in a sweep
    again = mbdp(tiger, 10, discount=0.95, max_trees=3, seed=0)
    _same(again, unlimited)
    assert unlimited.work_unit == "belief backups"
    assert unlimited.work == calls["select"] + calls["sweep"]
    assert calls["select"] > 0 and calls["sweep"] > 0


@pytest.mark.parametrize("limit", [1, 7, 40, 120])
def test_a_binding_work_limit_is_deterministic(tiger, unlimited, limit):
    assert limit < unlimited.work
    a = mbdp(tiger, 10, discount=0.95, max_trees=3, seed=0, work_limit=limit)
    b = mbdp(tiger, 10, discount=0.95, max_trees=3, seed=0, work_limit=limit)
    _same(a, b)
    assert a.budget == "work" == a.stats["budget"] and a.complete  # work stops are reproducible
    assert a.work <= limit
    assert a.policy.horizon == 10
    assert a.value == pytest.approx(evaluate_mbdp(tiger, a.policy, 0.95), abs=1e-12)
    assert a.value <= unlimited.value + 1e-9


def test_a_work_limit_that_does_not_bind_changes_nothing(tiger, unlimited):
    exact = mbdp(tiger, 10, discount=0.95, max_trees=3, seed=0, work_limit=unlimited.work)
    _same(exact, unlimited)
    one_less = mbdp(tiger, 10, discount=0.95, max_trees=3, seed=0, work_limit=unlimited.work - 1)
    assert one_less.budget == "work" and one_less.work == unlimited.work - 1


def test_a_work_stop_in_the_first_pass_completes_it_greedily(tiger):
    result = mbdp(tiger, 10, discount=0.95, max_trees=3, seed=0, work_limit=5)
    stage = result.stats["greedy_from_stage"]
    assert stage is not None and len(result.stats["pass_values"]) == 1
    assert all(max(k) == 1 for k in result.stats["trees"][:stage])
    assert result.stats["improve_rounds"] == 0
    assert result.value == pytest.approx(result.stats["dp_value"], abs=1e-9)


def test_a_ready_budget_is_spent_and_shared(tiger):
    budget = Budget(work_limit=30)
    first = mbdp(tiger, 6, discount=0.95, max_trees=2, budget=budget)
    assert first.work == budget.work <= 30
    second = mbdp(tiger, 6, discount=0.95, max_trees=2, budget=budget)
    assert second.work == budget.work - first.work  # only what this call spent
    assert second.budget == "work"


def test_a_slow_machine_gives_the_same_work_budgeted_result(tiger, slow_machine):
    """A clock 100x fast (a machine 100x slower): the work budget gives the same digits, a
    time limit that the real run never reaches cuts the slowed run."""
    fast = mbdp(tiger, 10, discount=0.95, max_trees=3, seed=4, work_limit=60, time_limit=1e6)
    slow_machine(100.0)
    slow = mbdp(tiger, 10, discount=0.95, max_trees=3, seed=4, work_limit=60, time_limit=1e6)
    _same(fast, slow)
    assert slow.budget == "work"
    # a machine a million times slower: 5 s on its clock are 5 µs of real time, less than
    # any run takes between making its budget and its first check
    slow_machine(1e6)
    cut = mbdp(tiger, 10, discount=0.95, max_trees=3, seed=4, time_limit=5.0)
    assert cut.budget == "time" and not cut.complete
    assert cut.policy.horizon == 10
    assert cut.value == pytest.approx(evaluate_mbdp(tiger, cut.policy, 0.95), abs=1e-12)


# -- time and memory: safety stops --------------------------------------------------------


def test_the_time_budget_completes_the_policy_greedily(ticking_clock):
    grid = decpomdp.load("paper-grid")
    limit = 0.5
    # On a clock that ticks at every read, the time after the limit counts the checks the
    # greedy completion still makes: a few, however loaded the machine is.
    started = ticking_clock.now()
    result = mbdp(grid, 50, discount=0.95, max_trees=12, time_limit=limit)
    elapsed = ticking_clock.now() - started
    assert elapsed <= limit * 1.1 + 2.0
    assert result.budget == "time" == result.stats["budget"] and not result.complete
    assert result.policy.horizon == 50 and result.stats["improve_rounds"] == 0
    assert result.value == pytest.approx(result.stats["dp_value"], abs=1e-9)
    stage = result.stats["greedy_from_stage"]
    assert all(max(k) == 1 for k in result.stats["trees"][:stage])


def test_the_memory_budget_completes_greedily_or_says_so():
    grid = decpomdp.load("paper-grid")
    # K = 40: a stage's enumeration needs 40^3 maps x 3 x 3 x 40 doubles = 184 MB
    result = mbdp(grid, 10, discount=0.95, max_trees=40,
                  memory_limit=resident_memory() + 2**26)
    assert result.budget == "memory" and result.stats["greedy_from_stage"] is not None
    assert not result.complete
    assert result.value == pytest.approx(result.stats["dp_value"], abs=1e-9)
    with pytest.raises(BudgetExceeded) as info:
        mbdp(grid, 10, discount=0.95, max_trees=3, memory_limit=1)
    assert info.value.budget == "memory"


# -- the result and the call forms ----------------------------------------------------------


def test_the_result_is_a_plan_result(unlimited):
    assert type(unlimited) is PlanResult and unlimited.extra is None
    assert unlimited.method == "mbdp" and unlimited.optimal is False
    assert math.isnan(unlimited.upper) and math.isnan(unlimited.to_dict()["upper_bound"])
    assert unlimited.settings == {"max_trees": 3, "max_observations": None, "seed": 0}
    record = unlimited.to_dict()
    old_keys = {"method", "horizon", "discount", "value", "optimal", "upper_bound", "seconds",
                "max_trees", "max_observations", "budget"}
    new_keys = {"upper", "complete", "work", "work_unit", "seed"}
    assert old_keys | new_keys <= set(record)
    assert record["work"] == unlimited.work and record["max_trees"] == 3
    assert unlimited.stats["seed"] == 0


def test_only_the_keyword_call_form_is_taken(tiger):
    with pytest.raises(TypeError, match="positional"):
        mbdp(tiger, 10, 0.95, 3)
    with pytest.raises(ConfigError, match="unknown option 'rng'"):
        mbdp(tiger, 10, discount=0.95, max_trees=3, rng=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the keyword form warns about nothing
        mbdp(tiger, 3, discount=0.95, max_trees=2, seed=1)


def test_a_generator_seed_is_accepted_and_not_recorded(tiger):
    a = mbdp(tiger, 6, discount=0.95, max_trees=2, seed=np.random.default_rng(3))
    b = mbdp(tiger, 6, discount=0.95, max_trees=2, seed=3)
    assert a.policy.to_dict() == b.policy.to_dict() and a.settings["seed"] is None


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"max_trees": 0}, "max_trees"),
        ({"max_trees": 2.5}, "max_trees"),
        ({"max_observations": 0}, "max_observations"),
        ({"heuristics": {"oracle": 1.0}}, "unknown heuristic"),
        ({"heuristics": {"mmdp": 0.0}}, "not all be 0"),
        ({"heuristics": {"mmdp": -1.0}}, "weight"),
        ({"own_belief_probability": 2.0}, "own_belief_probability"),
        ({"belief_tries": 0}, "belief_tries"),
        ({"passes": 0}, "passes"),
        ({"improve_rounds": -1}, "improve_rounds"),
        ({"distinct": "yes"}, "distinct"),
        ({"discount": 1.5}, "discount"),
        ({"horizon": 0}, "horizon"),
        ({"seed": -1}, "seed"),
        ({"seed": "abc"}, "seed"),
        ({"work_limit": 0}, "work_limit"),
        ({"time_limit": -1.0}, "time_limit"),
        ({"seed": 3, "rng": 4}, "unknown option 'rng'"),
        ({"budget": Budget(), "work_limit": 3}, "budget"),
    ],
)
def test_bad_settings_are_config_errors_that_name_the_argument(tiger, kwargs, message):
    kwargs = {"max_trees": 2, "discount": 0.95, **kwargs}
    horizon = kwargs.pop("horizon", 3)
    with pytest.raises(ConfigError, match=message):
        mbdp(tiger, horizon, **kwargs)


def test_too_many_positional_arguments_are_refused(tiger):
    with pytest.raises(TypeError, match="positional"):
        mbdp(tiger, 3, 0.95, 2, 1)


# -- progress -------------------------------------------------------------------------------


def test_progress_says_what_is_built(tiger):
    events: list[dict] = []
    result = mbdp(tiger, 7, discount=0.95, max_trees=3, belief_tries=2, passes=2,
                  improve_rounds=0, seed=1, progress=events.append)
    first = events[0]
    # before the sampling: H stages x K * tries trajectories, and the bytes they take
    assert first["doing"] == "sampling beliefs" and first["beliefs"] == 7 * 6
    assert first["bytes"] == 7 * 6 * tiger.n_states * 8
    stages = events[1:]
    assert len(stages) == 2 * 7
    for i, event in enumerate(stages):
        assert event["pass"] == i // 7 and event["done"] == i % 7 + 1
        assert event["stage"] == 6 - i % 7 and event["bytes"] > 0
    assert [e["work"] for e in stages] == sorted(e["work"] for e in stages)
    assert stages[-1]["work"] == result.work
    best = int(np.argmax(result.stats["pass_values"]))
    built = [e["trees"] for e in stages if e["pass"] == best][::-1]
    assert built == result.stats["trees"]
