"""Training with BenchMARL on a tiny budget: records with value, CI and provenance, the
same policy for the same seed, and the quick MARL suite's rows never above the bounds."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("benchmarl")

import torch  # noqa: E402

from decpomdp.evaluation import evaluate  # noqa: E402
from decpomdp.marl import train  # noqa: E402
from decpomdp.problems import load  # noqa: E402
from decpomdp.suite import load_suite, marl_suite_path, run_suite  # noqa: E402
from decpomdp.suite.tasks import SuiteTask, run_method  # noqa: E402

torch.set_num_threads(1)


def _task(method, kind, options, trials=20, problem="dectiger"):
    return SuiteTask(problem, "paper", 50, 0.95, method, kind, options, trials, 0, 600.0,
                     None)


def test_a_tiny_run_gives_a_record_with_value_ci_and_provenance():
    out = run_method(_task("mappo", "marl", {"frames": 2000, "seeds": 2}, trials=21))
    assert out["sampled"] and out["n"] == 22 and out["seeds"] == 2  # ceil(21 / 2) per seed
    assert out["ci95"][0] <= out["value"] <= out["ci95"][1]
    assert len(out["per_seed"]) == 2 and all(f >= 2000 for f in out["frames_trained"])
    assert out["library"]["name"] == "BenchMARL"
    assert set(out["library"]["versions"]) == {"benchmarl", "torchrl", "tensordict", "torch"}
    settings = out["marl_settings"]
    assert settings["experiment"]["gamma"] == 0.95
    assert settings["experiment"]["max_n_frames"] == 2000
    assert settings["model"]["hidden_size"] == 64  # the adapter's default, recorded
    mmdp = run_method(_task("mmdp", "mmdp", {}))
    assert out["value"] - 4 * out["stderr"] <= mmdp["value"]


def test_the_same_seed_gives_the_same_policy_and_scores():
    model = load("dectiger")
    runs = [train(model, "ippo", frames=1000, horizon=50, discount=0.95, seed=4)
            for _ in range(2)]
    a, b = (r.policy.to_arrays() for r in runs)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    scores = [evaluate(model, r.policy, test_steps=50, episodes=20, discount=0.95,
                       seed=np.random.default_rng(9)) for r in runs]
    np.testing.assert_array_equal(*scores)


def test_settings_reach_benchmarl_and_unknown_ones_are_refused():
    from decpomdp.errors import ConfigError

    model = load("dectiger")
    r = train(model, "qmix", frames=600, horizon=50, seed=0,
              settings={"algorithm": {"mixing_embed_dim": 8}, "model": {"hidden_size": 4}})
    assert r.settings["algorithm"]["mixing_embed_dim"] == 8
    assert r.policy.gru[0].W_hh.shape == (12, 4)
    with pytest.raises(ConfigError, match="not a field"):
        train(model, "qmix", frames=600, settings={"model": {"hidden": 4}})
    with pytest.raises(ConfigError, match="fixed by the adapter"):
        train(model, "ippo", frames=600, settings={"experiment": {"loggers": ["csv"]}})
    with pytest.raises(ConfigError, match="algorithm must be"):
        train(model, "vdn", frames=600)


def test_the_quick_marl_suite_never_exceeds_the_bounds_and_resumes(tmp_path):
    spec = load_suite(marl_suite_path(quick=True))
    outcome = run_suite(spec, tmp_path / "marl-quick", workers=1)
    marl = [r for r in outcome.records if r["kind"] == "marl"]
    assert len(marl) == 6 and all(r["status"] == "ok" for r in marl)
    assert {r["problem"] for r in marl} == {"dectiger", "paper-grid"}
    assert all(r["library"]["name"] == "BenchMARL" and r["decentralized"] for r in marl)
    bound_checks = [c for c in outcome.checks if c["check"] == "decentralized <= upper bounds"
                    and c["method"] in ("ippo", "mappo", "qmix")]
    assert len(bound_checks) == 12 and all(c["passed"] for c in bound_checks), bound_checks
    again = run_suite(spec, tmp_path / "marl-quick", workers=1)
    assert again.ran == 0


# --- the replay buffer's memory (estimated before anything is allocated) ---

@pytest.mark.parametrize("problem", ["dectiger", "fireFighting_2_3_3"])
def test_the_frame_estimate_bounds_what_the_buffer_allocates(problem):
    """frame_bytes is above what BenchMARL's storage allocates per frame, and not by more
    than twice (so the cap it sets is not needlessly small)."""
    from decpomdp.marl.env import features_of
    from decpomdp.marl.experiment import frame_bytes

    model = load(problem)
    r = train(model, "qmix", frames=600, horizon=50, seed=0)
    estimate = frame_bytes(model.flatten(), features_of(model.flatten(), 50))
    assert r.buffer_bytes_per_frame is not None
    assert r.buffer_bytes_per_frame <= estimate <= 2 * r.buffer_bytes_per_frame


def test_the_buffer_keeps_what_the_memory_limit_holds():
    """A run that would fill more than memory_limit keeps the latest whole episodes that fit
    (its settings say how many); one whose first batch does not fit is refused before
    training, with the sizes."""
    from decpomdp.budget import BudgetExceeded
    from decpomdp.marl.experiment import buffer_frames

    assert buffer_frames(10**6, 1000, 10**8, 50, 6000, 10**6) == 100_000
    assert buffer_frames(10**5, 1000, 10**9, 50, 6000, 10**6) == 10**6  # fits: unchanged
    assert buffer_frames(10**6, 1000, 10**8 + 999, 50, 6000, 10**6) == 100_000  # episodes
    with pytest.raises(BudgetExceeded, match="one collected batch of 6,000 frames"):
        buffer_frames(10**6, 1000, 5 * 10**6, 50, 6000, 10**6)
    from decpomdp.marl.env import features_of
    from decpomdp.marl.experiment import frame_bytes

    model = load("dectiger")
    per = frame_bytes(model.flatten(), features_of(model.flatten(), 50))
    r = train(model, "qmix", frames=12_000, horizon=50, seed=0, memory_limit=9_000 * per + 99)
    assert r.settings["experiment"]["off_policy_memory_size"] == 9_000  # of 12,000 trained
    with pytest.raises(BudgetExceeded, match="replay buffer"):
        train(model, "qmix", frames=12_000, horizon=50, seed=0, memory_limit=5_000 * per)


def test_the_guide_states_the_buffer_as_the_code_does():
    """docs/guide/marl.md's buffer row and sentence: BenchMARL's default size, the storage
    of 10^6 frames on fireFighting_2_4_3 (frame_bytes without its quarter of margin) and
    train's default memory_limit are the code's."""
    import inspect
    from pathlib import Path

    from benchmarl.experiment import ExperimentConfig

    from decpomdp.marl.env import features_of
    from decpomdp.marl.experiment import frame_bytes

    guide = " ".join((Path(__file__).resolve().parents[2] / "docs" / "guide" / "marl.md")
                     .read_text().split())
    assert ExperimentConfig.get_from_yaml().off_policy_memory_size == 10**6
    assert "| `off_policy_memory_size` | 10^6 |" in guide
    flat = load("fireFighting_2_4_3").flatten()
    gb = frame_bytes(flat, features_of(flat, 50)) / 1.25 * 10**6 / 1e9
    assert f"on fireFighting_2_4_3's {flat.n_states:,} states 10^6 frames take about {gb:.0f} GB" \
        in guide
    default = inspect.signature(train).parameters["memory_limit"].default
    assert f'`train(..., memory_limit="{default}")`' in guide
