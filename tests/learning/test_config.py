"""LearnerConfig: defaults, validation naming the field, round trip."""

from __future__ import annotations

import dataclasses

import pytest

from decpomdp.errors import ConfigError
from decpomdp.learning import LearnerConfig, learn


def test_every_field_has_doc():
    for f in dataclasses.fields(LearnerConfig):
        assert f.metadata.get("doc"), f.name


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"beta": 0.0}, "beta"),
        ({"beta": float("nan")}, "beta"),
        ({"alpha_win": -1.0}, "alpha_win"),
        ({"tau": 0.0}, "tau"),
        ({"init": "pessimistic"}, "init"),
        ({"actor": "adam"}, "actor"),
        ({"step_rule": "sometimes"}, "step_rule"),
        ({"schedule": "cosine"}, "schedule"),
        ({"schedule_power": 1.5}, "schedule_power"),
        ({"value_features": "rbf"}, "value_features"),
        ({"tracking": "psychic"}, "tracking"),
        ({"action_estimate": "greedy"}, "action_estimate"),
        ({"reward_beliefs": "yes"}, "reward_beliefs"),
        ({"discount": 1.0}, "discount"),
    ],
)
def test_invalid_values_name_the_field(changes, field):
    with pytest.raises(ConfigError, match=field):
        LearnerConfig(**changes)


def test_alpha_lose_must_exceed_alpha_win():
    with pytest.raises(ConfigError, match="alpha_lose.*alpha_win"):
        LearnerConfig(alpha_win=0.01, alpha_lose=0.01)


def test_round_trip_dict():
    cfg = LearnerConfig(tau=2.0, action_estimate="uniform", discount=0.9)
    assert LearnerConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ConfigError, match="bogus"):
        LearnerConfig.from_dict({"bogus": 1})


def test_independent_tracking_needs_ti(tiger):
    with pytest.raises(ConfigError, match="tracking"):
        learn(tiger, LearnerConfig(tracking="independent"), steps=1)


def test_discount_one_is_refused():
    import decpomdp

    model = decpomdp.load("dectiger")  # the file's discount is 1
    with pytest.raises(ConfigError, match="discount"):
        learn(model, steps=1)


@pytest.mark.parametrize("kw", [{"steps": -1}, {"trials": 0}, {"seed": -3}, {"engine": "gpu"}])
def test_bad_arguments(tiger, kw):
    with pytest.raises(ConfigError):
        learn(tiger, **kw)
