"""The factored learner (SPEC 9): beliefs against brute-force Bayes, features against finite
differences, neighbour sets, the initialisation, the protocol and bad input."""

import functools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from decpomdp.errors import ConfigError
from decpomdp.learning import factored as F
from decpomdp.learning.factored import reference as R
from decpomdp.problems import load, robot_grid


@functools.lru_cache(maxsize=1)
def three():
    model = robot_grid(3)
    return model, model.flatten(), F.prepare_factored(model, F.FactoredConfig())


def random_marginal(rng, support):
    b = np.zeros(9)
    cells = rng.choice(9, size=support, replace=False)
    b[cells] = rng.random(support) + 0.05
    return b / b.sum()


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(0, 2), own=st.integers(0, 3),
       supports=st.tuples(st.integers(1, 9), st.integers(1, 9), st.integers(1, 9)))
def test_belief_update_is_brute_force_bayes_on_three_robots(seed, k, own, supports):
    """Predict each marginal, form the product over all 729 joint states, condition on
    agent k's marginal of the flat observation model, project: the closed form gives it."""
    model, flat, fa = three()
    rng = np.random.default_rng(seed)
    robots = [random_marginal(rng, s) for s in supports]  # b^0, b^1, b^2 as agent k sees them
    marg = np.zeros((fa.slots + 1, 9))
    marg[0] = robots[k]
    for m in range(fa.n_cand[k]):
        marg[1 + m] = robots[fa.cand[k, m]]
    pred = F.predict(fa, k, marg, own)
    per_robot = [None] * 3
    per_robot[k] = pred[0]
    for m in range(fa.n_cand[k]):
        per_robot[fa.cand[k, m]] = pred[1 + m]
    joint = np.einsum("a,b,c->abc", *per_robot).ravel()  # robot 0 slowest, as joint states
    O = flat.O[0].reshape(729, 3, 3, 3)  # observations do not depend on the action
    for z in range(3):
        O_k = O.sum(axis=tuple(1 + j for j in range(3) if j != k))[:, z]
        post = joint * O_k
        new, impossible = F.observe(fa, k, pred, z)
        if post.sum() <= 1e-300:
            assert impossible
            continue
        assert not impossible
        post = (post / post.sum()).reshape(9, 9, 9)
        brute = [post.sum(axis=(1, 2)), post.sum(axis=(0, 2)), post.sum(axis=(0, 1))]
        np.testing.assert_allclose(new[0], brute[k], atol=1e-12)
        for m in range(fa.n_cand[k]):
            np.testing.assert_allclose(new[1 + m], brute[fa.cand[k, m]], atol=1e-12)


def test_prediction_uses_the_others_single_agent_greedy_action():
    model, _, fa = three()
    marg = R.start_marginals(fa, 0)
    pred = F.predict(fa, 0, marg, 2)  # robot 0 moves E from its start
    np.testing.assert_allclose(pred[0], marg[0] @ model.local_T[0][2])
    j = fa.cand[0, 0]
    greedy = int(np.argmax(marg[1] @ fa.Q[j]))
    np.testing.assert_allclose(pred[1], marg[1] @ model.local_T[j][greedy])
    uniform = F.prepare_factored(model, F.FactoredConfig(action_estimate="uniform"))
    np.testing.assert_allclose(F.predict(uniform, 0, marg, 2)[1],
                               marg[1] @ model.local_T[j].mean(axis=0), atol=1e-15)


def log_pi(fa, marg, loc, pair, mask, c):
    u = F.scores(fa, marg, loc, pair, mask)
    return float(u[c] - u.max() - np.log(np.exp(u - u.max()).sum()))


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), c=st.integers(0, 3))
def test_compatible_features_match_finite_differences(seed, c):
    _, _, fa = three()
    rng = np.random.default_rng(seed)
    marg = np.stack([random_marginal(rng, rng.integers(1, 10)) for _ in range(fa.slots + 1)])
    loc = rng.normal(size=(9, 4))
    pair = rng.normal(size=(fa.slots, 9, 9, 4))
    mask = np.array([True, False][: fa.slots])
    pi = R.softmax(F.scores(fa, marg, loc, pair, mask))
    d = -pi
    d[c] += 1.0
    phi_loc = np.outer(marg[0], d)
    phi_pair = np.zeros_like(pair)
    phi_pair[0] = marg[0][:, None, None] * marg[1][None, :, None] * d[None, None, :]
    eps = 1e-6
    for _ in range(12):
        x, a = rng.integers(9), rng.integers(4)
        e = np.zeros_like(loc)
        e[x, a] = eps
        fd = (log_pi(fa, marg, loc + e, pair, mask, c)
              - log_pi(fa, marg, loc - e, pair, mask, c)) / (2 * eps)
        assert fd == pytest.approx(phi_loc[x, a], abs=1e-7)
        m, v = rng.integers(fa.slots), rng.integers(9)
        e = np.zeros_like(pair)
        e[m, x, v, a] = eps
        fd = (log_pi(fa, marg, loc, pair + e, mask, c)
              - log_pi(fa, marg, loc, pair - e, mask, c)) / (2 * eps)
        assert fd == pytest.approx(phi_pair[m, x, v, a], abs=1e-7)  # 0 outside N_k
    # the engine's shortcut phi . w = omega(c) - pi . omega, and Σ_c pi_c phi_c = 0
    w_loc, w_pair = rng.normal(size=loc.shape), rng.normal(size=pair.shape)
    omega = F.scores(fa, marg, w_loc, w_pair, mask)
    assert np.sum(phi_loc * w_loc) + np.sum(phi_pair * w_pair) == pytest.approx(
        omega[c] - pi @ omega, abs=1e-12)
    mean = sum(pi[b] * (omega[b] - pi @ omega) for b in range(4))
    assert mean == pytest.approx(0.0, abs=1e-12)


def test_neighbour_sets_come_from_overlapping_reach():
    model = robot_grid(6)
    fa = F.prepare_factored(model, F.FactoredConfig())
    assert fa.slots == 5 and list(fa.n_cand) == [len(nb) for nb in model.neighbours]
    k = 2  # tile 1 (columns 2-4); candidates: robot 3 (partner), robots 0, 1, 4, 5
    marg = R.start_marginals(fa, k)  # robot 2 at (0,2); robot 1 at (2,2) its start
    mask = F.neighbour_mask(fa, k, marg)
    slots = {int(fa.cand[k, m]): bool(mask[m]) for m in range(fa.n_cand[k])}
    # robot 2 at (0,2) reaches (0,2), (1,2), (0,3); robot 1 at (2,2) reaches (1,2): a meeting
    # is possible; robot 0 at (0,0), its partner 3 at (2,4), robot 4 at (0,4) (reaching
    # (0,4), (1,4), (0,5): W is its tile's border) and robot 5 at (2,6) cannot meet it next
    assert slots == {0: False, 1: True, 3: False, 4: False, 5: False}
    marg[0] = np.eye(9)[4]  # robot 2 in its tile's centre (1,3): reaches column 2 and 4
    for m in range(fa.n_cand[k]):
        marg[1 + m] = np.eye(9)[4]  # every candidate in its own centre
    slots = {int(fa.cand[k, m]): bool(F.neighbour_mask(fa, k, marg)[m])
             for m in range(fa.n_cand[k])}
    assert slots == {0: True, 1: True, 3: True, 4: True, 5: True}
    off = F.prepare_factored(model, F.FactoredConfig(interactions=False))
    assert not F.neighbour_mask(off, k, marg).any()


def test_slots_do_not_grow_with_n():
    for n in (6, 16, 32):
        fa = F.prepare_factored(robot_grid(n), F.FactoredConfig())
        assert fa.slots == 5 and fa.theta_pair0.shape[1:] == (5, 9, 9, 4)


def test_initialisation_from_single_agent_models():
    model, _, fa = three()
    np.testing.assert_array_equal(fa.theta_loc0[1], model.single_agent_Q(1, 0.95))
    half = F.prepare_factored(model, F.FactoredConfig(tau=2.0))
    np.testing.assert_allclose(half.theta_loc0, fa.theta_loc0 / 2)
    np.testing.assert_allclose(half.theta_pair0, fa.theta_pair0 / 2)
    # theta_kj = E[r_kj] by brute force for one entry
    k, m, x, v, c = 0, 0, 1, 3, 1
    j = fa.cand[k, m]
    greedy = int(np.argmax(fa.Q[j][v]))
    expect = sum(model.local_T[k][c, x, y] * model.local_T[j][greedy, v, yy] * -10.0
                 for y in range(9) for yy in range(9) if model.cells[k, y] == model.cells[j, yy])
    assert fa.theta_pair0[k, m, x, v, c] == pytest.approx(expect, abs=1e-12)
    assert fa.theta_pair0.min() < 0 and fa.theta_pair0.max() == 0.0
    for cfg in (F.FactoredConfig(pair_init="zero"), F.FactoredConfig(interactions=False)):
        assert not F.prepare_factored(model, cfg).theta_pair0.any()
    zero = F.prepare_factored(model, F.FactoredConfig(init="zero"))
    assert not zero.theta_loc0.any() and not zero.theta_pair0.any()


def test_reference_engine_protocol_and_upper_bound():
    model = robot_grid(3)
    untrained = F.learn_factored(model, steps=0, trials=4, seed=3, engine="reference")
    again = F.learn_factored(model, steps=0, trials=4, seed=3, engine="reference")
    np.testing.assert_array_equal(untrained.scores, again.scores)
    assert untrained.scores.shape == (4,) and untrained.test_steps == 50
    assert untrained.scores.max() <= F.upper_bound(model) + 1e-9
    trained = F.learn_factored(model, steps=40, trials=2, seed=3, engine="reference",
                               record_rewards=True)
    assert trained.rewards.shape == (2, 40)
    assert (trained.wins + trained.losses == 40).all()
    # an untouched pairwise slot keeps its initial values
    assert np.isfinite(trained.theta_pair).all()
    # the test run's score is its discounted reward sum (one step by hand)
    fa = F.prepare_factored(model, F.FactoredConfig())
    U = np.random.default_rng(0).random(3 + 2 * 3)
    score = R.test_run(fa, fa.theta_loc0, fa.theta_pair0, U)
    x = np.array([R.sample(fa.b0[k], U[k]) for k in range(3)])
    acts = [R.sample(R.softmax(F.scores(fa, R.start_marginals(fa, k), fa.theta_loc0[k],
                                         fa.theta_pair0[k],
                                         F.neighbour_mask(fa, k, R.start_marginals(fa, k)))),
                      U[3 + k]) for k in range(3)]
    _, _, r = model.step(x, np.array(acts), U[6:])
    assert score == pytest.approx(r, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_environment_is_the_model_step_and_shares_sum_to_the_reward(data):
    model = robot_grid(6)
    fa = F.prepare_factored(model, F.FactoredConfig())
    x = np.array(data.draw(st.lists(st.integers(0, 8), min_size=6, max_size=6)))
    a = np.array(data.draw(st.lists(st.integers(0, 3), min_size=6, max_size=6)))
    u = np.array(data.draw(st.lists(st.floats(0, 0.999999), min_size=6, max_size=6)))
    y, z, r, shares = R.environment(fa, x, a, u)
    y2, z2, r2 = model.step(x, a, u)
    np.testing.assert_array_equal(y, y2)
    np.testing.assert_array_equal(z, z2)
    assert r == pytest.approx(r2, abs=1e-12) and shares.sum() == pytest.approx(r, abs=1e-12)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"beta": 0}, "beta"),
        ({"alpha_win": 0.01, "alpha_lose": 0.001}, "alpha_lose"),
        ({"init": "pessimistic"}, "init"),
        ({"action_estimate": "paper-literal"}, "action_estimate"),
        ({"interactions": "yes"}, "interactions"),
        ({"discount": 1.0}, "discount"),
        ({"reward_signal": "local"}, "reward_signal"),
    ],
)
def test_bad_config_is_named(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        F.FactoredConfig(**kwargs)


def test_bad_arguments_and_models():
    with pytest.raises(ConfigError, match="robot-grid"):
        F.learn_factored(load("paper-grid"), steps=1)
    with pytest.raises(ConfigError, match="trials"):
        F.learn_factored(robot_grid(2), steps=1, trials=0)
    with pytest.raises(ConfigError, match="engine"):
        F.learn_factored(robot_grid(2), steps=1, engine="fast")


def test_cli_learner_factored(capsys):
    import json

    from decpomdp.cli import main

    argv = ["learn", "robot-grid:agents=4", "--learner", "factored", "--steps", "30",
            "--trials", "2", "--seed", "7", "--no-interactions", "--json", "--quiet"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["learner"] == "factored" and out["problem"] == "robot-grid:agents=4"
    assert out["config"]["interactions"] is False and len(out["returns"]) == 2
    direct = F.learn_factored(robot_grid(4), F.FactoredConfig(interactions=False), steps=30,
                              trials=2, seed=7)
    assert out["returns"] == direct.scores.tolist()
    for bad in (["--actor", "vanilla"], ["--greedy"], ["--action-estimate", "paper-literal"]):
        assert main(["learn", "robot-grid", "--learner", "factored", "--steps", "1",
                     "--quiet", *bad]) == 2
    assert main(["learn", "paper-grid", "--learner", "factored", "--quiet"]) == 2
    assert main(["learn", "paper-grid", "--pair-init", "zero", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "joint learner only" in err and "robot-grid" in err and "factored only" in err


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(0, 5), own=st.integers(0, 3),
       z=st.integers(0, 2))
def test_tracked_marginals_stay_distributions(seed, k, own, z):
    fa = F.prepare_factored(robot_grid(6), F.FactoredConfig())
    rng = np.random.default_rng(seed)
    marg = np.zeros((fa.slots + 1, 9))
    for s in range(fa.n_cand[k] + 1):
        marg[s] = random_marginal(rng, rng.integers(1, 10))
    new, impossible = F.observe(fa, k, F.predict(fa, k, marg, own), z)
    used = new[: fa.n_cand[k] + 1]
    assert (used >= 0).all()
    np.testing.assert_allclose(used.sum(axis=1), 1.0, atol=1e-12)
    if z == 1 and not impossible:  # Goal: robot k is on its goal for sure
        assert new[0, fa.goals[k]] == pytest.approx(1.0)
