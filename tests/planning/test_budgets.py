"""Every planner keeps its work, time and memory budget and returns the best policy found so
far; a work budget stops at the same place on every machine (SPEC 10)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import decpomdp
import decpomdp.budget as budget_module
from decpomdp.budget import Budget, BudgetExceeded, resident_memory
from decpomdp.cli import main
from decpomdp.errors import ConfigError
from decpomdp.planning import (
    brute_force,
    evaluate_policy,
    gmaa_ice,
    jesp,
    optimize_controllers,
)
from decpomdp.planning.bayes import stages as stages_module


@pytest.fixture
def growing_memory(monkeypatch):
    """Resident memory that grows by 1 MiB per reading: a budget of ``n`` MiB above the
    start runs out after ``n`` checks, deterministically."""
    state = {"calls": 0}

    def fake() -> int:
        state["calls"] += 1
        return 2**30 + state["calls"] * 2**20

    monkeypatch.setattr(budget_module, "resident_memory", fake)

    def limit(mib: int) -> int:
        return 2**30 + mib * 2**20

    return limit


def _model(name: str):
    return decpomdp.load(name).flatten()


def _check_lower_bound(model, result, discount):
    """The reported value is the exact value of the returned policy."""
    assert evaluate_policy(model, result.policy, discount) == pytest.approx(result.value, abs=1e-9)


# -- memory -----------------------------------------------------------------------------


def test_exact_planner_below_its_memory_need_names_the_budget():
    model = _model("dectiger")
    result = gmaa_ice(model, 6, discount=1.0, memory_limit=resident_memory() // 2)
    assert result.budget == "memory" and result.stats["budget"] == "memory"
    assert not result.optimal
    _check_lower_bound(model, result, 1.0)
    assert result.upper >= 10.381624999999936 - 1e-9  # the optimum, still bounded


def test_exact_planner_keeps_its_incumbent_when_memory_runs_out_mid_search(growing_memory):
    model = _model("dectiger")
    result = gmaa_ice(model, 6, discount=1.0, memory_limit=growing_memory(200))
    assert result.budget == "memory" and not result.optimal
    _check_lower_bound(model, result, 1.0)
    # the dive found a real policy before the budget ended the search
    assert result.value > -12.0  # always listening scores -12
    assert result.value <= 10.381624999999936 + 1e-9 <= result.upper + 2e-9


def test_memory_error_inside_the_search_becomes_a_memory_budget(monkeypatch):
    def boom(P):
        raise MemoryError("Unable to allocate 8.00 GiB")

    monkeypatch.setattr(stages_module, "cluster_types", boom)  # in GMAA*-ICE's next stage
    model = _model("dectiger")
    result = gmaa_ice(model, 4, discount=1.0)
    assert result.budget == "memory" and not result.optimal
    _check_lower_bound(model, result, 1.0)
    assert np.isfinite(result.upper) and result.upper >= 4.80275515625


def test_jesp_keeps_its_best_policy_when_memory_runs_out(growing_memory):
    model = _model("dectiger")
    result = jesp(model, 4, discount=1.0, restarts=50, seed=0, memory_limit=growing_memory(40))
    assert result.budget == "memory"
    assert result.stats["restarts"] < 50
    _check_lower_bound(model, result, 1.0)


def test_brute_force_below_its_memory_need_is_not_optimal():
    model = _model("dectiger")
    result = brute_force(model, 3, discount=1.0, memory_limit=resident_memory() // 2)
    assert result.budget == "memory" and not result.optimal
    _check_lower_bound(model, result, 1.0)


def test_controllers_keep_the_best_so_far_or_say_why_not(growing_memory):
    model = _model("dectiger")
    result = optimize_controllers(
        model, 2, discount=0.9, restarts=5, iterations=200, seed=0,
        memory_limit=growing_memory(60),
    )
    assert result.budget == "memory" and result.restarts < 5
    assert np.isfinite(result.value)


def test_controllers_with_no_room_at_all_raise_the_library_error():
    with pytest.raises(BudgetExceeded) as info:
        optimize_controllers(_model("dectiger"), 2, discount=0.9, memory_limit=1024)
    assert info.value.budget == "memory"


# -- time ---------------------------------------------------------------------------------


def _within(limit: float, elapsed: float) -> bool:
    return elapsed <= limit * 1.1 + 2.0


@pytest.mark.parametrize(
    "run",
    [
        lambda m, b: gmaa_ice(m["dectiger"], 8, discount=1.0, budget=b),
        lambda m, b: gmaa_ice(m["GridSmall"], 8, discount=1.0, budget=b),
        lambda m, b: jesp(m["GridSmall"], 7, discount=1.0, restarts=1000, seed=0, budget=b),
        lambda m, b: brute_force(m["dectiger"], 3, discount=1.0, exhaustive=True, budget=b),
    ],
    ids=["exact-dectiger-8", "exact-gridsmall-8", "jesp", "bruteforce"],
)
def test_a_tiny_time_limit_returns_within_the_limit(run, ticking_clock):
    """On a clock that ticks at each read, "within the limit" counts the planner's checks
    after the limit passed: a planner that stopped promptly reads it only a few more times."""
    models = {name: _model(name) for name in ("dectiger", "GridSmall")}
    limit = 0.5
    start = ticking_clock.now()
    result = run(models, Budget(time_limit=limit))
    elapsed = ticking_clock.now() - start
    assert _within(limit, elapsed), elapsed
    assert result.budget == "time" and not result.optimal
    if not np.isnan(result.upper):
        assert result.upper >= result.value - 1e-9


def test_time_limited_results_carry_the_exact_value_of_their_policy(ticking_clock):
    model = _model("dectiger")
    result = gmaa_ice(model, 7, discount=1.0, time_limit=1.0)
    assert result.budget == "time"
    _check_lower_bound(model, result, 1.0)
    assert result.upper >= result.value


def test_controllers_time_limit(ticking_clock):
    model = _model("paper-grid")
    start = ticking_clock.now()
    result = optimize_controllers(model, 3, discount=0.95, restarts=20, seed=0, time_limit=1.0)
    assert _within(1.0, ticking_clock.now() - start)
    assert result.budget == "time"


def test_budget_and_limits_are_exclusive_and_checked():
    model = _model("dectiger")
    with pytest.raises(ConfigError, match="either budget"):
        gmaa_ice(model, 2, budget=Budget(time_limit=1.0), time_limit=2.0)
    with pytest.raises(ConfigError, match="either budget"):
        brute_force(model, 2, budget=Budget(), work_limit=5)
    with pytest.raises(ConfigError, match="time_limit"):
        jesp(model, 2, time_limit=-1.0)
    with pytest.raises(ConfigError, match="memory_limit"):
        brute_force(model, 2, memory_limit=0)
    with pytest.raises(ConfigError, match="work_limit"):
        gmaa_ice(model, 2, work_limit=2.5)


def test_no_budget_reached_reports_none():
    result = gmaa_ice(_model("dectiger"), 3, discount=1.0, time_limit=60.0)
    assert result.optimal and result.budget is None and result.stats["budget"] is None


# -- work ----------------------------------------------------------------------------------


@pytest.fixture
def fast_clock(slow_machine):
    """The budgets' clock running 100 times fast: the machine looks 100 times slower."""
    slow_machine(100.0)


def _fingerprint(result) -> tuple:
    """Everything of a result but its seconds: value, upper bound, policy, counters, work."""
    policy = json.dumps(result.policy.to_dict(), sort_keys=True)
    return (result.value, repr(result.upper), result.budget, result.work, policy,
            json.dumps(result.stats, sort_keys=True, default=str))


def test_a_binding_work_limit_gives_the_same_result_on_a_slow_machine(slow_machine):
    model = _model("dectiger")
    full = gmaa_ice(model, 6, discount=1.0)
    assert full.optimal and full.work > 50
    limit = full.work // 3  # binds: the search needs three times as much
    first = gmaa_ice(model, 6, discount=1.0, work_limit=limit)
    second = gmaa_ice(model, 6, discount=1.0, work_limit=limit)
    slow_machine(100.0)
    slow = gmaa_ice(model, 6, discount=1.0, work_limit=limit)
    assert first.budget == "work" and first.work == limit and not first.optimal
    assert first.complete  # a work stop is deterministic: fit for a cache
    assert _fingerprint(first) == _fingerprint(second) == _fingerprint(slow)
    assert first.value <= full.value <= first.upper
    _check_lower_bound(model, first, 1.0)


def test_a_time_limit_on_a_slow_machine_cuts_the_search(fast_clock):
    model = _model("dectiger")
    # 5 s on the budget's clock, 0.05 s of real time: far less than the optimal search of
    # horizon 7 takes (its optimum, 9.9935 at masplan.org, needs minutes)
    result = gmaa_ice(model, 7, discount=1.0, time_limit=5.0)
    assert result.budget == "time" and not result.optimal and not result.complete
    assert result.upper >= 9.9935 - 1e-4 and result.upper >= result.value
    _check_lower_bound(model, result, 1.0)


def test_more_work_never_gives_a_worse_result():
    """A work-limited run is a prefix of the unlimited one: the incumbent only rises and
    the open bound only falls as the limit grows, and the exact limit does not bind."""
    model = _model("dectiger")
    full = gmaa_ice(model, 5, discount=1.0)
    optimum = 7.026450983203114  # golden value (MADP)
    assert full.value == pytest.approx(optimum, abs=1e-9)
    runs = [gmaa_ice(model, 5, discount=1.0, work_limit=k) for k in range(1, full.work + 1)]
    for k, run in enumerate(runs[:-1], start=1):
        assert run.budget == "work" and run.work == k
        assert run.value <= optimum + 1e-9 <= run.upper + 2e-9
    assert all(a.value <= b.value for a, b in zip(runs, runs[1:]))
    assert all(a.upper >= b.upper - 1e-12 for a, b in zip(runs, runs[1:]))
    assert runs[-1].optimal and runs[-1].budget is None
    assert _fingerprint(runs[-1]) == _fingerprint(full)


def test_work_is_checked_before_time():
    """Out of work and out of time at once, the planners name the work budget, the one
    that stops a run at the same place on every machine."""
    model = _model("dectiger")

    def spent() -> Budget:
        budget = Budget(time_limit=1.0, work_limit=3)
        budget.start -= 10.0  # its time ran out long ago
        budget.work = 3  # and so did its work
        return budget

    for run in (
        lambda b: gmaa_ice(model, 3, discount=1.0, budget=b),
        lambda b: jesp(model, 3, discount=1.0, restarts=2, budget=b),
        lambda b: brute_force(model, 2, discount=1.0, budget=b),
    ):
        result = run(spent())
        assert result.budget == "work" and result.work == 0
        _check_lower_bound(model, result, 1.0)


def test_jesp_work_limit_is_deterministic_and_counts_best_responses(fast_clock):
    model = _model("dectiger")
    full = jesp(model, 4, discount=1.0, restarts=6, seed=3)
    assert full.work == 2 * sum(full.stats["rounds"])
    limit = full.work // 2
    a = jesp(model, 4, discount=1.0, restarts=6, seed=3, work_limit=limit)
    b = jesp(model, 4, discount=1.0, restarts=6, seed=3, work_limit=limit)
    assert a.budget == "work" and a.work == limit and a.stats["restarts"] < 6
    assert _fingerprint(a) == _fingerprint(b)
    # the finished restarts are the unlimited run's first ones
    done = a.stats["restarts"]
    assert a.stats["restart_values"] == full.stats["restart_values"][:done]
    assert a.value <= full.value
    _check_lower_bound(model, a, 1.0)


def test_brute_force_work_limit_is_deterministic(fast_clock):
    model = _model("dectiger")
    a = brute_force(model, 3, discount=1.0, work_limit=300)
    b = brute_force(model, 3, discount=1.0, work_limit=300)
    assert a.budget == b.budget == "work" and a.work == a.stats["evaluated"] == 300
    assert _fingerprint(a) == _fingerprint(b)
    _check_lower_bound(model, a, 1.0)


def test_work_spent_from_a_shared_budget_is_what_this_call_spent():
    model = _model("dectiger")
    budget = Budget(work_limit=10_000)
    first = gmaa_ice(model, 4, discount=1.0, budget=budget)
    second = jesp(model, 3, discount=1.0, restarts=2, seed=0, budget=budget)
    assert first.optimal and second.budget is None
    assert budget.work == first.work + second.work
    assert second.work == 2 * sum(second.stats["rounds"])


# -- the CLI --------------------------------------------------------------------------------


def test_cli_names_the_budget_on_stderr_and_still_prints_json(capsys):
    argv = ["plan", "dectiger", "--horizon", "5", "--discount", "1", "--memory-limit", "1K"]
    assert main(argv + ["--json", "--quiet"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert out["budget"] == "memory" and out["optimal"] is False
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "memory budget" in err[0]


def test_cli_budget_key_is_null_when_none_ran_out(capsys):
    argv = ["plan", "dectiger", "--horizon", "3", "--discount", "1", "--memory-limit", "8G"]
    assert main(argv + ["--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["budget"] is None
    assert captured.err == ""


@pytest.mark.parametrize("value", ["lots", "0", "4T"])
def test_cli_rejects_a_bad_memory_limit(capsys, value):
    assert main(["plan", "dectiger", "--horizon", "2", "--memory-limit", value]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--memory-limit" in err[0]
