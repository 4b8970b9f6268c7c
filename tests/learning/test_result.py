"""LearnResult: save/load round trip, atomic writes, refusal on another model."""

from __future__ import annotations

import numpy as np
import pytest

import decpomdp
from decpomdp.errors import ConfigError
from decpomdp.evaluation import evaluate
from decpomdp.learning import LearnerConfig, LearnResult, learn


def test_round_trip(tmp_path, tiger):
    cfg = LearnerConfig(action_estimate="uniform", tau=2.0)
    r = learn(tiger, cfg, steps=60, trials=3, seed=4, first_trial=2, record_rewards=True)
    path = r.save(tmp_path / "policies.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["policies.npz"]  # no temp files left
    back = LearnResult.load(path, model=tiger)
    assert back.config == cfg
    for name in ("theta", "theta_bar", "v", "w", "wins", "losses", "impossible", "rewards"):
        np.testing.assert_array_equal(getattr(back, name), getattr(r, name))
    for name in ("steps", "seed", "first_trial", "trials", "engine", "model_name", "model_hash",
                 "discount", "model_discount"):
        assert getattr(back, name) == getattr(r, name)
    assert back.version == decpomdp.__version__
    np.testing.assert_array_equal(evaluate(tiger, back), evaluate(tiger, r))


def test_load_refuses_another_model(tmp_path, tiger, grid):
    path = learn(tiger, steps=5).save(tmp_path / "p.npz")
    with pytest.raises(ConfigError, match="learned on model 'dectiger'"):
        LearnResult.load(path, model=grid)
    other_discount = decpomdp.load("dectiger", discount=0.9)
    with pytest.raises(ConfigError):
        LearnResult.load(path, model=other_discount)


def test_overwrite_is_atomic(tmp_path, tiger):
    path = tmp_path / "p.npz"
    learn(tiger, steps=5, seed=1).save(path)
    second = learn(tiger, steps=5, seed=2)
    second.save(path)
    np.testing.assert_array_equal(LearnResult.load(path).theta, second.theta)
