"""Every planner keeps its time and memory budget and returns the best policy found so far."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

import decpomdp
import decpomdp.budget as budget_module
from decpomdp.budget import Budget, BudgetExceeded, resident_memory
from decpomdp.cli import main
from decpomdp.planning import (
    brute_force,
    evaluate_policy,
    gmaa_ice,
    jesp,
    optimize_controllers,
)
from decpomdp.planning import gmaa as gmaa_module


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
    result = gmaa_ice(model, 6, 1.0, memory_limit=resident_memory() // 2)
    assert result.budget == "memory" and result.stats["budget"] == "memory"
    assert not result.optimal
    _check_lower_bound(model, result, 1.0)
    assert result.upper_bound >= 10.381624999999936 - 1e-9  # the optimum, still bounded


def test_exact_planner_keeps_its_incumbent_when_memory_runs_out_mid_search(growing_memory):
    model = _model("dectiger")
    result = gmaa_ice(model, 6, 1.0, memory_limit=growing_memory(200))
    assert result.budget == "memory" and not result.optimal
    _check_lower_bound(model, result, 1.0)
    # the dive found a real policy before the budget ended the search
    assert result.value > -12.0  # always listening scores -12
    assert result.value <= 10.381624999999936 + 1e-9 <= result.upper_bound + 2e-9


def test_memory_error_inside_the_search_becomes_a_memory_budget(monkeypatch):
    def boom(P):
        raise MemoryError("Unable to allocate 8.00 GiB")

    monkeypatch.setattr(gmaa_module, "cluster_types", boom)
    model = _model("dectiger")
    result = gmaa_ice(model, 4, 1.0)
    assert result.budget == "memory" and not result.optimal
    _check_lower_bound(model, result, 1.0)
    assert np.isfinite(result.upper_bound) and result.upper_bound >= 4.80275515625


def test_jesp_keeps_its_best_policy_when_memory_runs_out(growing_memory):
    model = _model("dectiger")
    result = jesp(model, 4, 1.0, restarts=50, rng=0, memory_limit=growing_memory(40))
    assert result.budget == "memory"
    assert result.stats["restarts"] < 50
    _check_lower_bound(model, result, 1.0)


def test_brute_force_below_its_memory_need_is_not_optimal():
    model = _model("dectiger")
    result = brute_force(model, 3, 1.0, memory_limit=resident_memory() // 2)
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
        lambda m, b: gmaa_ice(m["dectiger"], 8, 1.0, budget=b),
        lambda m, b: gmaa_ice(m["GridSmall"], 8, 1.0, budget=b),
        lambda m, b: jesp(m["GridSmall"], 7, 1.0, restarts=1000, rng=0, budget=b),
        lambda m, b: brute_force(m["dectiger"], 3, 1.0, budget=b),
    ],
    ids=["exact-dectiger-8", "exact-gridsmall-8", "jesp", "bruteforce"],
)
def test_a_tiny_time_limit_returns_within_the_limit(run):
    models = {name: _model(name) for name in ("dectiger", "GridSmall")}
    limit = 0.5
    start = time.perf_counter()
    result = run(models, Budget(time_limit=limit))
    elapsed = time.perf_counter() - start
    assert _within(limit, elapsed), elapsed
    assert result.budget == "time" and not result.optimal
    if not np.isnan(result.upper_bound):
        assert result.upper_bound >= result.value - 1e-9


def test_time_limited_results_carry_the_exact_value_of_their_policy():
    model = _model("dectiger")
    result = gmaa_ice(model, 7, 1.0, time_limit=1.0)
    assert result.budget == "time"
    _check_lower_bound(model, result, 1.0)
    assert result.upper_bound >= result.value


def test_controllers_time_limit():
    model = _model("paper-grid")
    start = time.perf_counter()
    result = optimize_controllers(model, 3, discount=0.95, restarts=20, seed=0, time_limit=1.0)
    assert _within(1.0, time.perf_counter() - start)
    assert result.budget == "time"


def test_budget_and_limits_are_exclusive_and_checked():
    model = _model("dectiger")
    with pytest.raises(ValueError, match="either budget"):
        gmaa_ice(model, 2, budget=Budget(time_limit=1.0), time_limit=2.0)
    with pytest.raises(ValueError, match="time_limit"):
        jesp(model, 2, time_limit=-1.0)
    with pytest.raises(ValueError, match="memory_limit"):
        brute_force(model, 2, memory_limit=0)


def test_no_budget_reached_reports_none():
    result = gmaa_ice(_model("dectiger"), 3, 1.0, time_limit=60.0)
    assert result.optimal and result.budget is None and result.stats["budget"] is None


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
