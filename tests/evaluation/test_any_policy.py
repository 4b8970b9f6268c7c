"""Every policy kind through the one Policy interface, the one simulator and one evaluate()."""

from __future__ import annotations

import numpy as np
import pytest

import decpomdp
from decpomdp.errors import ConfigError
from decpomdp.evaluation import evaluate, evaluate_learned, run_episodes
from decpomdp.learning import LearnedPolicy, LearnerConfig, learn
from decpomdp.learning.engines import trial_streams
from decpomdp.planning import evaluate_policy
from decpomdp.planning.controllers.planner import controller_system
from decpomdp.planning.local.jesp import random_policy
from decpomdp.planning.policies.acting import (
    ControllerPolicy,
    CountingPolicy,
    load_policy_file,
    save_policy_file,
)
from decpomdp.policy import Policy
from decpomdp.statistics import Summary


@pytest.mark.parametrize("name", ["paper-grid", "dectiger"])
def test_learned_trial_as_a_policy_scores_what_the_kernels_give(name):
    model = decpomdp.load(name, discount=0.95)
    result = learn(model, LearnerConfig(discount=0.95), steps=300, trials=3, seed=11)
    fast = evaluate_learned(model, result, test_steps=30, episodes=2)
    for i in range(result.trials):
        policy = LearnedPolicy(model, result, trial=i)
        assert isinstance(policy, Policy)
        stream = trial_streams(result.seed, 1, first_trial=i, child=1)[0]
        slow = run_episodes(model, policy, test_steps=30, episodes=2, discount=0.95, rng=stream)
        np.testing.assert_allclose(slow, fast[i], rtol=0, atol=1e-9)
    # evaluate() still takes a LearnResult with today's arguments and result shape
    np.testing.assert_array_equal(evaluate(model, result, test_steps=30, episodes=2), fast)


def _within(summary: Summary, exact: float, sigmas: float = 4.0) -> bool:
    return abs(summary.mean - exact) <= sigmas * summary.stderr + 1e-9


def test_policy_tree_monte_carlo_matches_its_exact_value(tiger):
    model = decpomdp.load("dectiger")
    for seed in range(3):
        tree = random_policy(model, 4, rng=seed)
        exact = evaluate_policy(model, tree)
        scores = evaluate(model, tree, test_steps=4, episodes=3000, seed=seed)
        assert scores.shape == (1, 3000)
        assert _within(Summary.of(scores[0]), exact), (seed, exact, Summary.of(scores[0]))


def test_policy_tree_refuses_to_act_past_its_horizon():
    model = decpomdp.load("dectiger")
    with pytest.raises(ConfigError, match="horizon 2"):
        evaluate(model, random_policy(model, 2, rng=0), test_steps=3)


def _random_controllers(model, n_nodes, rng):
    psi = tuple(rng.dirichlet(np.ones(a), size=n_nodes) for a in model.n_actions)
    eta = tuple(rng.dirichlet(np.ones(n_nodes), size=(n_nodes, z)) for z in model.n_observations)
    iota = tuple(rng.dirichlet(np.ones(n_nodes)) for _ in model.n_actions)
    return psi, eta, iota


def _exact_controller_score(model, psi, eta, iota, gamma, horizon):
    r, M, _, _ = controller_system(model, psi, eta, gamma)
    x = np.outer(np.outer(iota[0], iota[1]).ravel(), model.b0).ravel()
    total = 0.0
    for t in range(horizon):
        total += gamma**t * float(x @ r.ravel())
        x = x @ M
    return total


def test_stochastic_controllers_monte_carlo_matches_the_markov_chain(tiger):
    rng = np.random.default_rng(5)
    psi, eta, iota = _random_controllers(tiger, 3, rng)
    exact = _exact_controller_score(tiger, psi, eta, iota, 0.95, 10)
    scores = evaluate(tiger, ControllerPolicy(psi, eta, iota), test_steps=10, episodes=3000,
                      seed=1, discount=0.95)
    assert _within(Summary.of(scores[0]), exact), (exact, Summary.of(scores[0]))


def test_counting_controllers_reach_the_spec_landmark(tiger):
    """SPEC 7: margin-3 counting controllers score 10.874 exactly over 50 steps at 0.95."""
    scores = evaluate(tiger, CountingPolicy(tiger, margin=3), test_steps=50, episodes=3000,
                      seed=2, discount=0.95)
    summary = Summary.of(scores[0])
    assert _within(summary, 10.874), summary
    always_listen = -2 * (1 - 0.95**50) / 0.05
    assert summary.ci95[0] > always_listen


def test_counting_controllers_need_dec_tiger_names(grid):
    with pytest.raises(ConfigError, match="Dec-Tiger's names"):
        CountingPolicy(grid)


def test_policy_files_round_trip_every_kind(tiger, tmp_path):
    rng = np.random.default_rng(0)
    kinds = [
        random_policy(tiger, 3, rng=1),
        ControllerPolicy(*_random_controllers(tiger, 2, rng)),
        CountingPolicy(tiger, margin=2, reward_aware=True),
    ]
    for policy in kinds:
        path = tmp_path / f"{type(policy).__name__}.json"
        save_policy_file(path, policy, tiger)
        again = load_policy_file(path, tiger)
        assert type(again) is type(policy)
        a = evaluate(tiger, policy, test_steps=3, episodes=50, seed=4)
        b = evaluate(tiger, again, test_steps=3, episodes=50, seed=4)
        np.testing.assert_array_equal(a, b)


def test_policy_file_for_another_model_is_refused(tiger, tmp_path):
    path = tmp_path / "p.json"
    save_policy_file(path, CountingPolicy(tiger), tiger)
    with pytest.raises(ConfigError, match="content hashes differ"):
        load_policy_file(path, tiger.with_discount(0.5))


def test_evaluate_rejects_what_is_not_a_policy(tiger):
    with pytest.raises(ConfigError, match="implement decpomdp.policy.Policy"):
        evaluate(tiger, object())


def test_mbdp_policy_file_round_trip_and_exact_value(tiger, tmp_path):
    from decpomdp.planning.mbdp.planner import evaluate_mbdp, mbdp

    result = mbdp(tiger, 5, discount=0.95, max_trees=2, seed=0)
    path = tmp_path / "mbdp.json"
    save_policy_file(path, result.policy, tiger)
    again = load_policy_file(path, tiger)
    assert evaluate_mbdp(tiger, again, 0.95) == pytest.approx(result.value, abs=1e-12)
    scores = evaluate(tiger, again, test_steps=5, episodes=3000, seed=3, discount=0.95)
    assert _within(Summary.of(scores[0]), result.value)


def test_cli_evaluates_a_policy_file(tiger, tmp_path, capsys):
    import json

    from decpomdp.cli import main

    path = tmp_path / "counting.json"
    save_policy_file(path, CountingPolicy(tiger, margin=3), tiger)
    assert main(["evaluate", str(path), "--episodes", "1500", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["kind"] == "counting" and out["episodes"] == 1500 and out["discount"] == 0.95
    assert abs(out["mean"] - 10.874) <= 4 * out["stderr"]
    bad = tmp_path / "bad.json"
    bad.write_text('{"a": 1}')
    assert main(["evaluate", str(bad)]) == 2
    assert "not a policy file" in capsys.readouterr().err


def test_evaluate_scores_a_factored_result_as_its_own_test_runs():
    from decpomdp.learning.factored import learn_factored, prepare_factored, run_scores
    from decpomdp.learning.factored import reference as R

    model = decpomdp.load("robot-grid:agents=4")
    result = learn_factored(model, steps=300, trials=3, seed=1)
    scores = evaluate(model, result, episodes=3, seed=1)
    assert scores.shape == (3, 3)
    # episode 0 on the trial's own testing stream is the result's own test run, to the bit
    np.testing.assert_array_equal(scores[:, 0], result.scores)
    # the later episodes continue the stream: the plain NumPy engine's runs, drawn by hand
    fa = prepare_factored(model, result.config)
    n = model.n_agents
    for i, g in enumerate(trial_streams(1, 3, 0, child=1)):
        U = g.random((3, n + 2 * n * 50))
        by_hand = [R.test_run(fa, result.theta_loc[i], result.theta_pair[i], U[e])
                   for e in range(3)]
        np.testing.assert_allclose(scores[i], by_hand, rtol=0, atol=1e-9)
    assert np.ptp(scores) > 0  # not one number repeated
    # another seed, another model, greedy: named errors
    assert not np.array_equal(evaluate(model, result, episodes=3, seed=2), scores)
    np.testing.assert_allclose(evaluate(model, result, episodes=3, seed=1, engine="reference"),
                               scores, rtol=0, atol=1e-9)
    with pytest.raises(ConfigError, match="greedy"):
        evaluate(model, result, greedy=True)
    with pytest.raises(ConfigError, match="learned on model"):
        evaluate(decpomdp.load("robot-grid:agents=5"), result)
    assert run_scores(fa, result.theta_loc, result.theta_pair, 1, 0, 3, 50).tolist() == \
        scores.tolist()
