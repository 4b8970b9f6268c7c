"""The centralized POMDP bound against exhaustive search, the golden Dec-POMDP optima, the MMDP,
Monte Carlo simulation of its policy, its budget, and the sawtooth kernel against its twin."""

from __future__ import annotations

import csv
import itertools
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import decpomdp
from decpomdp.budget import Budget, BudgetExceeded
from decpomdp.errors import ConfigError
from decpomdp.planning import solve_mmdp_finite
from decpomdp.planning._pomdp_kernels import sawtooth_kernel, sawtooth_reference
from decpomdp.planning.pomdp import CentralizedPolicy, PomdpBound, pomdp_bound
from decpomdp.policy import Policy

GOLDEN = Path(__file__).with_name("golden_values.csv")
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
    result = pomdp_bound(model, horizon, gamma, gap=0.0)
    assert result.converged and result.budget is None
    assert result.lower == pytest.approx(exact, abs=1e-9)
    assert result.upper == pytest.approx(exact, abs=1e-9)


@pytest.mark.parametrize("interpolation", ["fib", "corner"])
def test_bounds_hold_at_arbitrary_beliefs_and_stages(interpolation):
    # after FIB tightening (every iteration) and a few batches, not converged
    model = _model("dectiger")
    result = pomdp_bound(model, 5, 0.9, gap=0.0, tighten=1, max_iterations=2, batch=4,
                         simulated=4, interpolation=interpolation)
    rng = np.random.default_rng(0)
    for belief in [*np.eye(2), *rng.dirichlet([0.5, 0.5], size=3)]:
        for steps in range(0, 4):
            exact = belief_tree_optimum(model, steps, 0.9, belief)
            lower, upper = result.bounds_at(belief, steps)
            assert lower <= exact + 1e-9 <= upper + 2e-9


def test_corner_interpolation_also_reaches_the_optimum():
    model = _model("dectiger")
    result = pomdp_bound(model, 3, 1.0, gap=0.0, interpolation="corner")
    assert result.lower == pytest.approx(13.0154875, abs=1e-9)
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
    loose = pomdp_bound(model, horizon, gamma, gap=0.5, seed=seed, tighten=tighten,
                        max_iterations=1, batch=2, simulated=2)
    assert loose.lower <= exact + 1e-9 <= loose.upper + 2e-9
    for steps in range(horizon + 1):
        for belief in np.eye(model.n_states):
            lower, upper = loose.bounds_at(belief, steps)
            assert lower <= belief_tree_optimum(model, steps, gamma, belief) + 1e-9 <= upper + 2e-9
    tight = pomdp_bound(model, horizon, gamma, gap=0.0, seed=seed, tighten=tighten, spread=spread)
    assert tight.converged
    assert tight.lower == pytest.approx(exact, abs=1e-8)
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
    result = pomdp_bound(model, horizon, gamma, gap=0.01, time_limit=20)
    mmdp = solve_mmdp_finite(model, horizon, gamma).value
    assert result.lower <= result.upper + 1e-9
    assert result.upper >= optimum - 1e-9  # no decentralized policy beats the bound
    assert result.upper <= mmdp + 1e-9  # and it is tighter than full observability
    assert result.lower <= mmdp + 1e-9


def test_plans_are_exact_values_of_their_conditional_plans():
    model = _model("dectiger")
    result = pomdp_bound(model, 6, 0.95, gap=0.0)
    plans = result._plans
    M = model.T[:, None, :, :] * model.O.transpose(0, 2, 1)[:, :, None, :]
    for k in range(1, 7):
        for i, alpha in enumerate(plans.alpha[k]):
            a = plans.action[k][i]
            rebuilt = model.R[a] + 0.95 * sum(
                M[a, z] @ plans.alpha[k - 1][plans.succ[k][i, z]] for z in range(M.shape[1])
            )
            np.testing.assert_allclose(alpha, rebuilt, atol=1e-9)
    assert result.lower == pytest.approx(float(np.max(plans.alpha[6] @ model.b0)))


@pytest.mark.parametrize("name,horizon", [("dectiger", 50), ("paper-grid", 50), ("recycling", 7)])
def test_exact_value_of_the_plan_policy_is_the_lower_bound(name, horizon):
    # forward propagation of (state, plan), independent of the alpha vectors
    result = pomdp_bound(_model(name), horizon, 0.95, time_limit=3)
    assert result.plan_value() == pytest.approx(result.lower, rel=1e-10, abs=1e-10)


@pytest.mark.parametrize("name,horizon", [("dectiger", 8), ("paper-grid", 6)])
def test_policy_simulation_matches_the_lower_bound(name, horizon):
    model = _model(name)
    result = pomdp_bound(model, horizon, 0.95, gap=0.02, time_limit=20)
    scores = result.simulate(3000, rng=7)
    se = scores.std(ddof=1) / np.sqrt(len(scores))
    assert abs(scores.mean() - result.lower) <= 4.0 * se + 1e-9
    assert np.array_equal(scores, result.simulate(3000, rng=7))  # seeded
    greedy = result.simulate(3000, rng=7, mode="belief")
    se_g = greedy.std(ddof=1) / np.sqrt(len(greedy))
    assert greedy.mean() >= result.lower - 4.0 * se_g


def test_policy_implements_the_protocol():
    model = _model("dectiger")
    result = pomdp_bound(model, 3, 1.0, gap=0.0)
    policy = result.policy()
    assert isinstance(policy, Policy) and isinstance(policy, CentralizedPolicy)
    assert policy.n_agents == 2
    for _ in range(3):
        actions = policy.act(np.zeros(2))
        assert actions.shape == (2,) and actions.dtype == np.int64
        policy.observe(actions, np.array([0, 0]), -2.0)
    with pytest.raises(ConfigError, match="used up"):
        policy.act(np.zeros(2))
    policy.reset()
    assert policy.act(np.zeros(2)).shape == (2,)
    with pytest.raises(ConfigError):
        result.policy("other")
    with pytest.raises(ConfigError):
        PomdpBound(0.0, 0.0, 1, 1.0, 0.0, True, None, 0, 0).policy()


def test_time_budget_returns_valid_bounds_in_time():
    model = _model("paper-grid")
    start = time.perf_counter()
    result = pomdp_bound(model, 50, 0.95, time_limit=1.0)
    elapsed = time.perf_counter() - start
    assert elapsed <= 1.0 * 1.1 + 2.0
    assert result.budget == "time" and result.converged is False
    mmdp = solve_mmdp_finite(model, 50, 0.95).value
    assert result.stats["blind_lower"] <= result.lower <= result.upper
    assert result.upper <= result.stats["fib_upper"] + 1e-9 and result.upper <= mmdp + 1e-9
    record = result.to_dict()
    assert record["budget"] == "time" and record["converged"] is False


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
    exact = pomdp_bound(model, 10, 1.0, gap=0.0)
    assert exact.converged and exact.upper - exact.lower < 1e-9
    result = pomdp_bound(model, 10, 1.0, gap=0.0, budget=_FailingBudget(n))
    assert result.budget == "memory" and not result.converged
    assert result.lower <= exact.lower + 1e-9 and exact.upper <= result.upper + 1e-9
    assert result.simulate(10, rng=0).shape == (10,)  # its policy still runs


def test_budget_during_the_fast_informed_bound_falls_back_to_the_mmdp():
    model = _model("paper-grid")
    result = pomdp_bound(model, 20, 0.95, budget=_FailingBudget(2))
    assert result.budget == "memory" and not result.converged and result.n_points == 0
    assert result.upper == pytest.approx(solve_mmdp_finite(model, 20, 0.95).value)
    assert result.lower <= result.upper
    assert result.plan_value() == pytest.approx(result.lower)


def test_corner_successors_in_chunks_give_the_same_bounds(monkeypatch):
    import decpomdp.planning.pomdp as module

    model = _model("paper-grid")
    whole = pomdp_bound(model, 8, 0.95, tighten=1, max_iterations=4)
    monkeypatch.setattr(module, "_CORNER_CHUNK", 20_000)  # a few states per chunk
    chunked = pomdp_bound(model, 8, 0.95, tighten=1, max_iterations=4)
    assert chunked.upper == pytest.approx(whole.upper, abs=1e-12)
    assert chunked.lower == pytest.approx(whole.lower, abs=1e-12)


def test_memory_budget_before_anything_fits_raises():
    with pytest.raises(BudgetExceeded) as info:
        pomdp_bound(_model("dectiger"), 4, 1.0, budget=_FailingBudget(1))
    assert info.value.budget == "memory"


def test_reference_engine_gives_the_same_bounds():
    model = _model("dectiger")
    a = pomdp_bound(model, 10, 0.95, gap=0.001, engine="compiled")
    b = pomdp_bound(model, 10, 0.95, gap=0.001, engine="reference")
    assert a.lower == pytest.approx(b.lower, abs=1e-9)
    assert a.upper == pytest.approx(b.upper, abs=1e-9)


def test_same_seed_same_result():
    model = _model("paper-grid")
    a = pomdp_bound(model, 8, 0.95, max_iterations=3, seed=3)
    b = pomdp_bound(model, 8, 0.95, max_iterations=3, seed=3)
    assert (a.lower, a.upper, a.n_points) == (b.lower, b.upper, b.n_points)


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
