"""The fidelity study's pre-registered sweep (sweeps/fidelity.toml, docs/fidelity.md)."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

import decpomdp
from decpomdp.learning import LearnerConfig
from decpomdp.learning.arrays import prepare
from decpomdp.sweeps.cells import cells_of
from decpomdp.sweeps.spec import load_sweep

FILE = Path(__file__).resolve().parents[2] / "sweeps" / "fidelity.toml"


@pytest.fixture(scope="module")
def spec():
    return load_sweep(FILE)


def test_at_least_a_thousand_cells_over_both_problems(spec):
    assert spec.n_cells >= 1000
    assert spec.trials == 100 and spec.steps == 10_000 and spec.test_steps == 50
    assert "dectiger" in spec.problems
    assert {"paper-grid", "paper-grid:reward=being", "paper-grid:reset=same-step"} <= set(
        spec.problems)


def test_the_reading_space_of_spec_8_is_covered(spec):
    seen = {name: {c[name] for c in spec.configs} for name in spec.configs[0]}
    assert seen["discount"] == {0.9, 0.95, 0.99}
    assert seen["action_estimate"] == {"optimistic", "paper-literal", "uniform"}
    assert seen["reward_beliefs"] == {False, True}
    assert {"belief", "quadratic", "hat"} <= seen["value_features"]
    assert len(seen["tau"]) >= 3 and len(seen["beta"]) >= 2 and len(seen["alpha_win"]) >= 2
    # SPEC's defaults (the paper preset) are one of the cells, at each discount
    paper = LearnerConfig().to_dict()
    for gamma in (0.9, 0.95, 0.99):
        assert {**paper, "discount": gamma} in [dict(c) for c in spec.configs]


def test_every_cell_is_valid_and_none_uses_seed_0(spec):
    cells = cells_of(spec)
    assert len(cells) == spec.n_cells
    assert spec.seed == 7000
    seeds = [c.task.seed for c in cells]
    assert 0 not in seeds and len(set(seeds)) == len(seeds)  # disjoint from the evaluation seed
    for cell in cells:
        LearnerConfig(**cell.task.config)  # every config is one the learner accepts
    # every problem with every discount and feature set prepares (Q*, features) without error
    models = {p: decpomdp.load(p) for p in spec.problems}
    for problem, gamma, kind in itertools.product(spec.problems, (0.9, 0.95, 0.99),
                                                  ("belief", "quadratic", "hat")):
        arr = prepare(models[problem], LearnerConfig(discount=gamma, value_features=kind))
        assert arr.gamma == gamma and arr.n_features >= arr.n_states


def test_the_follow_up_sweep_holds_the_main_sweeps_reading_on_its_own_seeds(spec):
    follow = load_sweep(FILE.with_name("fidelity_tuned.toml"))
    assert follow.seed not in (0, spec.seed) and follow.steps == 100_000
    assert list(follow.problems) == ["dectiger"] and follow.n_cells == 18
    seeds = {c.task.seed for c in cells_of(follow)}
    assert 0 not in seeds and not seeds & {c.task.seed for c in cells_of(spec)}
    for config in follow.configs:
        cfg = LearnerConfig(**config)
        assert (cfg.value_features, cfg.action_estimate, cfg.discount) == ("hat", "uniform", 0.95)
