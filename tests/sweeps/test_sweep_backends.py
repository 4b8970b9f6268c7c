"""Backends: local with 1 and 2 workers and Ray give identical results (stand-in, real learner)."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from sweep_standin import STANDIN

from decpomdp.engine import RayBackend, make_backend
from decpomdp.errors import ConfigError
from decpomdp.sweeps import cells_of, load_sweep, parse_sweep, run_sweep

VOLATILE = {"seconds", "pid", "learn_seconds", "evaluate_seconds"}

#: A tiny sweep of the real learner: 2 problems x 2 points x 4 trials x 200 steps.
REAL = """
[sweep]
name = "tiny"
problems = ["paper-grid", "dectiger"]
discount = 0.95
seed = 11
trials = 4
steps = 200
test_steps = 50

[config]
alpha_win = 0.001
alpha_lose = 0.004

[grid]
beta = [0.02, 0.05]
"""

def cell_files(out: Path) -> dict[str, dict]:
    return {
        p.name: {k: v for k, v in json.loads(p.read_text()).items() if k not in VOLATILE}
        for p in sorted((out / "cells").glob("*.json"))
    }


@pytest.fixture(scope="module")
def ray_cluster():
    """A local Ray with 2 CPUs for this module, started and stopped here."""
    ray = pytest.importorskip("ray", reason="ray is not installed (the decpomdp[ray] extra)")
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no usage reports from test runs
    ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR", log_to_driver=False)
    try:
        yield ray
    finally:
        ray.shutdown()


def run_everywhere(spec, tmp_path: Path, ray_cluster) -> dict[str, Path]:
    outs = {}
    for name, backend, workers in (("local-1", "local", 1), ("local-2", "local", 2)):
        outs[name] = tmp_path / name
        assert run_sweep(spec, outs[name], backend=backend, workers=workers).ran == spec.n_cells
    outs["ray-2"] = tmp_path / "ray-2"
    with RayBackend(workers=2) as backend:  # joins the module's Ray and leaves it running
        assert run_sweep(spec, outs["ray-2"], backend=backend).ran == spec.n_cells
    assert ray_cluster.is_initialized()
    return outs


def assert_identical(outs: dict[str, Path]) -> None:
    first, *rest = outs.values()
    assert cell_files(first)
    for out in rest:
        assert cell_files(out) == cell_files(first), out.name
        assert (out / "summary.csv").read_bytes() == (first / "summary.csv").read_bytes()


def test_standin_identical_on_local_and_ray(tmp_path, ray_cluster):
    spec = parse_sweep(STANDIN, path="standin.toml")
    assert_identical(run_everywhere(spec, tmp_path, ray_cluster))


def test_real_learner_identical_on_local_and_ray(tmp_path, ray_cluster):
    spec = parse_sweep(REAL, path="tiny.toml")
    outs = run_everywhere(spec, tmp_path, ray_cluster)
    assert_identical(outs)
    records = [json.loads(p.read_text()) for p in sorted((outs["local-1"] / "cells").glob("*"))]
    assert all(np.isfinite(r["mean"]) and len(r["trial_scores"]) == 4 for r in records)


def test_a_cell_is_learn_then_evaluate_with_its_seed(tmp_path):
    """The cell's scores are exactly those of ``learn(seed=cell seed)`` + ``evaluate``."""
    import decpomdp
    from decpomdp.evaluation import evaluate
    from decpomdp.learning import LearnerConfig, learn

    spec = parse_sweep(REAL.replace('"paper-grid", ', ""), path="tiny.toml")
    outcome = run_sweep(spec, tmp_path / "out", workers=1)
    cell = cells_of(spec)[1]
    record = outcome.records[1]
    assert record["seed"] == cell.task.seed and record["config"]["beta"] == 0.05
    model = decpomdp.load("dectiger", discount=0.95)
    result = learn(model, LearnerConfig(**record["config"]), steps=200, trials=4,
                   seed=cell.task.seed)
    direct = evaluate(model, result, test_steps=50)
    assert np.array_equal(np.asarray(record["scores"]), direct)
    assert record["diagnostics"]["wins"] + record["diagnostics"]["losses"] > 0


def test_backend_choice_errors(monkeypatch):
    with pytest.raises(ConfigError, match="unknown backend"):
        make_backend("slurm")
    with pytest.raises(ConfigError, match="--address is for the ray backend"):
        make_backend("local", address="auto")
    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    with pytest.raises(ConfigError, match=r"decpomdp\[ray\]"):
        make_backend("ray")


def test_shipped_sweep_files_are_valid():
    root = Path(__file__).resolve().parents[2] / "sweeps"
    files = sorted(root.glob("*.toml"))
    assert {f.name for f in files} >= {"example.toml", "step_sizes.toml"}
    for f in files:
        spec = load_sweep(f)
        assert spec.n_cells >= 2 and spec.figure_x is not None
    steps = load_sweep(root / "step_sizes.toml")
    assert set(steps.axes) == {"beta", "alpha_win", "alpha_lose"}
    assert steps.discount == 0.95 and steps.seed != 0 and steps.n_cells == 36
    assert all(c["alpha_lose"] > c["alpha_win"] for c in steps.configs)
    assert set(steps.problems) == {"paper-grid", "dectiger"}
