"""The ctde learner's start from a planner (``CtdeConfig(planner_init=...)``, docs/ctde.md): before
learning, its actors are the planner's policy, run for run; the engines agree from there."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import decpomdp
from decpomdp.errors import ConfigError
from decpomdp.evaluation import evaluate
from decpomdp.learning.ctde import CtdeConfig, MemoryPolicy, learn_ctde
from decpomdp.learning.ctde.arrays import prepare_ctde
from decpomdp.learning.ctde.planner_init import controller_memory, graph_memory
from decpomdp.planning import plan
from decpomdp.planning.policies.acting import ControllerPolicy
from decpomdp.planning.policies.trees import PolicyGraph

#: A margin at which softmax puts all but ~1e-26 of the mass on the planner's action.
SURE = 60.0


@pytest.fixture(scope="module")
def tiger():
    return decpomdp.load("dectiger")


@pytest.mark.parametrize("problem", ["dectiger", "paper-grid"])
def test_the_mbdp_start_is_mbdps_policy(problem):
    """Untrained, the actors with the MBDP memory play MBDP's policy: the same score in each
    of 300 runs on the same draws, and MBDP's exact value within the runs' 99% interval."""
    model = decpomdp.load(problem)
    config = CtdeConfig(planner_init="mbdp", planner_margin=SURE, discount=0.95)
    arr = prepare_ctde(model, config)
    mbdp = plan(model, 50, "mbdp", discount=0.95, seed=0, max_trees=config.planner_size)
    ours = evaluate(model, MemoryPolicy(arr, arr.theta_start), test_steps=50, episodes=300,
                    seed=5, discount=0.95)
    theirs = evaluate(model, mbdp.policy, test_steps=50, episodes=300, seed=5, discount=0.95)
    np.testing.assert_array_equal(ours, theirs)
    scores = ours.ravel()
    assert abs(scores.mean() - mbdp.value) < 2.6 * scores.std(ddof=1) / np.sqrt(scores.size)


def test_graph_memory_follows_the_graph():
    """On a hand-made two-agent graph of horizon 3, every own observation sequence (and
    two steps past the horizon) reaches the memory whose action the graph takes there."""
    graph = PolicyGraph(
        actions=(([1], [0, 2], [2, 1, 0]), ([0], [1], [1, 0])),
        successors=(([[0, 1]], [[2, 0], [1, 1]]), ([[0, 0]], [[1, 0]])),
        n_actions=(3, 2), n_observations=(2, 2), horizon=3)
    n_actions, n_obs = np.array([3, 2]), np.array([2, 2])
    transitions, memories, actions = graph_memory(graph, n_actions, n_obs)
    assert memories.tolist() == [6, 4]
    for k in range(2):
        for length in range(5):
            for zs in itertools.product(range(2), repeat=length):
                m = 0
                for z in zs:
                    m = transitions[k, m, 0 * 2 + z]
                assert actions[k, m] == graph.action(k, list(zs[:2]))
    # every own action leads where action 0 does
    for k in range(2):
        blocks = transitions[k, :, : n_actions[k] * 2].reshape(-1, n_actions[k], 2)
        assert (blocks == blocks[:, :1, :]).all()


def test_controller_memory_is_the_deterministic_controller(tiger):
    """The controllers made deterministic (argmax of each node's action, next node and the
    start) and renumbered: the ctde actors at a sure margin play the same runs as the
    one-hot controllers do."""
    result = plan(tiger, 50, "controllers", discount=0.95, seed=0, n_nodes=3)  # as init does
    p = result.policy
    n_actions, n_obs = np.array([3, 3]), np.array([2, 2])
    transitions, memories, actions = controller_memory(p.psi, p.eta, p.iota, n_actions, n_obs)
    onehot = ControllerPolicy(
        [np.eye(psi.shape[1])[psi.argmax(axis=1)] for psi in p.psi],
        [np.eye(eta.shape[2])[eta.argmax(axis=2)] for eta in p.eta],
        [np.eye(len(iota))[iota.argmax()] for iota in p.iota])
    config = CtdeConfig(planner_init="controllers", planner_size=3, planner_margin=SURE,
                        discount=0.95)
    arr = prepare_ctde(tiger, config)
    assert arr.memories.tolist() == memories.tolist() == [3, 3]
    np.testing.assert_array_equal(arr.transitions, transitions)
    ours = evaluate(tiger, MemoryPolicy(arr, arr.theta_start), test_steps=50, episodes=200,
                    seed=2, discount=0.95)
    theirs = evaluate(tiger, onehot, test_steps=50, episodes=200, seed=2, discount=0.95)
    np.testing.assert_array_equal(ours, theirs)


@pytest.mark.parametrize("init", ["mbdp", "controllers"])
def test_engines_agree_from_a_planner(tiger, init):
    config = CtdeConfig(planner_init=init, planner_size=3, discount=0.95, episode=10, alpha=0.3)
    a = learn_ctde(tiger, config, steps=300, trials=3, seed=7, engine="reference")
    b = learn_ctde(tiger, config, steps=300, trials=3, seed=7, engine="compiled")
    np.testing.assert_allclose(a.theta, b.theta, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(a.scores, b.scores)
    start = prepare_ctde(tiger, config).theta_start
    assert np.abs(a.theta - start).max() > 0.01  # learning moved the planner's actors
    assert (a.theta.max(axis=-1) >= 0).all()


@pytest.mark.parametrize("kwargs, match", [
    ({"planner_init": "mbdp", "memory": "belief"}, "cannot be used with it"),
    ({"planner_init": "tree"}, "planner_init must be one of"),
    ({"planner_init": "mbdp", "planner_size": 0}, "planner_size must be an integer >= 1"),
    ({"planner_init": "mbdp", "planner_margin": -1.0}, "planner_margin must be a finite number"),
])
def test_init_config_errors(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        CtdeConfig(**kwargs)


def test_the_planners_refusals_are_the_suites(tiger):
    """A start the planner cannot make is refused with the planner's reason, before it runs:
    the controllers at discount 1, MBDP where a backup has more than 20,000 choices."""
    with pytest.raises(ConfigError, match=r"controllers.*gamma < 1"):
        prepare_ctde(tiger, CtdeConfig(planner_init="controllers", discount=1.0))
    with pytest.raises(ConfigError, match=r"'Mars'.*390,625 combinations"):
        prepare_ctde(decpomdp.load("Mars"), CtdeConfig(planner_init="mbdp", discount=0.95))


def test_the_page_states_the_budget():
    from pathlib import Path

    from decpomdp.learning.ctde.planner_init import MBDP_MAX_COMBINATIONS, MBDP_WORK_LIMIT

    page = " ".join((Path(__file__).resolve().parents[3] / "docs" / "ctde.md").read_text()
                    .split())
    assert MBDP_WORK_LIMIT == 5 * 10**6 and MBDP_MAX_COMBINATIONS == 20_000
    defaults = CtdeConfig()
    assert f"(`--planner-size`, default {defaults.planner_size})" in page
    assert f"(`--planner-margin`, default {defaults.planner_margin:g})" in page
    assert ("at most 5 × 10^6 belief backups (the suite's MBDP budget; greedy completion past "
            "it; refused, as in the suite, where a backup would choose among more than 20,000 "
            "subtrees)") in page
