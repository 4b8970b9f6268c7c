"""The centralized POMDP bound against exhaustive search, the golden Dec-POMDP optima, the MMDP,
Monte Carlo simulation of its policy (and the old simulation loop, bit for bit), its work, time
and memory budgets, the flat-size estimate of factored models, its progress reports, and the
sawtooth kernel against its twin."""

from __future__ import annotations

import csv
import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import decpomdp
from decpomdp.budget import Budget, BudgetExceeded
from decpomdp.errors import ConfigError
from decpomdp.evaluation import evaluate
from decpomdp.planning import solve_mmdp_finite
from decpomdp.planning.relaxations._pomdp_kernels import sawtooth_kernel, sawtooth_reference
from decpomdp.planning.relaxations.pomdp import (
    CentralizedBound,
    CentralizedPolicy,
    bound_nbytes,
    pomdp_bound,
)
from decpomdp.planning.result import PlanResult
from decpomdp.policy import Policy

GOLDEN = Path(__file__).parents[1] / "golden_values.csv"
_MODELS: dict[str, object] = {}


def _model(name: str):
    if name not in _MODELS:
        _MODELS[name] = decpomdp.load(name).flatten()
    return _MODELS[name]


def belief_tree_optimum(model, horizon: int, gamma: float, belief=None) -> float:
    """Exhaustive search over centralized policy trees from b0, one subtree per (a, z) branch.

    ``V_k(b) = max_a [b . R_a + gamma sum_z P(z | b, a) V_{k-1}(b^{a,z})]`` expanded over every
    action and observation: the best tree's value, with no point sets and no bounds.
    """
    T, O, R = model.T, model.O, model.R

    def value(b: np.ndarray, k: int) -> float:
        if k == 0:
            return 0.0
        best = -np.inf
        for a in range(T.shape[0]):
            predicted = b @ T[a]
            v = float(b @ R[a])
            for z in range(O.shape[2]):
                tau = predicted * O[a, :, z]
                p = tau.sum()
                if p > 0.0:
                    v += gamma * p * value(tau / p, k - 1)
            best = max(best, v)
        return best

    return value(model.b0 if belief is None else belief, horizon)


def tree_enumeration_optimum(model, horizon: int, gamma: float) -> float:
    """``max over every centralized policy tree of its value at b0``, trees listed one by one."""
    A, S = model.R.shape
    Z = model.O.shape[2]
    M = model.T[:, None, :, :] * model.O.transpose(0, 2, 1)[:, :, None, :]  # (A, Z, S, S)
    values = [np.zeros(S)]
    for _ in range(horizon):
        values = [
            model.R[a] + gamma * sum(M[a, z] @ values[f[z]] for z in range(Z))
            for a in range(A)
            for f in itertools.product(range(len(values)), repeat=Z)
        ]
    return max(float(v @ model.b0) for v in values)


def test_reference_searches_agree(random_model):
    model = random_model(np.random.default_rng(5), 2, (2, 1), (2, 1), 0.9)
    for h in (1, 2, 3):
        assert belief_tree_optimum(model, h, 0.9) == pytest.approx(
            tree_enumeration_optimum(model, h, 0.9), abs=1e-10
        )


@pytest.mark.parametrize("horizon", [1, 2, 3])
@pytest.mark.parametrize("gamma", [1.0, 0.95])
def test_dectiger_equals_exhaustive_search(horizon, gamma):
    model = _model("dectiger")
    exact = belief_tree_optimum(model, horizon, gamma)
    result = pomdp_bound(model, horizon, discount=gamma, gap=0.0)
    assert result.extra.converged and result.budget is None
    assert result.value == pytest.approx(exact, abs=1e-9)
    assert result.upper == pytest.approx(exact, abs=1e-9)


@pytest.mark.parametrize("interpolation", ["fib", "corner"])
def test_bounds_hold_at_arbitrary_beliefs_and_stages(interpolation):
    # after FIB tightening (every iteration) and a few batches, not converged
    model = _model("dectiger")
    result = pomdp_bound(model, 5, discount=0.9, gap=0.0, tighten=1, max_iterations=2, batch=4,
                         simulated=4, interpolation=interpolation)
    rng = np.random.default_rng(0)
    for belief in [*np.eye(2), *rng.dirichlet([0.5, 0.5], size=3)]:
        for steps in range(0, 4):
            exact = belief_tree_optimum(model, steps, 0.9, belief)
            lower, upper = result.extra.bounds_at(belief, steps)
            assert lower <= exact + 1e-9 <= upper + 2e-9


def test_upper_values_is_the_batch_of_bounds_at_and_positively_homogeneous():
    model = _model("dectiger")
    result = pomdp_bound(model, 5, discount=0.9, gap=0.0, tighten=1, max_iterations=2, batch=4,
                         simulated=4)
    rng = np.random.default_rng(1)
    beliefs = np.vstack([np.eye(2), rng.dirichlet([0.5, 0.5], size=5)])
    for steps in range(0, 6):
        batch = result.extra.upper_values(steps, beliefs)
        one = [result.extra.bounds_at(b, steps)[1] for b in beliefs]
        np.testing.assert_allclose(batch, one, rtol=0, atol=1e-12)
        scale = rng.uniform(0.1, 3.0, size=len(beliefs))
        np.testing.assert_allclose(result.extra.upper_values(steps, beliefs * scale[:, None]),
                                   scale * batch, rtol=1e-12, atol=1e-12)
    with pytest.raises(ConfigError, match="steps must be an integer in"):
        result.extra.upper_values(6, beliefs)
    with pytest.raises(ConfigError, match="2-d array"):
        result.extra.upper_values(1, beliefs[0])


def test_corner_interpolation_also_reaches_the_optimum():
    model = _model("dectiger")
    result = pomdp_bound(model, 3, discount=1.0, gap=0.0, interpolation="corner")
    assert result.value == pytest.approx(13.0154875, abs=1e-9)
    assert result.upper == pytest.approx(13.0154875, abs=1e-9)


@settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    seed=st.integers(0, 10_000),
    n_states=st.integers(1, 3),
    actions=st.tuples(st.integers(1, 2), st.integers(1, 2)),
    observations=st.tuples(st.integers(1, 2), st.integers(1, 2)),
    horizon=st.integers(1, 3),
    gamma=st.sampled_from([0.0, 0.5, 1.0]),
    tighten=st.sampled_from([0, 1, 3]),
    spread=st.sampled_from([0.0, 0.5, 1.0]),
)
def test_random_tiny_models_equal_exhaustive_search(
    random_model, seed, n_states, actions, observations, horizon, gamma, tighten, spread
):
    model = random_model(np.random.default_rng(seed), n_states, actions, observations, 0.9)
    exact = belief_tree_optimum(model, horizon, gamma)
    loose = pomdp_bound(model, horizon, discount=gamma, gap=0.5, seed=seed, tighten=tighten,
                        max_iterations=1, batch=2, simulated=2)
    assert loose.value <= exact + 1e-9 <= loose.upper + 2e-9
    for steps in range(horizon + 1):
        for belief in np.eye(model.n_states):
            lower, upper = loose.extra.bounds_at(belief, steps)
            assert lower <= belief_tree_optimum(model, steps, gamma, belief) + 1e-9 <= upper + 2e-9
    tight = pomdp_bound(model, horizon, discount=gamma, gap=0.0, seed=seed, tighten=tighten,
                        spread=spread)
    assert tight.extra.converged
    assert tight.value == pytest.approx(exact, abs=1e-8)
    assert tight.upper == pytest.approx(exact, abs=1e-8)


def _golden_rows():
    lines = [line for line in GOLDEN.read_text().splitlines() if not line.startswith("#")]
    rows = []
    for r in csv.DictReader(lines):
        if int(r["horizon"]) <= 6 and r["problem"] in ("dectiger", "recycling", "GridSmall",
                                                        "broadcastChannel", "paper-grid"):
            rows.append((r["problem"], float(r["discount"]), int(r["horizon"]), float(r["value"])))
    return rows


def test_golden_rows_include_the_issue_cases():
    keys = {(p, g, h): v for p, g, h, v in _golden_rows()}
    assert keys[("dectiger", 1.0, 3)] == pytest.approx(5.1908125)
    assert keys[("dectiger", 1.0, 4)] == pytest.approx(4.80275515625)
    assert keys[("dectiger", 1.0, 6)] == pytest.approx(10.381625)


@pytest.mark.parametrize("row", _golden_rows(), ids=lambda r: f"{r[0]}-g{r[1]:g}-h{r[2]}")
def test_brackets_the_decentralized_optimum_and_stays_below_the_mmdp(row):
    name, gamma, horizon, optimum = row
    model = _model(name)
    result = pomdp_bound(model, horizon, discount=gamma, gap=0.01, time_limit=20)
    mmdp = solve_mmdp_finite(model, horizon, gamma).value
    assert result.value <= result.upper + 1e-9
    assert result.upper >= optimum - 1e-9  # no decentralized policy beats the bound
    assert result.upper <= mmdp + 1e-9  # and it is tighter than full observability
    assert result.value <= mmdp + 1e-9


def test_plans_are_exact_values_of_their_conditional_plans():
    model = _model("dectiger")
    result = pomdp_bound(model, 6, discount=0.95, gap=0.0)
    plans = result.extra._plans
    M = model.T[:, None, :, :] * model.O.transpose(0, 2, 1)[:, :, None, :]
    for k in range(1, 7):
        for i, alpha in enumerate(plans.alpha[k]):
            a = plans.action[k][i]
            rebuilt = model.R[a] + 0.95 * sum(
                M[a, z] @ plans.alpha[k - 1][plans.succ[k][i, z]] for z in range(M.shape[1])
            )
            np.testing.assert_allclose(alpha, rebuilt, atol=1e-9)
    assert result.value == pytest.approx(float(np.max(plans.alpha[6] @ model.b0)))


@pytest.mark.parametrize("name,horizon", [("dectiger", 50), ("paper-grid", 50), ("recycling", 7)])
def test_exact_value_of_the_plan_policy_is_the_lower_bound(name, horizon):
    # forward propagation of (state, plan), independent of the alpha vectors
    result = pomdp_bound(_model(name), horizon, discount=0.95, time_limit=3)
    assert result.extra.plan_value() == pytest.approx(result.value, rel=1e-10, abs=1e-10)


@pytest.mark.parametrize("name,horizon", [("dectiger", 8), ("paper-grid", 6)])
def test_policy_simulation_matches_the_lower_bound(name, horizon):
    # through the one Monte Carlo path, decpomdp.evaluation.evaluate
    model = _model(name)
    result = pomdp_bound(model, horizon, discount=0.95, gap=0.02, time_limit=20)
    scores = evaluate(model, result.policy, test_steps=horizon, episodes=3000, discount=0.95,
                      seed=7)[0]
    se = scores.std(ddof=1) / np.sqrt(len(scores))
    assert abs(scores.mean() - result.value) <= 4.0 * se + 1e-9
    again = evaluate(model, result.policy, test_steps=horizon, episodes=3000, discount=0.95,
                     seed=7)[0]
    assert np.array_equal(scores, again)  # seeded, and the policy resets between runs
    greedy = evaluate(model, result.extra.centralized_policy("belief"), test_steps=horizon,
                      episodes=3000, discount=0.95, seed=7)[0]
    se_g = greedy.std(ddof=1) / np.sqrt(len(greedy))
    assert greedy.mean() >= result.value - 4.0 * se_g


def _old_simulate(result, n_episodes, seed, mode):
    """The Monte Carlo loop the bound's own simulation had before it called ``run_episodes``
    (copied from the previous release): the reference its replacement must equal bit for bit."""
    from decpomdp.models.joint import component_table
    from decpomdp.planning.policies.evaluate import joint_action_table
    from decpomdp.simulate import realized_reward_table, sample_start, step

    model = result.extra._model
    policy = result.extra.centralized_policy(mode)
    gen = np.random.default_rng(seed)
    reward = realized_reward_table(model)
    n = model.n_agents
    obs = component_table(model.n_observations)
    table = joint_action_table(model.n_actions)
    scores = np.empty(n_episodes)
    for e in range(n_episodes):
        u = gen.random(1 + result.horizon * (n + 2))
        s = sample_start(model.b0, u[0])
        policy.reset()
        total, disc = 0.0, 1.0
        for t in range(result.horizon):
            row = u[1 + t * (n + 2) : 1 + (t + 1) * (n + 2)]
            individual = policy.act(row[:n])
            a = int(table[tuple(individual)])
            s, z, r = step(model.T, model.O, reward, s, a, row[n], row[n + 1])
            total += disc * r
            disc *= result.discount
            policy.observe(individual, obs[z], r)
        scores[e] = total
    return scores


@pytest.mark.parametrize("name,horizon", [("dectiger", 12), ("paper-grid", 6)])
@pytest.mark.parametrize("mode", ["plan", "belief"])
def test_evaluate_equals_the_old_loop_bit_for_bit(name, horizon, mode):
    model = _model(name)
    result = pomdp_bound(model, horizon, discount=0.95, gap=0.02, max_iterations=3)
    want = _old_simulate(result, 400, 11, mode)
    policy = result.policy if mode == "plan" else result.extra.centralized_policy(mode)
    got = evaluate(model, policy, test_steps=horizon, episodes=400, discount=0.95, seed=11)
    assert got.shape == (1, 400) and np.array_equal(got[0], want)


def test_policy_implements_the_protocol():
    model = _model("dectiger")
    result = pomdp_bound(model, 3, discount=1.0, gap=0.0)
    policy = result.policy
    assert isinstance(policy, Policy) and isinstance(policy, CentralizedPolicy)
    assert policy.mode == "plan" and policy.n_agents == 2
    policy.reset(np.random.default_rng(0))  # the protocol's reset(rng)
    for _ in range(3):
        actions = policy.act(np.zeros(2))
        assert actions.shape == (2,) and actions.dtype == np.int64
        policy.observe(actions, np.array([0, 0]), -2.0)
    with pytest.raises(ConfigError, match="used up"):
        policy.act(np.zeros(2))
    policy.reset()
    assert policy.act(np.zeros(2)).shape == (2,)
    assert result.extra.centralized_policy("belief").mode == "belief"
    with pytest.raises(ConfigError):
        result.extra.centralized_policy("other")
    with pytest.raises(ConfigError, match="built by hand"):
        CentralizedBound(horizon=1, discount=1.0).centralized_policy()


@pytest.mark.parametrize("mode", ["plan", "belief"])
def test_policy_file_round_trip_acts_the_same(mode, tmp_path):
    from decpomdp.planning.policies.acting import load_policy_file, policy_record, save_policy_file

    model = _model("paper-grid")
    result = pomdp_bound(model, 6, discount=0.95, gap=0.02, max_iterations=4)
    policy = result.extra.centralized_policy(mode)
    save_policy_file(tmp_path / "bound.json", policy, model)
    again = load_policy_file(tmp_path / "bound.json", model)
    assert isinstance(again, CentralizedPolicy) and again.mode == mode
    a = evaluate(model, policy, test_steps=6, episodes=300, discount=0.95, seed=2)
    b = evaluate(model, again, test_steps=6, episodes=300, discount=0.95, seed=2)
    np.testing.assert_array_equal(a, b)
    record = policy_record(policy, model)
    kept = sum(len(x) for x in record["action"])
    if mode == "plan":  # only the plans reachable from the start plan are written
        assert record["kind"] == "centralized-pomdp" and len(record["action"][6]) == 1
        assert kept < result.extra.n_alpha
    else:
        assert kept == result.extra.n_alpha
    with pytest.raises(ConfigError, match="needs its model"):
        CentralizedPolicy.from_record(record, None)


def test_only_the_keyword_call_form_is_taken():
    model = _model("dectiger")
    with pytest.raises(TypeError, match="positional"):
        pomdp_bound(model, 5, 0.95, gap=0.0)
    assert not callable(pomdp_bound(model, 2, discount=1.0).policy)  # a Policy, not a method


def test_the_result_is_a_plan_result_with_the_old_and_the_new_keys():
    model = _model("dectiger")
    result = pomdp_bound(model, 3, discount=1.0, gap=0.0, seed=4)
    exact = belief_tree_optimum(model, 3, 1.0)
    assert type(result) is PlanResult and result.method == "bound"
    assert isinstance(result.extra, CentralizedBound)
    assert result.value == pytest.approx(exact, abs=1e-9)
    assert result.optimal and result.extra.converged and result.complete
    assert result.work_unit == "point backups" and result.work > 0
    assert result.stats["work"] == result.work and result.stats["budget"] is None
    assert result.settings["seed"] == 4 and result.settings["tighten"] == 3
    record = result.to_dict()
    old_keys = ("problem", "relaxation", "lower", "upper", "gap", "gap_target", "horizon",
                "discount", "seconds", "converged", "budget", "iterations", "n_points",
                "n_alpha", "n_beliefs")
    assert list(record)[: len(old_keys)] == list(old_keys)  # the CLI's keys, in their order
    for key in ("method", "value", "optimal", "upper_bound", "complete", "work", "work_unit",
                "work_limit", "time_limit", "seed", "batch", "interpolation"):
        assert key in record
    assert record["gap_target"] == 0.0 and record["value"] == record["lower"]
    assert record["upper_bound"] == record["upper"] == result.upper
    json.dumps(record)  # every key is JSON as it is
    loose = pomdp_bound(_model("paper-grid"), 20, discount=0.95, max_iterations=1)
    assert not loose.optimal and loose.upper - loose.value > 1e-6


def test_time_budget_returns_valid_bounds_in_time(ticking_clock):
    model = _model("paper-grid")
    start = ticking_clock.now()
    result = pomdp_bound(model, 50, discount=0.95, time_limit=1.0)
    elapsed = ticking_clock.now() - start
    assert elapsed <= 1.0 * 1.1 + 2.0
    assert result.budget == "time" and result.extra.converged is False and not result.complete
    mmdp = solve_mmdp_finite(model, 50, 0.95).value
    assert result.stats["blind_lower"] <= result.value <= result.upper
    assert result.upper <= result.stats["fib_upper"] + 1e-9 and result.upper <= mmdp + 1e-9
    record = result.to_dict()
    assert record["budget"] == "time" and record["converged"] is False


def _key(result):
    """What must be bit-identical between two runs: both bounds, the point sets, the work."""
    return (result.value.hex(), result.upper.hex(), result.extra.n_points, result.extra.n_alpha,
            result.extra.n_beliefs, result.extra.iterations, result.work, result.budget)


def test_a_work_limit_at_the_full_run_s_work_changes_nothing_and_one_less_stops():
    model = _model("dectiger")
    full = pomdp_bound(model, 10, discount=0.95, gap=0.001)
    assert full.budget is None and full.extra.converged
    same = pomdp_bound(model, 10, discount=0.95, gap=0.001, work_limit=full.work)
    assert _key(same) == _key(full)
    short = pomdp_bound(model, 10, discount=0.95, gap=0.001, work_limit=full.work - 1)
    assert short.budget == "work" and short.complete and short.work <= full.work - 1
    assert short.value <= full.upper + 1e-9 and full.value <= short.upper + 1e-9
    assert short.extra.plan_value() == pytest.approx(short.value, abs=1e-9)  # still an exact policy


def test_work_limited_runs_are_identical_on_a_slow_clock_where_time_limited_ones_are_cut(
    slow_machine,
):
    model = _model("paper-grid")
    limit = 100_000  # the FIB takes 50 * 81 * 16 = 64,800; the rest goes to exploration
    first = pomdp_bound(model, 50, discount=0.95, work_limit=limit)
    second = pomdp_bound(model, 50, discount=0.95, work_limit=limit)
    assert first.budget == "work" and limit - 5_000 < first.work <= limit
    assert _key(first) == _key(second)
    slow_machine(100.0)
    slow = pomdp_bound(model, 50, discount=0.95, work_limit=limit)
    assert _key(slow) == _key(first)
    timed = pomdp_bound(model, 50, discount=0.95, time_limit=10.0)  # 0.1 s of real time
    assert timed.budget == "time" and not timed.complete and timed.work < first.work


def test_work_is_checked_before_time():
    # both limits are spent at the first check (the first stage of the FIB): work is named
    budget = Budget(time_limit=1e-9, work_limit=1)
    result = pomdp_bound(_model("paper-grid"), 5, discount=0.95, budget=budget)
    assert result.budget == "work" and result.work == 0 and result.extra.n_points == 0
    # the FIB never ran: the blind plans and the MMDP bracket the optimum
    assert result.upper == pytest.approx(solve_mmdp_finite(_model("paper-grid"), 5, 0.95).value)
    assert result.value == pytest.approx(result.stats["blind_lower"])


def _tiny_ti_model():
    """A two-agent transition-independent model with local observations (3 x 2 states)."""
    from decpomdp.models import TIDecPOMDP

    rng = np.random.default_rng(3)

    def dist(shape):
        x = rng.random(shape) + 0.1
        return x / x.sum(axis=-1, keepdims=True)

    return TIDecPOMDP(
        local_T=(dist((2, 3, 3)), dist((2, 2, 2))),
        n_observations=(2, 2),
        local_O=(dist((2, 3, 2)), dist((2, 2, 2))),
        R=rng.normal(size=(4, 6)),
        b0=dist((6,)),
        discount=0.9,
        name="tiny-ti",
    )


def test_flat_size_estimates_match_what_flattening_allocates():
    import tracemalloc

    model = _tiny_ti_model()
    assert not model.is_flattened
    tracemalloc.start()
    try:
        flat = model.flatten()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert model.is_flattened
    assert model.flat_nbytes() == flat.T.nbytes + flat.O.nbytes  # local O: both are new
    assert model.flatten_peak_nbytes() >= 2 * model.flat_nbytes()
    grid = decpomdp.load("paper-grid")
    assert grid.flat_nbytes() == grid.flatten().T.nbytes  # a joint O is shared, not copied
    assert bound_nbytes(16, 81, 9, 50) > 4 * 51 * 81 * 16 * 8  # at least the stage arrays
    # the peak estimate covers what numpy allocated while flattening (names and checks aside)
    assert peak <= model.flatten_peak_nbytes() + 64 * 1024


def test_a_factored_model_gives_the_bound_of_its_flat_form_and_says_what_it_builds():
    model = _tiny_ti_model()
    events = []
    result = pomdp_bound(model, 4, discount=0.9, gap=0.0, progress=events.append)
    flat = pomdp_bound(model.flatten(), 4, discount=0.9, gap=0.0)
    assert _key(result) == _key(flat)
    assert result.value == pytest.approx(belief_tree_optimum(model.flatten(), 4, 0.9), abs=1e-9)
    built = [e["building"] for e in events if "building" in e]
    assert built[:2] == ["flat model", "initial bounds"]
    assert built[2:] == ["fast informed bound"] * 4
    assert events[0]["bytes"] == model.flat_nbytes() and "T (4, 6, 6)" in events[0]["text"]
    fib = [e for e in events if e.get("building") == "fast informed bound"]
    assert [e["stage"] for e in fib] == [1, 2, 3, 4] and fib[0]["eta_seconds"] is None
    assert all(e["eta_seconds"] >= 0.0 for e in fib[1:])
    done = [e for e in events if "done" in e]
    assert [e["done"] for e in done] == list(range(1, result.extra.iterations + 1))
    works = [e["work"] for e in done]
    assert works == sorted(works) and works[-1] <= result.work
    # flattened already: nothing more to build, so no flat-model event
    again = []
    pomdp_bound(model, 2, discount=0.9, progress=again.append)
    assert again[0]["building"] == "initial bounds"


def test_a_large_factored_model_is_refused_before_flattening(monkeypatch):
    model = decpomdp.load("twoCorridors_2")  # 6,561 states: T alone is 2.9 GiB
    built = []  # sizes only: the joint arrays are never built

    def joint(self):
        built.append(True)
        raise AssertionError("the joint arrays were built")

    monkeypatch.setattr(type(model), "joint_T", joint)
    events = []
    with pytest.raises(BudgetExceeded) as info:
        pomdp_bound(model, 5, memory_limit="1G", progress=events.append)
    assert built == []
    assert info.value.budget == "memory" and not model.is_flattened and events == []
    message = str(info.value)
    assert f"{model.flatten_peak_nbytes() / 2**30:.2f} GiB" in message
    assert "limit of 1.00 GiB" in message and "T (9, 6561, 6561)" in message


class _FailingBudget(Budget):
    """A budget whose memory runs out at the ``n``-th check (of the clock or of memory)."""

    def __init__(self, n: int):
        super().__init__()
        self.calls, self.n = 0, n

    def _tick(self, what: str) -> None:
        self.calls += 1
        if self.calls >= self.n:
            raise BudgetExceeded("memory", f"test: {what}")

    def reserve(self, nbytes: int, what: str = "an array") -> None:
        self._tick(what)

    def check_time(self, doing: str = "") -> None:
        self._tick(doing)


@pytest.mark.parametrize("n", [2, 5, 20, 40])
def test_memory_budget_ends_the_run_with_valid_bounds(n):
    model = _model("dectiger")
    exact = pomdp_bound(model, 10, discount=1.0, gap=0.0)
    assert exact.extra.converged and exact.upper - exact.value < 1e-9
    result = pomdp_bound(model, 10, discount=1.0, gap=0.0, budget=_FailingBudget(n))
    assert result.budget == "memory" and not result.extra.converged
    assert result.value <= exact.value + 1e-9 and exact.upper <= result.upper + 1e-9
    scores = evaluate(model, result.policy, test_steps=10, episodes=10, discount=1.0, seed=0)
    assert scores.shape == (1, 10)  # its policy still runs


def test_budget_during_the_fast_informed_bound_falls_back_to_the_mmdp():
    model = _model("paper-grid")
    result = pomdp_bound(model, 20, discount=0.95, budget=_FailingBudget(2))
    assert result.budget == "memory" and not result.extra.converged and result.extra.n_points == 0
    assert result.upper == pytest.approx(solve_mmdp_finite(model, 20, 0.95).value)
    assert result.value <= result.upper
    assert result.extra.plan_value() == pytest.approx(result.value)


def test_corner_successors_in_chunks_give_the_same_bounds(monkeypatch):
    import decpomdp.planning.relaxations._pomdp_solver as solver

    model = _model("paper-grid")
    whole = pomdp_bound(model, 8, discount=0.95, tighten=1, max_iterations=4)
    monkeypatch.setattr(solver, "_CORNER_CHUNK", 20_000)  # a few states per chunk
    chunked = pomdp_bound(model, 8, discount=0.95, tighten=1, max_iterations=4)
    assert chunked.upper == pytest.approx(whole.upper, abs=1e-12)
    assert chunked.value == pytest.approx(whole.value, abs=1e-12)


def test_memory_budget_before_anything_fits_raises():
    with pytest.raises(BudgetExceeded) as info:
        pomdp_bound(_model("dectiger"), 4, discount=1.0, budget=_FailingBudget(1))
    assert info.value.budget == "memory"


def test_reference_engine_gives_the_same_bounds():
    model = _model("dectiger")
    a = pomdp_bound(model, 10, discount=0.95, gap=0.001, engine="compiled")
    b = pomdp_bound(model, 10, discount=0.95, gap=0.001, engine="reference")
    assert a.value == pytest.approx(b.value, abs=1e-9)
    assert a.upper == pytest.approx(b.upper, abs=1e-9)


def test_same_seed_same_result():
    model = _model("paper-grid")
    a = pomdp_bound(model, 8, discount=0.95, max_iterations=3, seed=3)
    b = pomdp_bound(model, 8, discount=0.95, max_iterations=3, seed=3)
    assert (a.value, a.upper, a.extra.n_points) == (b.value, b.upper, b.extra.n_points)


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"horizon": 0}, "horizon"),
        ({"discount": 1.5}, "discount"),
        ({"gap": -0.1}, "gap"),
        ({"batch": 0}, "batch"),
        ({"interpolation": "linear"}, "interpolation"),
        ({"spread": 2.0}, "spread"),
        ({"tighten": -1}, "tighten"),
        ({"engine": "gpu"}, "engine"),
        ({"simulated": 0}, "simulated"),
        ({"max_iterations": -1}, "max_iterations"),
        ({"work_limit": 0}, "work_limit"),
        ({"time_limit": -1.0}, "time_limit"),
        # a budget and a limit: the limit used to be ignored silently
        ({"budget": Budget(), "time_limit": 5.0}, "budget"),
    ],
)
def test_bad_arguments_name_themselves(kwargs, message):
    args = {"horizon": 2, **kwargs}
    with pytest.raises(ConfigError, match=message):
        pomdp_bound(_model("dectiger"), **args)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    S=st.integers(1, 6),
    A=st.integers(1, 4),
    N=st.integers(0, 12),
    M=st.integers(1, 10),
    fib_mode=st.booleans(),
)
def test_sawtooth_kernel_equals_its_numpy_twin(seed, S, A, N, M, fib_mode):
    rng = np.random.default_rng(seed)
    points = rng.random((N, S)) * (rng.random((N, S)) > 0.4)
    points[points.sum(axis=1) == 0, 0] = 1.0
    points /= points.sum(axis=1, keepdims=True)
    Q = rng.normal(size=(S, A))
    corner = Q.max(axis=1)
    values = (points @ Q).max(axis=1) - 2 * rng.random(N)
    tau = rng.random((M, S)) * (rng.random((M, S)) > 0.3)
    got = sawtooth_kernel(tau, corner, Q, points, values, fib_mode)
    want = sawtooth_reference(tau, corner, Q, points, values, fib_mode, chunk_bytes=64)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    # and it is an upper-bound interpolation: never above the fast informed bound
    assert np.all(got <= (tau @ Q).max(axis=1) + 1e-12)


def test_sawtooth_at_its_points_is_at_most_their_values():
    rng = np.random.default_rng(0)
    points = rng.dirichlet(np.ones(4), size=5)
    Q = rng.normal(size=(4, 3))
    values = (points @ Q).max(axis=1) - 1.0
    for fib_mode in (True, False):
        got = sawtooth_kernel(points * 0.3, Q.max(axis=1), Q, points, values, fib_mode)
        assert np.all(got <= 0.3 * values + 1e-12)
