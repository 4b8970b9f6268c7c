"""decpomdp.sweeps.cells and .summary: content-derived seeds, cell keys, statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sweep_standin import STANDIN

from decpomdp.sweeps import cell_seed, cell_statistics, cells_of, parse_sweep
from decpomdp.sweeps.summary import t_quantile_975


def spec_of(text: str):
    return parse_sweep(text, path="s.toml")


def by_content(cells):
    return {(c.problem, tuple(sorted(c.point.items()))): c for c in cells}


def test_seeds_follow_the_documented_derivation():
    spec = spec_of(STANDIN)
    cell = cells_of(spec)[0]
    identity = {"problem": cell.problem, "discount": spec.discount, "config": spec.configs[0]}
    assert cell.task.seed == cell_seed(7, identity)
    assert 0 <= cell.task.seed < 2**63
    assert len({c.task.seed for c in cells_of(spec)}) == spec.n_cells


def test_adding_cells_or_trials_keeps_the_other_cells_seeds():
    base = by_content(cells_of(spec_of(STANDIN)))
    bigger = spec_of(STANDIN.replace('problems = ["paper-grid", "dectiger"]',
                                     'problems = ["broadcastChannel", "paper-grid", "dectiger"]')
                     .replace("beta = [0.01, 0.1]", "beta = [0.3, 0.1, 0.01]")
                     .replace("trials = 5", "trials = 9"))
    more = by_content(cells_of(bigger))
    assert set(base) < set(more)
    for content, cell in base.items():
        assert more[content].task.seed == cell.task.seed
        assert more[content].key != cell.key  # 9 trials is another result: another file


def test_sweep_seed_and_discount_change_the_seeds():
    base = by_content(cells_of(spec_of(STANDIN)))
    for change in ("seed = 8", "seed = 7\ndiscount = 0.95"):
        other = by_content(cells_of(spec_of(STANDIN.replace("seed = 7", change))))
        assert all(other[k].task.seed != c.task.seed for k, c in base.items())


@settings(max_examples=20, deadline=None)
@given(betas=st.lists(st.sampled_from([0.01, 0.02, 0.05, 0.1, 0.2]), min_size=1, max_size=5,
                      unique=True))
def test_a_cell_seed_depends_only_on_its_content(betas):
    """Property: any subset of beta values, in any order, gives each cell the same seeds."""
    full = by_content(cells_of(spec_of(STANDIN.replace(
        "beta = [0.01, 0.1]", "beta = [0.01, 0.02, 0.05, 0.1, 0.2]"))))
    part = cells_of(spec_of(STANDIN.replace("beta = [0.01, 0.1]", f"beta = {betas}")))
    for content, cell in by_content(part).items():
        assert (cell.task.seed, cell.key) == (full[content].task.seed, full[content].key)
        assert cell.filename == full[content].filename


def test_t_quantiles():
    assert t_quantile_975(1) == pytest.approx(12.7062047, rel=1e-8)
    assert t_quantile_975(10) == pytest.approx(2.2281389, rel=1e-7)
    # the expansion takes over smoothly after the table
    assert t_quantile_975(31) == pytest.approx(2.0395134, abs=2e-6)
    assert t_quantile_975(60) == pytest.approx(2.0002978, abs=1e-6)
    assert t_quantile_975(10**6) == pytest.approx(1.959964, abs=1e-5)
    assert math.isnan(t_quantile_975(0))


def test_cell_statistics():
    scores = np.array([[1.0, 3.0], [2.0, 4.0], [6.0, 8.0]])  # trial means 2, 3, 7
    stats = cell_statistics(scores)
    assert stats["trial_scores"] == [2.0, 3.0, 7.0]
    assert stats["mean"] == pytest.approx(4.0)
    assert stats["stderr"] == pytest.approx(np.std([2, 3, 7], ddof=1) / np.sqrt(3))
    half = 4.302652730 * stats["stderr"]
    assert stats["ci95"] == pytest.approx([4.0 - half, 4.0 + half])
    one = cell_statistics([5.0])
    assert one["mean"] == 5.0 and math.isnan(one["stderr"])


def test_fields_added_to_the_learner_keep_earlier_sweeps_seeds():
    """Cell 0 of sweeps/step_sizes.toml had this seed before LearnerConfig gained hat_knots
    and entropy_bonus (computed by that version): adding fields changes no earlier cell."""
    from pathlib import Path

    from decpomdp.sweeps.cells import cells_of
    from decpomdp.sweeps.spec import load_sweep

    path = Path(__file__).resolve().parents[2] / "sweeps" / "step_sizes.toml"
    cells = cells_of(load_sweep(path))
    assert cells[0].task.seed == 9012821990221475095
    assert "hat_knots" in cells[0].task.config  # the task still runs with every field
