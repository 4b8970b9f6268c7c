"""Finite-state controllers: exact gradient, value vs simulation, bounds and landmarks."""

from __future__ import annotations

import numpy as np
import pytest

import decpomdp
from decpomdp.planning import monte_carlo_controllers, optimize_controllers, solve_mmdp_finite
from decpomdp.planning.controllers import _evaluate, _softmax

ALWAYS_LISTEN_50 = -2 * (1 - 0.95**50) / 0.05  # SPEC 7: -36.92


@pytest.fixture(scope="module")
def tiger95():
    return decpomdp.load("dectiger", discount=0.95).flatten()


@pytest.fixture(scope="module")
def tiger_controllers(tiger95):
    return optimize_controllers(tiger95, 5, discount=0.95, restarts=9, seed=0)


def test_gradient_matches_finite_differences(tiger95):
    rng = np.random.default_rng(0)
    N = 3
    psi = tuple(_softmax(rng.normal(size=(N, 3))) for _ in range(2))
    eta = tuple(_softmax(rng.normal(size=(N, 2, N))) for _ in range(2))
    iota = tuple(_softmax(rng.normal(size=N)) for _ in range(2))
    J, grads = _evaluate(tiger95, psi, eta, iota, 0.95, True)
    eps = 1e-6
    bumped = (psi[0], psi[1].copy())
    bumped[1][2, 1] += eps
    assert (_evaluate(tiger95, bumped, eta, iota, 0.95, False)[0] - J) / eps == pytest.approx(
        grads[0][1][2, 1], rel=1e-4
    )
    bumped = (eta[0].copy(), eta[1])
    bumped[0][1, 0, 2] += eps
    assert (_evaluate(tiger95, psi, bumped, iota, 0.95, False)[0] - J) / eps == pytest.approx(
        grads[1][0][1, 0, 2], rel=1e-4
    )
    bumped = (iota[0].copy(), iota[1])
    bumped[0][1] += eps
    assert (_evaluate(tiger95, psi, eta, bumped, 0.95, False)[0] - J) / eps == pytest.approx(
        grads[2][0][1], rel=1e-4
    )


def test_dectiger_controllers_beat_always_listen(tiger_controllers):
    assert tiger_controllers.score(50) > ALWAYS_LISTEN_50 + 1.0
    assert tiger_controllers.value > -40.0  # always listen, infinite horizon


def test_value_and_score_agree_with_simulation(tiger95, tiger_controllers):
    r = tiger_controllers
    mc50 = monte_carlo_controllers(tiger95, r, horizon=50, n_episodes=20_000, rng=1)
    assert abs(mc50.mean - r.score(50)) <= 3.3 * mc50.std_error
    # 400 steps: 0.95^400 * 100 / 0.05 < 3e-6, so this is the infinite-horizon value
    mc = monte_carlo_controllers(tiger95, r, horizon=400, n_episodes=5_000, rng=2)
    assert abs(mc.mean - r.value) <= 3.3 * mc.std_error


def test_controller_arrays_are_distributions(tiger_controllers):
    r = tiger_controllers
    for k in range(2):
        np.testing.assert_allclose(r.psi[k].sum(axis=1), 1.0)
        np.testing.assert_allclose(r.eta[k].sum(axis=2), 1.0)
        np.testing.assert_allclose(r.iota[k].sum(), 1.0)
    assert r.n_nodes == 5 and r.restarts == 9 and r.seconds > 0
    assert r.to_dict()["n_nodes"] == 5


def test_grid_score_is_below_the_mmdp_bound():
    grid = decpomdp.load("paper-grid").flatten()
    r = optimize_controllers(grid, 2, discount=0.95, restarts=2, iterations=40, seed=0)
    bound = solve_mmdp_finite(grid, 50, 0.95).value
    assert bound == pytest.approx(37.45, abs=0.01)
    assert r.score(50) < bound
    mc = monte_carlo_controllers(grid, r, horizon=50, n_episodes=4_000, rng=3)
    assert abs(mc.mean - r.score(50)) <= 3.3 * mc.std_error


def test_controllers_are_reproducible_from_the_seed(tiger95):
    a = optimize_controllers(tiger95, 2, discount=0.95, restarts=3, iterations=20, seed=4)
    b = optimize_controllers(tiger95, 2, discount=0.95, restarts=3, iterations=20, seed=4)
    assert a.restart_values == b.restart_values


def test_controllers_need_a_discount_below_one():
    with pytest.raises(ValueError, match="discount"):
        optimize_controllers(decpomdp.load("dectiger"), 2)  # the file's discount is 1


def test_cli_controllers(capsys):
    import json

    from decpomdp.cli import main

    argv = ["plan", "dectiger", "--controller-size", "2", "--discount", "0.95", "--restarts", "2",
            "--iterations", "10", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("value", "score50", "n_nodes", "discount", "seconds"):
        assert key in out
    assert out["n_nodes"] == 2 and out["discount"] == 0.95


def _counting_controller(margin: int):
    """SPEC 7's counting controller: count hear-left minus hear-right, open the far door at
    +-margin and restart the count; node 0 is the count 0."""
    order = [0] + [p for p in range(-margin, margin + 1) if p != 0]
    idx = {p: i for i, p in enumerate(order)}
    N = len(order)
    act = np.zeros(N, int)
    nxt = np.zeros((N, 2), int)
    for p, i in idx.items():
        if abs(p) == margin:
            act[i] = 2 if p > 0 else 1  # count +margin: tiger heard left, open right
            nxt[i] = idx[0]
        else:
            nxt[i] = (idx[p + 1], idx[p - 1])
    one_hot = np.eye(max(3, N))
    psi = (one_hot[act][:, :3],) * 2
    eta = (np.eye(N)[nxt],) * 2
    iota = (np.eye(N)[0],) * 2
    return psi, eta, iota


def test_counting_controllers_landmark(tiger95):
    """SPEC 7: margin-3 counting controllers score about 11.1 (exactly 10.874 here)."""
    from decpomdp.planning.controllers import ControllerResult

    psi, eta, iota = _counting_controller(3)
    value = _evaluate(tiger95, psi, eta, iota, 0.95, False)[0]
    r = ControllerResult(value, 7, psi, eta, iota, 0.95, 0, [], 0.0, _model=tiger95)
    assert r.score(50) == pytest.approx(10.874, abs=1e-3)
    assert r.score(50) > ALWAYS_LISTEN_50
    mc = monte_carlo_controllers(tiger95, r, horizon=50, n_episodes=20_000, rng=5)
    assert abs(mc.mean - r.score(50)) <= 3.3 * mc.std_error
