"""Finite-state controllers: exact gradient and values against independent references, the
planner vocabulary (SPEC 10), the deterministic work budget, and the one Monte Carlo path."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import decpomdp
import decpomdp.budget
import decpomdp.planning.controllers._restarts as restarts_module
import decpomdp.planning.controllers.planner as controllers_module
from decpomdp.budget import Budget, BudgetExceeded
from decpomdp.errors import ConfigError
from decpomdp.evaluation import evaluate
from decpomdp.planning import (
    PlanResult,
    optimize_controllers,
    solve_mmdp_finite,
)
from decpomdp.planning.controllers._restarts import _softmax
from decpomdp.planning.controllers._system import _evaluate
from decpomdp.planning.controllers.planner import ControllerResult, controllers
from decpomdp.planning.policies.acting import ControllerPolicy
from decpomdp.policy import Policy
from decpomdp.statistics import Summary

ALWAYS_LISTEN_50 = -2 * (1 - 0.95**50) / 0.05  # SPEC 7: -36.92
Z999 = 3.2905  # two-sided 99.9% normal quantile

# a small search that still runs every phase (local search, kicks, gradient steps)
SMALL = {"restarts": 3, "iterations": 20, "local_search": 60}


@pytest.fixture(scope="module")
def tiger95():
    return decpomdp.load("dectiger", discount=0.95).flatten()


@pytest.fixture(scope="module")
def tiger_plan(tiger95):
    """5-node controllers for the 50-step Dec-Tiger score (restart 5 of seed 0 escapes the
    always-listen optimum)."""
    return controllers(tiger95, 50, discount=0.95, seed=0, n_nodes=5, restarts=9)


@pytest.fixture(scope="module")
def tiger_controllers(tiger_plan):
    return tiger_plan.extra


def _reference_score(model, psi, eta, iota, gamma, horizon):
    """``sum_{t<H} gamma^t E[r_t]`` by backward induction over (node 1, node 2, state), with the
    model's arrays split per agent: independent of :func:`controller_system`'s forward
    propagation over the flattened chain."""
    A1, A2 = model.n_actions
    Z1, Z2 = model.n_observations
    S = model.n_states
    T = model.T.reshape(A1, A2, S, S)
    O = model.O.reshape(A1, A2, S, Z1, Z2)
    R = model.R.reshape(A1, A2, S)
    V = np.zeros((len(iota[0]), len(iota[1]), S))
    for _ in range(int(horizon)):
        # W[i, j, y, w, s'] = sum_{k, l} eta1[i, y, k] eta2[j, w, l] V[k, l, s']
        W = np.einsum("iyk,jwl,klt->ijywt", eta[0], eta[1], V)
        future = np.einsum("abst,abtyw,ijywt->ijabs", T, O, W)
        Q = R[None, None] + gamma * future
        V = np.einsum("ia,jb,ijabs->ijs", psi[0], psi[1], Q)
    return float(np.einsum("i,j,s,ijs->", iota[0], iota[1], model.b0, V))


def _arrays(result):
    """The controllers' arrays of an optimiser or planner result, for exact comparisons."""
    source = result.policy if isinstance(result, PlanResult) else result
    return [np.asarray(x) for x in (*source.psi, *source.eta, *source.iota)]


def _assert_same_run(a, b):
    assert a.value == b.value and a.budget == b.budget and a.work == b.work
    for x, y in zip(_arrays(a), _arrays(b)):
        np.testing.assert_array_equal(x, y)


# -- the objective and its gradient ------------------------------------------------------------


def test_gradient_matches_finite_differences(tiger95):
    rng = np.random.default_rng(0)
    N = 3
    psi = tuple(_softmax(rng.normal(size=(N, 3))) for _ in range(2))
    eta = tuple(_softmax(rng.normal(size=(N, 2, N))) for _ in range(2))
    iota = tuple(_softmax(rng.normal(size=N)) for _ in range(2))
    J, grads = _evaluate(tiger95, psi, eta, iota, 0.95, True)
    eps = 1e-6
    bumped = (psi[0], psi[1].copy())
    bumped[1][2, 1] += eps
    assert (_evaluate(tiger95, bumped, eta, iota, 0.95, False)[0] - J) / eps == pytest.approx(
        grads[0][1][2, 1], rel=1e-4
    )
    bumped = (eta[0].copy(), eta[1])
    bumped[0][1, 0, 2] += eps
    assert (_evaluate(tiger95, psi, bumped, iota, 0.95, False)[0] - J) / eps == pytest.approx(
        grads[1][0][1, 0, 2], rel=1e-4
    )
    bumped = (iota[0].copy(), iota[1])
    bumped[0][1] += eps
    assert (_evaluate(tiger95, psi, eta, bumped, 0.95, False)[0] - J) / eps == pytest.approx(
        grads[2][0][1], rel=1e-4
    )


def test_value_and_score_match_backward_induction(random_model):
    """On an asymmetric random model (2 and 3 actions, 2 and 3 observations), the linear
    solve's value and the forward H-step score equal an independent backward induction."""
    model = random_model(np.random.default_rng(3), 3, (2, 3), (2, 3), discount=0.9)
    r = optimize_controllers(model, 2, discount=0.9, seed=1, **SMALL)
    for H in (1, 2, 7):
        assert r.score(H) == pytest.approx(
            _reference_score(model, r.psi, r.eta, r.iota, 0.9, H), abs=1e-10)
    # 0.9^700 |R|max / 0.1 < 1e-30: the truncated sum is the infinite-horizon value
    assert r.value == pytest.approx(
        _reference_score(model, r.psi, r.eta, r.iota, 0.9, 700), abs=1e-9)


def test_dectiger_controllers_beat_always_listen(tiger_controllers):
    assert tiger_controllers.score(50) > ALWAYS_LISTEN_50 + 1.0
    assert tiger_controllers.value > -40.0  # always listen, infinite horizon
    # 0.95^800 * 100 / 0.05 < 1e-14: the 800-step score is the infinite-horizon value
    assert tiger_controllers.score(800) == pytest.approx(tiger_controllers.value, abs=1e-9)


def test_controller_arrays_are_distributions(tiger_controllers):
    r = tiger_controllers
    for k in range(2):
        np.testing.assert_allclose(r.psi[k].sum(axis=1), 1.0)
        np.testing.assert_allclose(r.eta[k].sum(axis=2), 1.0)
        np.testing.assert_allclose(r.iota[k].sum(), 1.0)
    assert r.n_nodes == 5 and r.restarts == 9 and r.seconds > 0
    assert r.budget is None and r.work_unit == "evaluations" and r.work > 0
    assert r.value == max(r.restart_values)  # the best restart, re-evaluated exactly
    assert r.to_dict()["n_nodes"] == 5


# -- the planner vocabulary ------------------------------------------------------------------


def test_planner_returns_a_plan_result_with_the_exact_score(random_model):
    model = random_model(np.random.default_rng(4), 3, (3, 2), (2, 2), discount=0.9)
    found = optimize_controllers(model, 2, discount=0.9, seed=5, **SMALL)
    r = controllers(model, 6, discount=0.9, seed=5, n_nodes=2, **SMALL)
    assert isinstance(r, PlanResult) and r.method == "controllers"
    assert isinstance(r.policy, ControllerPolicy) and isinstance(r.policy, Policy)
    assert r.horizon == 6 and r.discount == 0.9
    assert not r.optimal and math.isnan(r.upper) and r.budget is None and r.complete
    # the planner runs the optimiser's search: the same controllers, work and restarts
    for x, y in zip(_arrays(r), _arrays(found)):
        np.testing.assert_array_equal(x, y)
    assert r.work == found.work and r.work_unit == "evaluations"
    p = r.policy
    assert r.value == pytest.approx(_reference_score(model, p.psi, p.eta, p.iota, 0.9, 6),
                                    abs=1e-10)
    assert set(r.settings) == {"n_nodes", "restarts", "seed", "infinite_horizon_value",
                               "score50"}
    assert r.settings["restarts"] == 3 and r.settings["seed"] == 5
    assert r.settings["infinite_horizon_value"] == found.value
    assert r.settings["score50"] == pytest.approx(
        _reference_score(model, p.psi, p.eta, p.iota, 0.9, 50), abs=1e-10)
    assert r.stats["restart_values"] == found.restart_values
    record = json.loads(json.dumps(r.to_dict()))  # the plan JSON keys, JSON-ready
    assert record["method"] == "controllers" and record["score50"] == r.settings["score50"]


def test_infinite_horizon_planner_value_is_the_optimisers(tiger95):
    r = controllers(tiger95, None, discount=0.95, seed=2, n_nodes=2, **SMALL)
    found = optimize_controllers(tiger95, 2, discount=0.95, seed=2, **SMALL)
    assert r.horizon is None and r.value == found.value
    assert r.settings["infinite_horizon_value"] == r.value


def test_seed_may_be_a_generator_or_a_seed_sequence(tiger95):
    """A Generator seeded 7 gives the stream of seed 7; a SeedSequence is recorded by its
    entropy; a Generator (whose state no record can name) as None."""
    by_int = controllers(tiger95, 10, discount=0.95, seed=7, n_nodes=2, **SMALL)
    by_gen = controllers(tiger95, 10, discount=0.95, seed=np.random.default_rng(7), n_nodes=2,
                         **SMALL)
    _assert_same_run(by_int, by_gen)
    assert by_gen.settings["seed"] is None
    by_seq = controllers(tiger95, 10, discount=0.95, seed=np.random.SeedSequence(7), n_nodes=2,
                         **SMALL)
    assert by_seq.settings["seed"] == 7


def test_evaluate_confirms_the_exact_50_step_value(tiger95, tiger_plan):
    """The one Monte Carlo path agrees with the exact 50-step value within its 99.9% CI."""
    r = tiger_plan
    assert r.value == r.settings["score50"] and r.value > ALWAYS_LISTEN_50 + 1.0
    scores = evaluate(tiger95, r.policy, test_steps=50, episodes=2500, discount=0.95, seed=11)
    summary = Summary.of(scores)
    assert summary.stderr > 0.1  # stochastic controllers: the check has something to check
    assert abs(summary.mean - r.value) <= Z999 * summary.stderr, (summary, r.value)


def test_grid_score_is_below_the_mmdp_bound():
    grid = decpomdp.load("paper-grid").flatten()
    r = controllers(grid, 50, discount=0.95, n_nodes=2, restarts=2, iterations=40, seed=0)
    bound = solve_mmdp_finite(grid, 50, 0.95).value
    assert bound == pytest.approx(37.45, abs=0.01)
    assert r.value < bound
    summary = Summary.of(evaluate(grid, r.policy, test_steps=50, episodes=800, discount=0.95,
                                  seed=3))
    assert abs(summary.mean - r.value) <= Z999 * summary.stderr, (summary, r.value)


def test_progress_says_what_is_built_then_each_restart(tiger95):
    events = []
    r = controllers(tiger95, 5, discount=0.95, n_nodes=3, progress=events.append, **SMALL)
    order = 3 * 3 * tiger95.n_states
    assert "order 18" in events[0]["building"] and events[0]["bytes"] >= 6 * order * order * 8
    done = [e for e in events if "done" in e]
    assert [e["done"] for e in done] == [1, 2, 3]
    works = [e["work"] for e in done]
    assert works == sorted(works) and works[-1] == r.work


@pytest.mark.parametrize(
    "bad",
    [
        {"discount": 1.0},
        {"discount": -0.1},
        {"discount": float("nan")},
        {"horizon": 0},
        {"horizon": 2.5},
        {"n_nodes": 0},
        {"n_nodes": 1.5},
        {"restarts": 0},
        {"iterations": -1},
        {"learning_rate": 0.0},
        {"local_search": -1},
        {"work_limit": 0},
        {"time_limit": -1.0},
        {"memory_limit": 0},
        {"seed": -1},
        {"seed": "zero"},
        {"budget": Budget(), "work_limit": 10},
    ],
)
def test_bad_settings_raise_config_error(tiger95, bad):
    kwargs = {"discount": 0.95, "n_nodes": 2, **bad}
    horizon = kwargs.pop("horizon", 10)
    with pytest.raises(ConfigError):
        controllers(tiger95, horizon, **kwargs)
    if "horizon" not in bad:
        n_nodes = kwargs.pop("n_nodes")
        with pytest.raises(ConfigError):
            optimize_controllers(tiger95, n_nodes, **kwargs)


def test_a_search_with_no_move_to_try_ends(random_model):
    """One action per agent and one node: the local search has no move (earlier releases
    kicked and climbed for ever); the only controllers are returned, with their exact value."""
    model = random_model(np.random.default_rng(6), 3, (1, 1), (2, 2), discount=0.9)
    r = controllers(model, 4, discount=0.9, n_nodes=1, restarts=2, iterations=3)
    assert r.budget is None and r.settings["restarts"] == 2
    p = r.policy
    assert r.value == pytest.approx(_reference_score(model, p.psi, p.eta, p.iota, 0.9, 4),
                                    abs=1e-12)


def test_undiscounted_file_and_three_agents_are_refused(random_model):
    with pytest.raises(ConfigError, match="discount"):
        optimize_controllers(decpomdp.load("dectiger"), 2)  # the file's discount is 1
    three = random_model(np.random.default_rng(0), 2, (2, 2, 2), (2, 2, 2))
    with pytest.raises(ConfigError, match="two agents"):
        controllers(three, 3, n_nodes=1)


# -- the work budget ---------------------------------------------------------------------------


def test_work_counts_every_evaluation_and_the_default_is_finite(tiger95, monkeypatch):
    """Without any limit the search ends by itself (restarts and iterations bound it) and its
    work is the number of evaluations it made (all but the final re-evaluation)."""
    calls = {"n": 0}
    real = controllers_module._evaluate

    def counting(*args, **kwargs):
        calls["n"] += 1
        return real(*args, **kwargs)

    monkeypatch.setattr(controllers_module, "_evaluate", counting)  # the final re-evaluation
    monkeypatch.setattr(restarts_module, "_evaluate", counting)  # the search's
    r = optimize_controllers(tiger95, 2, discount=0.95, seed=3, **SMALL)
    assert r.budget is None and r.restarts == 3
    assert r.work == calls["n"] - 1
    # each restart: at most 2 local_search + 1 evaluations of the local search, the start,
    # then one per gradient step
    assert 3 * (SMALL["iterations"] + 1) < r.work <= 3 * (2 * SMALL["local_search"]
                                                         + SMALL["iterations"] + 2)
    again = optimize_controllers(tiger95, 2, discount=0.95, seed=3, **SMALL)
    _assert_same_run(r, again)


def test_a_work_limit_stops_at_the_same_evaluation_on_any_clock(tiger95, slow_machine):
    """A work-budgeted run is bit-identical twice and on a machine 100x slower (a clock that
    runs 100x fast), where a time-limited run of the same search is cut."""
    full = optimize_controllers(tiger95, 2, discount=0.95, seed=1, **SMALL)
    limit = full.work // 2

    def run(**budget):
        return controllers(tiger95, 20, discount=0.95, seed=1, n_nodes=2, **SMALL, **budget)

    first = run(work_limit=limit, time_limit=1e6)
    assert first.budget == "work" and first.work == limit and first.complete
    _assert_same_run(first, run(work_limit=limit, time_limit=1e6))
    slow_machine(100.0)
    _assert_same_run(first, run(work_limit=limit, time_limit=1e6))
    # 40 restarts take seconds; 5 s on this clock are 50 ms of real time
    cut = controllers(tiger95, 20, discount=0.95, seed=1, n_nodes=2,
                      **{**SMALL, "restarts": 40}, time_limit=5.0)
    assert cut.budget == "time" and not cut.complete and cut.settings["restarts"] < 40
    p = cut.policy  # a time stop still returns controllers, with their exact value
    assert cut.value == pytest.approx(_reference_score(tiger95, p.psi, p.eta, p.iota, 0.95, 20),
                                      abs=1e-9)


def test_a_stopped_search_keeps_the_best_controllers_so_far(tiger95):
    """Every work limit returns controllers whose value is the best of the restarts it ran,
    never below what a smaller limit returned (the search path does not depend on it)."""
    values = []
    for limit in (1, 40, 120, 240):
        r = optimize_controllers(tiger95, 2, discount=0.95, seed=1, work_limit=limit, **SMALL)
        assert r.budget == "work" and r.work == limit and r.restarts >= 1
        assert r.value == max(r.restart_values)
        assert r.value == pytest.approx(
            _reference_score(tiger95, r.psi, r.eta, r.iota, 0.95, 800), abs=1e-9)
        values.append(r.value)
    # (a local search's returned controllers may sit up to its 1e-10 plateau tolerance below
    # the best it evaluated)
    assert all(b >= a - 1e-9 * max(1.0, abs(a)) for a, b in zip(values, values[1:]))


def test_a_budget_with_no_room_raises(tiger95):
    with pytest.raises(BudgetExceeded) as info:
        optimize_controllers(tiger95, 2, discount=0.95, memory_limit=1024)
    assert info.value.budget == "memory"


def _counting_controller(margin: int):
    """SPEC 7's counting controller: count hear-left minus hear-right, open the far door at
    +-margin and restart the count; node 0 is the count 0."""
    order = [0] + [p for p in range(-margin, margin + 1) if p != 0]
    idx = {p: i for i, p in enumerate(order)}
    N = len(order)
    act = np.zeros(N, int)
    nxt = np.zeros((N, 2), int)
    for p, i in idx.items():
        if abs(p) == margin:
            act[i] = 2 if p > 0 else 1  # count +margin: tiger heard left, open right
            nxt[i] = idx[0]
        else:
            nxt[i] = (idx[p + 1], idx[p - 1])
    one_hot = np.eye(max(3, N))
    psi = (one_hot[act][:, :3],) * 2
    eta = (np.eye(N)[nxt],) * 2
    iota = (np.eye(N)[0],) * 2
    return psi, eta, iota


def test_counting_controllers_landmark(tiger95):
    """SPEC 7: margin-3 counting controllers score about 11.1 (exactly 10.874 here)."""
    psi, eta, iota = _counting_controller(3)
    value = _evaluate(tiger95, psi, eta, iota, 0.95, False)[0]
    r = ControllerResult(value, 7, psi, eta, iota, 0.95, 0, [], 0.0, _model=tiger95)
    assert r.score(50) == pytest.approx(10.874, abs=1e-3)
    assert r.score(50) == pytest.approx(_reference_score(tiger95, psi, eta, iota, 0.95, 50),
                                        abs=1e-10)
    summary = Summary.of(evaluate(tiger95, ControllerPolicy(psi, eta, iota), test_steps=50,
                                  episodes=1500, discount=0.95, seed=5))
    assert abs(summary.mean - r.score(50)) <= Z999 * summary.stderr


def test_cli_controllers(capsys):
    from decpomdp.cli import main

    argv = ["plan", "dectiger", "--controller-size", "2", "--discount", "0.95", "--restarts", "2",
            "--iterations", "10", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("value", "score50", "n_nodes", "discount", "seconds"):
        assert key in out
    assert out["n_nodes"] == 2 and out["discount"] == 0.95
