"""Selection among candidate learners (decpomdp.learning.selection), every step counted."""

from __future__ import annotations

import numpy as np
import pytest

import decpomdp
from decpomdp.errors import ConfigError
from decpomdp.evaluation import evaluate, evaluate_learned
from decpomdp.learning import LearnerConfig, LearnResult, learn
from decpomdp.learning.selection import candidate_steps, selection_seed

SELECT = LearnerConfig(discount=0.95, candidates=3, selection_runs=4, selection_steps=10)
BUDGET = 3 * 4 * 10 + 3 * 200  # 200 learning steps per candidate


@pytest.fixture(scope="module")
def tiger():
    return decpomdp.load("dectiger").with_discount(0.95)


def test_candidate_steps_count_the_selection_runs_as_experience():
    each = candidate_steps(SELECT, BUDGET)
    assert each == 200
    assert candidate_steps(SELECT, BUDGET + 2) == 200  # floor: never over the budget
    assert 3 * each + 3 * 4 * 10 <= BUDGET + 2
    with pytest.raises(ConfigError, match="cannot pay for candidates=3"):
        candidate_steps(SELECT, 3 * 4 * 10 + 2)


def test_one_candidate_or_no_step_is_no_selection(tiger):
    a = learn(tiger, LearnerConfig(discount=0.95), steps=300, trials=3, seed=11)
    assert a.selection is None
    # with steps = 0 every candidate is the initialisation: no selection runs
    untrained = learn(tiger, SELECT, steps=0, trials=2)
    plain = learn(tiger, LearnerConfig(discount=0.95), steps=0, trials=2)
    assert untrained.selection is None
    np.testing.assert_array_equal(untrained.theta, plain.theta)


def test_the_chosen_candidate_is_the_best_of_an_independent_recomputation(tiger):
    result = learn(tiger, SELECT, steps=BUDGET, trials=4, seed=5)
    # the candidates by hand: trials K i + c of the selection seed, scored by M runs each
    pool = learn(tiger, LearnerConfig(discount=0.95), steps=200, trials=12,
                 seed=selection_seed(5))
    means = evaluate_learned(tiger, pool, test_steps=10, episodes=4).mean(axis=1).reshape(4, 3)
    chosen = means.argmax(axis=1)
    assert result.selection["chosen"] == chosen.tolist()
    np.testing.assert_allclose(result.selection["scores"], means, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(result.theta, pool.theta[np.arange(4) * 3 + chosen])
    np.testing.assert_array_equal(result.w, pool.w[np.arange(4) * 3 + chosen])
    assert result.steps == BUDGET and result.selection["candidate_steps"] == 200
    assert result.seed == 5 and result.trials == 4
    # the candidates differ, so the choice is not vacuous
    assert np.ptp(means, axis=1).max() > 0


def test_a_trial_is_the_same_alone_and_in_a_batch(tiger):
    batch = learn(tiger, SELECT, steps=BUDGET, trials=3, seed=8)
    alone = learn(tiger, SELECT, steps=BUDGET, trials=1, seed=8, first_trial=2)
    np.testing.assert_array_equal(batch.theta[2:], alone.theta)
    assert batch.selection["chosen"][2:] == alone.selection["chosen"]


def test_the_reported_test_run_is_held_out_from_the_selection(tiger):
    result = learn(tiger, SELECT, steps=BUDGET, trials=3, seed=8)
    assert selection_seed(8) != 8
    # the protocol's test run reads the trial's own testing stream (seed 8), which differs
    # from the stream of the candidate's selection runs (the selection seed)
    reported = evaluate(tiger, result, test_steps=10, episodes=4)
    again = evaluate(tiger, result, test_steps=10, episodes=4, seed=selection_seed(8))
    assert not np.array_equal(reported, again)


def test_engines_agree(tiger):
    a = learn(tiger, SELECT, steps=BUDGET, trials=2, seed=3, engine="compiled")
    b = learn(tiger, SELECT, steps=BUDGET, trials=2, seed=3, engine="reference")
    assert a.selection["chosen"] == b.selection["chosen"]
    np.testing.assert_allclose(a.theta, b.theta, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.selection["scores"], b.selection["scores"], rtol=0, atol=1e-9)


def test_save_and_load_keep_the_selection(tiger, tmp_path):
    result = learn(tiger, SELECT, steps=BUDGET, trials=2, seed=3)
    back = LearnResult.load(result.save(tmp_path / "sel.npz"), model=tiger)
    assert back.selection == result.selection
    assert back.config == result.config


@pytest.mark.parametrize("field", ["candidates", "selection_runs", "selection_steps"])
@pytest.mark.parametrize("value", [0, -1, 1.5, True])
def test_bad_selection_fields_are_named(field, value):
    with pytest.raises(ConfigError, match=f"{field} must be an integer >= 1"):
        LearnerConfig(**{field: value})
