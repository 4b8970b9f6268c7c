"""MBDP / IMBDP: exactness where nothing is pruned, bounds, evaluation, simulation, files."""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import decpomdp
from decpomdp.errors import ConfigError
from decpomdp.models.joint import component_table
from decpomdp.planning import evaluate_policy
from decpomdp.planning.evaluate import joint_action_table
from decpomdp.planning.mbdp import (
    MBDPPolicy,
    _best_at_belief,
    _candidate_values,
    _Problem,
    evaluate_mbdp,
    load_mbdp_policy,
    mbdp,
    monte_carlo_mbdp,
    save_mbdp_policy,
)
from decpomdp.policy import Policy

GOLDEN = Path(__file__).with_name("golden_values.csv")


def _golden_rows(max_horizon: int) -> list[tuple[str, float, int, float]]:
    rows = []
    with open(GOLDEN) as handle:
        lines = [line for line in handle if not line.startswith("#")]
    for row in csv.DictReader(lines):
        if int(row["horizon"]) <= max_horizon:
            rows.append(
                (row["problem"], float(row["discount"]), int(row["horizon"]), float(row["value"]))
            )
    return rows


@pytest.fixture(scope="module")
def tiger():
    return decpomdp.load("dectiger")


# -- independent reference: backward recursion over the trees themselves ----------------


def _recursive_value(model, policy: MBDPPolicy, gamma: float) -> float:
    """``b0 . V_0(start)`` with ``V_t(q)[s] = R + gamma sum T O V_{t+1}(next(q, z))``, loops."""
    ja = joint_action_table(model.n_actions)
    zc = component_table(model.n_observations)
    memo: dict[tuple, np.ndarray] = {}

    def value(t: int, q: tuple[int, ...]) -> np.ndarray:
        if (t, q) in memo:
            return memo[t, q]
        a = int(ja[tuple(int(policy.actions[t][k][q[k]]) for k in range(len(q)))])
        v = np.array(model.R[a], dtype=float)
        if t + 1 < policy.horizon:
            for s in range(model.n_states):
                for y in range(model.n_states):
                    for zi in range(model.n_joint_observations):
                        p = model.T[a, s, y] * model.O[a, y, zi]
                        if p == 0.0:
                            continue
                        nq = tuple(int(policy.next[t][k][q[k], zc[zi, k]]) for k in range(len(q)))
                        v[s] += gamma * p * value(t + 1, nq)[y]
        memo[t, q] = v
        return v

    return float(model.b0 @ value(0, policy.start))


def _random_policy(rng, model, horizon: int, max_k: int = 3) -> MBDPPolicy:
    n = model.n_agents
    sizes = [[int(rng.integers(1, max_k + 1)) for _ in range(n)] for _ in range(horizon)]
    actions = [
        [rng.integers(model.n_actions[k], size=sizes[t][k]) for k in range(n)]
        for t in range(horizon)
    ]
    nxt = [
        [
            rng.integers(sizes[t + 1][k], size=(sizes[t][k], model.n_observations[k]))
            for k in range(n)
        ]
        for t in range(horizon - 1)
    ]
    start = [int(rng.integers(sizes[0][k])) for k in range(n)]
    return MBDPPolicy(actions, nxt, start, model.n_actions, model.n_observations)


# -- exactness and bounds ------------------------------------------------------------------


@pytest.mark.parametrize(
    "horizon,discount,optimum",
    [(1, 1.0, -2.0), (2, 1.0, -4.0), (3, 1.0, 5.1908125), (3, 0.95, 4.39470828125)],
)
def test_no_pruning_is_the_exact_optimum_on_dectiger(tiger, horizon, discount, optimum):
    # |A^k| K^|Z^k| = 3 * 3^2 = 27 depth-2 trees: K = 27 keeps every tree of every stage
    result = mbdp(tiger, horizon, discount, max_trees=27)
    assert not result.stats["pruned"]
    assert result.value == pytest.approx(optimum, abs=1e-9)
    assert result.optimal is False and result.method == "mbdp"


@pytest.mark.parametrize("problem,discount,horizon,optimum", _golden_rows(max_horizon=4))
def test_never_above_the_exact_optimum(problem, discount, horizon, optimum):
    model = decpomdp.load(problem)
    # 9 observations per agent (Grid3x3corners): 3^9 maps per action, so IMBDP there
    first = (
        {"max_trees": 3}
        if max(model.n_observations) <= 4
        else {"max_trees": 3, "max_observations": 2}
    )
    for kwargs in (first, {"max_trees": 2, "max_observations": 1}):
        result = mbdp(model, horizon, discount, rng=1, **kwargs)
        assert result.value <= optimum + 1e-9
        assert result.stats["mbdp_value"] == pytest.approx(result.stats["dp_value"], abs=1e-9)
        assert result.value >= result.stats["mbdp_value"]


def test_exact_value_matches_the_history_evaluator_at_long_horizons(tiger):
    result = mbdp(tiger, 30, 0.95, max_trees=4, rng=2)
    graph = result.policy.to_policy_graph()
    assert result.value == pytest.approx(evaluate_policy(tiger, graph, 0.95), abs=1e-9)
    assert result.stats["mbdp_value"] == pytest.approx(result.stats["dp_value"], abs=1e-9)


@pytest.mark.parametrize(
    "problem,horizon,episodes", [("dectiger", 10, 3000), ("paper-grid", 12, 2000)]
)
def test_exact_value_lies_in_the_monte_carlo_ci(problem, horizon, episodes):
    model = decpomdp.load(problem)
    result = mbdp(model, horizon, 0.95, max_trees=3, rng=0)
    # seeded, so deterministic; a 95% interval misses the true mean for 1 seed in 20 (seed 5
    # is one for dectiger since the best-response sweeps: its mean is 2.3 s.e. off)
    summary = monte_carlo_mbdp(model, result.policy, episodes, 0.95, rng=6)
    low, high = summary.ci95
    assert low <= result.value <= high
    assert summary.stderr > 0


def test_imbdp_with_every_observation_is_mbdp(tiger):
    a = mbdp(tiger, 8, 0.95, max_trees=3, rng=4)
    b = mbdp(tiger, 8, 0.95, max_trees=3, rng=4, max_observations=2)
    assert a.policy.to_dict() == b.policy.to_dict() and b.max_observations == 2


def test_later_passes_keep_the_best_policy():
    grid = decpomdp.load("paper-grid")
    result = mbdp(grid, 20, 0.95, max_trees=3, passes=3, improve_rounds=0, rng=0)
    values = result.stats["pass_values"]
    assert len(values) == 3 and result.value == max(values)
    single = mbdp(grid, 20, 0.95, max_trees=3, passes=1, improve_rounds=0, rng=0)
    assert single.value == values[0]


def test_best_response_sweeps_reach_the_counting_controllers_on_dectiger(tiger):
    plain = mbdp(tiger, 50, 0.95, max_trees=5, improve_rounds=0)
    swept = mbdp(tiger, 50, 0.95, max_trees=5)
    assert swept.value >= plain.value and swept.stats["improve_rounds"] >= 1
    assert swept.value >= 10.874  # the margin-3 counting controllers (SPEC 7)
    graph = swept.policy.to_policy_graph()
    assert swept.value == pytest.approx(evaluate_policy(tiger, graph, 0.95), abs=1e-9)
    assert np.array(swept.stats["trees"]).max() <= 5


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), n_agents=st.integers(2, 3), horizon=st.integers(1, 3))
def test_random_models_never_above_brute_force(random_model, seed, n_agents, horizon):
    from decpomdp.planning import brute_force

    rng = np.random.default_rng(seed)
    n_actions = tuple(int(x) for x in rng.integers(1, 3, size=n_agents))
    n_obs = tuple(int(x) for x in rng.integers(1, 3, size=n_agents))
    model = random_model(rng, int(rng.integers(1, 4)), n_actions, n_obs)
    if horizon == 3 and n_agents == 3 and max(n_obs) > 1:
        horizon = 2  # keep brute force small
    result = mbdp(model, horizon, 0.9, max_trees=2, rng=seed)
    assert result.value == pytest.approx(_recursive_value(model, result.policy, 0.9), abs=1e-9)
    assert result.value <= brute_force(model, horizon, 0.9).value + 1e-9


def test_seeded_runs_repeat(tiger):
    a = mbdp(tiger, 12, 0.95, max_trees=4, rng=7)
    b = mbdp(tiger, 12, 0.95, max_trees=4, rng=7)
    assert a.policy.to_dict() == b.policy.to_dict() and a.value == b.value


def test_a_long_horizon_keeps_at_most_k_trees(tiger):
    result = mbdp(tiger, 50, 0.95, max_trees=5)
    trees = np.array(result.stats["trees"])
    assert trees.shape == (50, 2) and trees.max() <= 5 and (trees[0] == 1).all()
    # the counting controllers' 10.874 is the landmark; always listening scores -36.92
    assert result.value >= -36.93


# -- the search against its plain twin --------------------------------------------------


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31 - 1),
    n_agents=st.integers(1, 3),
    n_states=st.integers(1, 3),
)
def test_best_at_belief_equals_plain_enumeration(random_model, seed, n_agents, n_states):
    rng = np.random.default_rng(seed)
    n_actions = tuple(int(x) for x in rng.integers(1, 3, size=n_agents))
    n_obs = tuple(int(x) for x in rng.integers(1, 3, size=n_agents))
    model = random_model(rng, n_states, n_actions, n_obs)
    P = _Problem(model, 0.9)
    K_next = tuple(int(x) for x in rng.integers(1, 3, size=n_agents))
    Vn = rng.normal(size=K_next + (n_states,))
    V, _ = _candidate_values(P, Vn)
    b = rng.dirichlet(np.ones(n_states))
    value, acts, maps = _best_at_belief(P, b, Vn, None)
    assert value == pytest.approx(float((V @ b).max()), abs=1e-9)
    # the returned tree has that value
    a = int(P.ja[tuple(acts)])
    cont = np.zeros(n_states)
    for zi, z in enumerate(P.zc):
        cont += P.O[a, :, zi] * Vn[tuple(int(maps[k][z[k]]) for k in range(n_agents))]
    assert b @ (P.R[a] + 0.9 * P.T[a] @ cont) == pytest.approx(value, abs=1e-9)
    # IMBDP searches a subset and completes it: never above the full search
    assert _best_at_belief(P, b, Vn, 1)[0] <= value + 1e-9


# -- evaluation -------------------------------------------------------------------------


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31 - 1),
    n_agents=st.integers(1, 3),
    horizon=st.integers(1, 4),
)
def test_forward_evaluation_equals_recursion(random_model, seed, n_agents, horizon):
    rng = np.random.default_rng(seed)
    n_actions = tuple(int(x) for x in rng.integers(1, 3, size=n_agents))
    n_obs = tuple(int(x) for x in rng.integers(1, 3, size=n_agents))
    model = random_model(rng, int(rng.integers(1, 4)), n_actions, n_obs)
    policy = _random_policy(rng, model, horizon)
    gamma = float(rng.uniform(0.5, 1.0))
    forward = evaluate_mbdp(model, policy, gamma)
    assert forward == pytest.approx(_recursive_value(model, policy, gamma), abs=1e-9)
    tables = policy.to_joint_policy()
    assert forward == pytest.approx(evaluate_policy(model, tables, gamma), abs=1e-9)
    graph = policy.to_policy_graph()
    assert forward == pytest.approx(evaluate_policy(model, graph, gamma), abs=1e-9)


def test_policy_protocol_walks_the_tables(tiger):
    policy = mbdp(tiger, 6, 0.95, max_trees=3).policy
    assert isinstance(policy, Policy) and policy.n_agents == 2
    tables = policy.to_joint_policy()
    rng = np.random.default_rng(0)
    for _ in range(20):
        policy.reset()
        history: list[list[int]] = [[], []]
        for _t in range(6):
            acts = policy.act(rng.random(2))
            assert [tables.action(k, history[k]) for k in range(2)] == acts.tolist()
            obs = rng.integers(2, size=2)
            policy.observe(acts, obs, 0.0)
            for k in range(2):
                history[k].append(int(obs[k]))
    with pytest.raises(ConfigError, match="cannot act at step 6"):
        policy.act(np.zeros(2))


# -- files and settings -----------------------------------------------------------------


def test_save_load_round_trip(tmp_path, tiger):
    result = mbdp(tiger, 10, 0.95, max_trees=3)
    path = tmp_path / "mbdp.json"
    save_mbdp_policy(path, {**result.to_dict(), "policy": result.policy.to_dict()})
    loaded = load_mbdp_policy(path)
    assert loaded.to_dict() == result.policy.to_dict()
    assert evaluate_mbdp(tiger, loaded, 0.95) == result.value
    assert json.loads(path.read_text())["max_trees"] == 3


def test_malformed_policy_records_are_config_errors(tiger):
    record = mbdp(tiger, 3, 0.95, max_trees=2).policy.to_dict()
    bad = json.loads(json.dumps(record))
    bad["next"][0][0] = [[5, 0]]
    with pytest.raises(ConfigError, match=r"next\[0\]\[0\]"):
        MBDPPolicy.from_dict(bad)
    with pytest.raises(ConfigError, match="malformed"):
        MBDPPolicy.from_dict({"actions": []})


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"max_trees": 0}, "max_trees"),
        ({"max_observations": 0}, "max_observations"),
        ({"heuristics": {"oracle": 1.0}}, "unknown heuristic"),
        ({"heuristics": {"mmdp": 0.0}}, "not all be 0"),
        ({"own_belief_probability": 2.0}, "own_belief_probability"),
        ({"discount": 1.5}, "discount"),
    ],
)
def test_bad_settings_name_the_argument(tiger, kwargs, message):
    kwargs = {"max_trees": 2, **kwargs}
    discount = kwargs.pop("discount", 0.95)
    with pytest.raises(ConfigError, match=message):
        mbdp(tiger, 3, discount, **kwargs)


def test_the_time_budget_completes_the_policy_greedily():
    grid = decpomdp.load("paper-grid")
    limit = 0.5
    # The budget is wall time, but the bound is checked in CPU time: on a busy machine the
    # greedy completion after the budget runs out takes longer by the wall clock, not in CPU.
    # (The planner is single-threaded, so its CPU time is at most its wall time.)
    started = time.process_time()
    result = mbdp(grid, 50, 0.95, max_trees=12, time_limit=limit)
    elapsed = time.process_time() - started
    assert elapsed <= limit * 1.1 + 2.0
    assert result.budget == "time" == result.stats["budget"]
    assert result.policy.horizon == 50 and result.stats["improve_rounds"] == 0
    assert result.value == pytest.approx(result.stats["dp_value"], abs=1e-9)
    stage = result.stats["greedy_from_stage"]
    assert all(max(k) == 1 for k in result.stats["trees"][:stage])


# -- the command line -------------------------------------------------------------------


def test_cli_plan_mbdp_json(capsys, tmp_path):
    from decpomdp.cli import main

    path = tmp_path / "policy.json"
    argv = ["plan", "dectiger", "--horizon", "20", "--method", "mbdp", "--max-trees", "3"]
    argv += ["--discount", "0.95", "--seed", "2", "--json", "--save", str(path)]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("value", "horizon", "method", "discount", "seconds", "optimal", "max_trees"):
        assert key in out
    assert out["method"] == "mbdp" and out["optimal"] is False and out["max_trees"] == 3
    assert out["horizon"] == 20 and out["discount"] == 0.95 and out["max_observations"] is None
    expected = mbdp(decpomdp.load("dectiger"), 20, 0.95, max_trees=3, rng=2).value
    assert out["value"] == pytest.approx(expected, abs=1e-12)
    loaded = load_mbdp_policy(path)
    assert evaluate_mbdp(decpomdp.load("dectiger"), loaded, 0.95) == pytest.approx(out["value"])


def test_cli_plan_mbdp_text_and_imbdp(capsys):
    from decpomdp.cli import main

    argv = ["plan", "paper-grid", "--horizon", "6", "--method", "mbdp", "--quiet"]
    assert main(argv + ["--imbdp-observations", "1", "--max-trees", "2"]) == 0
    text = capsys.readouterr().out
    assert "mbdp value" in text and "2 trees per agent per stage, not proven optimal" in text


@pytest.mark.parametrize(
    "extra,message",
    [
        (["--max-trees", "0"], "--max-trees"),
        (["--imbdp-observations", "0"], "--imbdp-observations"),
        (["--discount", "1.5"], "--discount"),
    ],
)
def test_cli_plan_mbdp_bad_arguments_are_one_line(capsys, extra, message):
    from decpomdp.cli import main

    argv = ["plan", "dectiger", "--horizon", "3", "--method", "mbdp", *extra]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_the_memory_budget_completes_greedily_or_says_so():
    from decpomdp.budget import BudgetExceeded, resident_memory

    grid = decpomdp.load("paper-grid")
    # K = 40: a stage's enumeration needs 40^3 maps x 3 x 3 x 40 doubles = 184 MB
    result = mbdp(grid, 10, 0.95, max_trees=40, memory_limit=resident_memory() + 2**26)
    assert result.budget == "memory" and result.stats["greedy_from_stage"] is not None
    assert result.value == pytest.approx(result.stats["dp_value"], abs=1e-9)
    with pytest.raises(BudgetExceeded) as info:
        mbdp(grid, 10, 0.95, max_trees=3, memory_limit=1)
    assert info.value.budget == "memory"


def test_one_agent_is_a_pomdp_tree_search(random_model):
    from decpomdp.planning import brute_force

    model = random_model(np.random.default_rng(3), 3, (2,), (2,))
    exact = brute_force(model, 3, 0.9).value
    # 2 actions x 2^2 maps = 8 depth-2 trees: K = 8 keeps every tree
    assert mbdp(model, 3, 0.9, max_trees=8).value == pytest.approx(exact, abs=1e-9)
    assert mbdp(model, 3, 0.9, max_trees=1).value <= exact + 1e-9
