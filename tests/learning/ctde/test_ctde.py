"""The ``ctde`` learner (docs/ctde.md): engines equal, equations against independent checks."""

from __future__ import annotations

import numpy as np
import pytest

import decpomdp
from decpomdp.budget import BudgetExceeded
from decpomdp.errors import ConfigError
from decpomdp.evaluation import evaluate
from decpomdp.learning.ctde import CtdeConfig, MemoryPolicy, learn_ctde
from decpomdp.learning.ctde import reference as ref
from decpomdp.learning.ctde.arrays import prepare_ctde, window_of
from decpomdp.learning.engines import trial_streams


@pytest.fixture(scope="module")
def tiger():
    return decpomdp.load("dectiger")


@pytest.mark.parametrize("critic", ["state", "counterfactual"])
@pytest.mark.parametrize("problem, window", [("dectiger", 2), ("paper-grid", 1),
                                             ("random-ti", 2)])
def test_engines_agree(problem, window, critic, request):
    model = request.getfixturevalue("ti3") if problem == "random-ti" else decpomdp.load(problem)
    extra = {"entropy": 0.05, "critic_init": "mmdp"} if critic == "counterfactual" else {}
    config = CtdeConfig(window=window, alpha=0.2, beta=0.2, episode=7, discount=0.9,
                        critic=critic, reward_scale="range", **extra)
    a = learn_ctde(model, config, steps=300, trials=4, seed=11, engine="reference")
    b = learn_ctde(model, config, steps=300, trials=4, seed=11, engine="compiled")
    np.testing.assert_allclose(a.theta, b.theta, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.returns, b.returns, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(a.scores, b.scores)
    assert np.abs(a.theta).max() > 0.01  # the policies moved


def test_trials_independent_of_batch(tiger):
    config = CtdeConfig(window=2, discount=0.95)
    whole = learn_ctde(tiger, config, steps=200, trials=5, seed=3)
    alone = learn_ctde(tiger, config, steps=200, trials=1, seed=3, first_trial=3)
    np.testing.assert_array_equal(whole.theta[3], alone.theta[0])
    assert whole.scores[3] == alone.scores[0]
    chunked = learn_ctde(tiger, config, steps=200, trials=5, seed=3,
                         memory_limit=2 * prepare_ctde(tiger, config).bytes_per_trial())
    np.testing.assert_array_equal(whole.theta, chunked.theta)


def test_score_is_evaluate_of_the_policy(tiger):
    """A trial's test score is evaluate() of its MemoryPolicy on its testing stream."""
    result = learn_ctde(tiger, CtdeConfig(window=2, discount=0.95), steps=500, trials=3,
                        seed=4)
    for i in range(3):
        rng = trial_streams(4, 3, 0, child=1)[i]
        again = evaluate(tiger, result.policy(i), test_steps=50, episodes=1, seed=rng,
                         discount=0.95)
        assert again[0, 0] == pytest.approx(result.scores[i], abs=1e-12)


def test_memory_is_a_shifting_window():
    """m encodes the last K tokens: decoding it gives the last K (action, observation)."""
    model = decpomdp.load("dectiger")
    arr = prepare_ctde(model, CtdeConfig(window=3))
    B = int(arr.tokens[0])
    rng = np.random.default_rng(0)
    m, history = 0, []
    for _ in range(10):
        a, z = int(rng.integers(3)), int(rng.integers(2))
        m = ref.next_memory(arr, 0, m, a, z)
        history.append(1 + a * 2 + z)
        digits = [(m // B**j) % B for j in range(3)][::-1]
        want = ([0, 0, 0] + history)[-3:]
        assert digits == want


def test_window_cap():
    assert window_of(2, 7, 3) == 3
    assert window_of(2**20, 7, 3) == 1  # 2^20 · 49 > 2^22
    assert window_of(2**16, 7, 5) == 2  # 2^16 · 49 <= 2^22 < 2^16 · 343


def test_compatible_features_by_finite_differences():
    """phi = d log pi(a|m) / d theta[m] = e_a - pi (the row the reference updates)."""
    rng = np.random.default_rng(1)
    theta = rng.normal(size=4) * 3
    for a in range(4):
        phi = -ref.policy_row(theta)
        phi[a] += 1.0
        h = 1e-6
        fd = np.array([(np.log(ref.policy_row(theta + h * np.eye(4)[c])[a])
                        - np.log(ref.policy_row(theta - h * np.eye(4)[c])[a])) / (2 * h)
                       for c in range(4)])
        np.testing.assert_allclose(phi, fd, atol=1e-7)


def test_critic_learns_a_fixed_policys_value():
    """With alpha = 0 (a fixed uniform policy) and one-step episodes on a one-state model,
    the critic's value at the start, v0 + Σ_k v_k, converges to the expected reward."""
    model = decpomdp.load("prisoners")  # one state
    config = CtdeConfig(window=1, alpha=0.0, beta=0.01, episode=1, discount=0.9,
                        critic="state", reward_scale="none")
    arr = prepare_ctde(model, config)
    trial = ref.new_trial(arr)
    gen = np.random.default_rng(0)
    values = []
    for i in range(30000):
        ref.episode(arr, trial, gen.random(arr.draws_per_episode), 1)
        if i >= 10000:
            values.append(trial.v0[0] + trial.v[:, 0, 0].sum())
    A = arr.reward.shape[0]
    r = arr.reward[:, 0, 0, :]
    expected = float(np.mean([(arr.O[a, 0, :] * r[a]).sum() if r.shape[1] > 1 else r[a, 0]
                              for a in range(A)]))
    assert np.mean(values) == pytest.approx(expected, abs=0.05)
    assert abs(expected) > 0.5  # the check is not of a zero


def test_window_policy_reads_its_own_history_only(tiger):
    result = learn_ctde(tiger, CtdeConfig(window=2, discount=0.95), steps=300, trials=1)
    policy = result.policy(0)
    policy.reset()
    policy.observe(np.array([0, 0]), np.array([1, 0]), -2.0)
    p0 = policy.probabilities(0)
    policy.reset()
    policy.observe(np.array([0, 2]), np.array([1, 1]), 9.0)  # another agent's entries differ
    np.testing.assert_array_equal(policy.probabilities(0), p0)


@pytest.mark.parametrize("kwargs, match", [
    ({"window": 0}, "window"), ({"alpha": -1.0}, "alpha"), ({"beta": float("nan")}, "beta"),
    ({"discount": 1.5}, "discount"), ({"episode": 2.5}, "episode")])
def test_config_errors(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        CtdeConfig(**kwargs)


def test_memory_refused_before_allocating(tiger):
    with pytest.raises(BudgetExceeded, match="memory_limit"):
        learn_ctde(tiger, CtdeConfig(window=3), steps=10, trials=1, memory_limit=1000)


def test_no_policies_kept(tiger):
    result = learn_ctde(tiger, CtdeConfig(), steps=10, trials=2, keep_limit=0)
    assert result.theta is None
    with pytest.raises(ConfigError, match="kept no policies"):
        result.policy(0)
    assert isinstance(learn_ctde(tiger, CtdeConfig(), steps=10).policy(0), MemoryPolicy)


def test_cli_learns_what_learn_ctde_learns(capsys):
    import json

    from decpomdp.cli import main

    argv = ["learn", "dectiger", "--learner", "ctde", "--steps", "300", "--trials", "3",
            "--seed", "2", "--window", "3", "--critic", "counterfactual", "--alpha", "1",
            "--beta", "0.1", "--reward-scale", "range", "--discount", "0.95",
            "--episode-steps", "25", "--json", "--quiet"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    config = CtdeConfig(window=3, critic="counterfactual", alpha=1.0, beta=0.1,
                        reward_scale="range", discount=0.95, episode=25)
    direct = learn_ctde(decpomdp.load("dectiger"), config, steps=300, trials=3, seed=2)
    assert out["returns"] == direct.scores.tolist()
    assert out["learner"] == "ctde" and out["config"] == config.to_dict()
    assert out["windows"] == [3, 3]


@pytest.mark.parametrize("argv, message", [
    (["--learner", "ctde", "--tau", "2"], "--tau applies to the joint learner only"),
    (["--window", "2"], "--window applies to --learner ctde only"),
    (["--learner", "ctde", "--greedy"], "the ctde learner tests each trial once"),
    (["--learner", "ctde", "--critic", "state", "--critic-init", "mmdp"],
     "needs critic='counterfactual'")])
def test_cli_refuses_what_does_not_apply(capsys, argv, message):
    from decpomdp.cli import main

    assert main(["learn", "dectiger", "--steps", "10", "--quiet", *argv]) != 0
    assert message in capsys.readouterr().err


SUITE = """
[suite]
name = "ctde-rows"
trials = 12
seed = 4
time_limit = 120
memory_limit = "16G"  # the budget counts the whole pytest process
[criteria.paper]
horizon = 50
discount = 0.95
[methods.random]
[methods.mmdp]
[methods.ctde]
kind = "ctde"
steps = 400
config = { window = 2, critic = "counterfactual", alpha = 1.0, reward_scale = "range" }
[problems.dectiger]
"""


def test_suite_rows_are_learn_ctde(tmp_path):
    """A suite row of kind ctde scores what learn_ctde gives at the suite's seed, is
    decentralized and held to the MMDP by the checks."""
    from decpomdp.suite import parse_suite, run_suite

    outcome = run_suite(parse_suite(SUITE), tmp_path / "out", workers=1)
    row = next(r for r in outcome.records if r["method"] == "ctde")
    assert row["status"] == "ok" and row["decentralized"] is True
    config = CtdeConfig(window=2, critic="counterfactual", alpha=1.0, reward_scale="range",
                        discount=0.95)
    direct = learn_ctde(decpomdp.load("dectiger"), config, steps=400, trials=12, seed=4)
    assert row["value"] == pytest.approx(direct.scores.mean(), abs=1e-12)
    assert row["steps_per_trial"] == 400 and row["learner"] == config.to_dict()
    assert any(c["method"] == "ctde" for c in outcome.checks) and not outcome.failed_checks


def test_suite_refuses_unknown_ctde_fields(tmp_path):
    from decpomdp.suite import parse_suite, run_suite

    text = SUITE.replace('window = 2,', 'windw = 2,')
    outcome = run_suite(parse_suite(text), tmp_path / "out", workers=1)
    row = next(r for r in outcome.records if r["method"] == "ctde")
    assert row["status"] == "error" and "windw" in row["reason"]


def test_the_sparse_draw_is_the_dense_draw():
    """support_of's rows give simulate.sample_index's draw for every uniform, zeros and the
    rounding fallback included."""
    from decpomdp.learning.ctde.arrays import support_of
    from decpomdp.simulate import sample_index

    rng = np.random.default_rng(5)
    T = rng.random((3, 6, 6)) * (rng.random((3, 6, 6)) < 0.4)
    T[:, :, 2] += 1e-3  # every row has an entry
    T /= T.sum(axis=2, keepdims=True)
    index, value, count = support_of(T)
    for a in range(3):
        for s in range(6):
            for u in np.concatenate([rng.random(50), [0.0, 1.0 - 1e-17]]):
                c, y = 0.0, index[a, s, count[a, s] - 1]
                for j in range(count[a, s]):
                    c += value[a, s, j]
                    if u < c:
                        y = index[a, s, j]
                        break
                assert y == sample_index(T[a, s], u)
