"""MBDP / IMBDP, the planner: exactness where nothing is pruned, bounds, passes, sweeps, CLI.

The policy's evaluation, simulation and files are tested in ``test_mbdp_policy.py``, the
selection at a belief in ``test_mbdp_backup.py``, budgets and call forms in
``test_mbdp_budget.py``.
"""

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
from decpomdp.planning import evaluate_policy
from decpomdp.planning.mbdp.backup import Problem
from decpomdp.planning.mbdp.improve import best_response_sweep
from decpomdp.planning.mbdp.planner import MBDPPolicy, evaluate_mbdp, load_mbdp_policy, mbdp
from decpomdp.planning.policies.best_response import best_response

GOLDEN = Path(__file__).parents[1] / "golden_values.csv"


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


# -- exactness and bounds ------------------------------------------------------------------


@pytest.mark.parametrize(
    "horizon,discount,optimum",
    [(1, 1.0, -2.0), (2, 1.0, -4.0), (3, 1.0, 5.1908125), (3, 0.95, 4.39470828125)],
)
def test_no_pruning_is_the_exact_optimum_on_dectiger(tiger, horizon, discount, optimum):
    # |A^k| K^|Z^k| = 3 * 3^2 = 27 depth-2 trees: K = 27 keeps every tree of every stage
    result = mbdp(tiger, horizon, discount=discount, max_trees=27)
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
        result = mbdp(model, horizon, discount=discount, seed=1, **kwargs)
        assert result.value <= optimum + 1e-9
        assert result.stats["mbdp_value"] == pytest.approx(result.stats["dp_value"], abs=1e-9)
        assert result.value >= result.stats["mbdp_value"]


def test_imbdp_with_every_observation_is_mbdp(tiger):
    a = mbdp(tiger, 8, discount=0.95, max_trees=3, seed=4)
    b = mbdp(tiger, 8, discount=0.95, max_trees=3, seed=4, max_observations=2)
    assert a.policy.to_dict() == b.policy.to_dict() and b.settings["max_observations"] == 2


def test_later_passes_keep_the_best_policy():
    grid = decpomdp.load("paper-grid")
    result = mbdp(grid, 20, discount=0.95, max_trees=3, passes=3, improve_rounds=0, seed=0)
    values = result.stats["pass_values"]
    assert len(values) == 3 and result.value == max(values)
    single = mbdp(grid, 20, discount=0.95, max_trees=3, passes=1, improve_rounds=0, seed=0)
    assert single.value == values[0]


def test_best_response_sweeps_reach_the_counting_controllers_on_dectiger(tiger):
    plain = mbdp(tiger, 50, discount=0.95, max_trees=5, improve_rounds=0)
    swept = mbdp(tiger, 50, discount=0.95, max_trees=5)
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
    result = mbdp(model, horizon, discount=0.9, max_trees=2, seed=seed)
    graph = result.policy.to_policy_graph()  # the history evaluator: independent of MBDP's
    assert result.value == pytest.approx(evaluate_policy(model, graph, 0.9), abs=1e-9)
    assert result.value <= brute_force(model, horizon, discount=0.9).value + 1e-9


def test_seeded_runs_repeat(tiger):
    a = mbdp(tiger, 12, discount=0.95, max_trees=4, seed=7)
    b = mbdp(tiger, 12, discount=0.95, max_trees=4, seed=7)
    assert a.policy.to_dict() == b.policy.to_dict() and a.value == b.value


def test_a_long_horizon_keeps_at_most_k_trees(tiger):
    result = mbdp(tiger, 50, discount=0.95, max_trees=5)
    trees = np.array(result.stats["trees"])
    assert trees.shape == (50, 2) and trees.max() <= 5 and (trees[0] == 1).all()
    # the counting controllers' 10.874 is the landmark; always listening scores -36.92
    assert result.value >= -36.93


# -- the best-response sweeps (the production path of mbdp_improve) ------------------------


def _with_first_tree(policy: MBDPPolicy, k: int, tree: tuple[int, ...]) -> MBDPPolicy:
    """``policy`` with agent ``k`` starting in the single stage-0 tree ``tree``."""
    actions = [list(stage) for stage in policy.actions]
    nexts = [list(stage) for stage in policy.next]
    actions[0][k] = np.array([tree[0]])
    nexts[0][k] = np.array([tree[1:]])
    start = list(policy.start)
    start[k] = 0
    return MBDPPolicy(actions, nexts, start, policy.n_actions, policy.n_observations)


@pytest.mark.parametrize(
    "problem,horizon,max_trees", [("dectiger", 4, 2), ("recycling", 4, 3), ("dectiger", 6, 3)]
)
def test_a_sweep_starts_in_the_best_tree_on_its_own_trees(problem, horizon, max_trees):
    model = decpomdp.load(problem).flatten()
    gamma = 0.95
    policy = mbdp(model, horizon, discount=gamma, max_trees=max_trees, improve_rounds=0).policy
    P = Problem(model, gamma)
    for k in range(model.n_agents):
        swept = best_response_sweep(P, policy, k, max_trees)
        # the others' trees are untouched
        for j in range(model.n_agents):
            if j != k:
                assert all(
                    np.array_equal(swept.actions[t][j], policy.actions[t][j])
                    for t in range(horizon)
                )
        # every first tree agent k could build on its new stage-1 trees, valued exactly
        K1 = swept.n_trees(1)[k]
        trees = itertools.product(
            range(model.n_actions[k]), *[range(K1)] * model.n_observations[k]
        )
        best = max(evaluate_mbdp(model, _with_first_tree(swept, k, t), gamma) for t in trees)
        assert evaluate_mbdp(model, swept, gamma) == pytest.approx(best, abs=1e-9)
        # and no policy of agent k's beats its exact best response (JESP's, over histories)
        _, exact = best_response(model, policy.to_joint_policy(), k, gamma)
        assert evaluate_mbdp(model, swept, gamma) <= exact + 1e-9


def test_a_one_stage_sweep_is_the_exact_best_response(tiger):
    policy = mbdp(tiger, 1, discount=0.95, max_trees=1, improve_rounds=0).policy
    for k in range(2):
        swept = best_response_sweep(Problem(tiger, 0.95), policy, k, 1)
        _, exact = best_response(tiger, policy.to_joint_policy(), k, 0.95)
        assert evaluate_mbdp(tiger, swept, 0.95) == pytest.approx(exact, abs=1e-12)


def test_sweeps_never_lower_the_value(tiger):
    for seed in range(3):
        result = mbdp(tiger, 12, discount=0.95, max_trees=3, seed=seed)
        assert result.value >= result.stats["mbdp_value"] - 1e-12
        assert result.value == pytest.approx(evaluate_mbdp(tiger, result.policy, 0.95), abs=1e-12)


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
    expected = mbdp(decpomdp.load("dectiger"), 20, discount=0.95, max_trees=3, seed=2).value
    assert out["value"] == pytest.approx(expected, abs=1e-12)
    loaded = load_mbdp_policy(path)
    assert evaluate_mbdp(decpomdp.load("dectiger"), loaded, 0.95) == pytest.approx(out["value"])


def test_cli_plan_mbdp_text_and_imbdp(capsys):
    from decpomdp.cli import main

    argv = ["plan", "paper-grid", "--horizon", "6", "--method", "mbdp", "--quiet"]
    assert main(argv + ["--imbdp-observations", "1", "--max-trees", "2"]) == 0
    text = capsys.readouterr().out
    assert "paper-grid: mbdp value" in text and "not proven optimal" in text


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


def test_one_agent_is_a_pomdp_tree_search(random_model):
    from decpomdp.planning import brute_force

    model = random_model(np.random.default_rng(3), 3, (2,), (2,))
    exact = brute_force(model, 3, discount=0.9).value
    # 2 actions x 2^2 maps = 8 depth-2 trees: K = 8 keeps every tree
    assert mbdp(model, 3, discount=0.9, max_trees=8).value == pytest.approx(exact, abs=1e-9)
    assert mbdp(model, 3, discount=0.9, max_trees=1).value <= exact + 1e-9
