"""FB-HSVI (:mod:`decpomdp.planning.occupancy.search`) against brute force, GMAA*-ICE and the golden
optima; its bounds at every trial; its budgets; its pieces (occupancy states, the two-stage
game) against independent references."""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import decpomdp
from decpomdp.budget import Budget
from decpomdp.errors import ConfigError
from decpomdp.evaluation import evaluate
from decpomdp.planning import (
    JointPolicy,
    PolicyGraph,
    brute_force,
    evaluate_policy,
    fbhsvi,
    finite_horizon_mmdp,
    gmaa_ice,
    plan,
    pomdp_bound,
)
from decpomdp.planning.bayes.game import BGEnumerator
from decpomdp.planning.bayes.stages import initial_state, joint_actions
from decpomdp.planning.occupancy import _search as occupancy_module
from decpomdp.planning.occupancy._bound import (
    Payoffs,
    choose_payoffs,
    choose_recursion,
    successors,
)
from decpomdp.planning.occupancy._kernels import best_policy
from decpomdp.planning.occupancy._states import canonical_order, state_key, successor
from decpomdp.planning.occupancy._terminal import TwoStageGame
from decpomdp.planning.policies.evaluate import joint_action_table

GOLDEN = Path(__file__).parents[1] / "golden_values.csv"

#: (problem, horizon) cases checked against GMAA*-ICE; brute force where it is cheap.
TINY = [("dectiger", h) for h in (1, 2, 3, 4)] + [
    ("broadcastChannel", h) for h in (2, 3, 4)] + [("recycling", h) for h in (2, 3, 4)] + [
    ("GridSmall", h) for h in (2, 3)]
BRUTE = {("dectiger", 1), ("dectiger", 2), ("dectiger", 3), ("broadcastChannel", 2),
         ("broadcastChannel", 3), ("recycling", 2), ("recycling", 3), ("GridSmall", 2)}


def _golden_rows() -> list[dict[str, str]]:
    with GOLDEN.open() as handle:
        return list(csv.DictReader(line for line in handle if not line.startswith("#")))


@pytest.fixture(scope="module")
def tiger():
    return decpomdp.load("dectiger")


@pytest.mark.parametrize("problem,horizon", TINY)
def test_equals_gmaa_ice_and_brute_force(problem, horizon):
    model = decpomdp.load(problem)
    result = fbhsvi(model, horizon, discount=1.0)
    assert result.optimal and result.budget is None
    assert result.upper == pytest.approx(result.value, abs=1e-9)
    assert result.value == pytest.approx(gmaa_ice(model, horizon, discount=1.0).value, abs=1e-7)
    if (problem, horizon) in BRUTE:
        oracle = brute_force(model, horizon, discount=1.0)
        assert oracle.optimal
        assert result.value == pytest.approx(oracle.value, abs=1e-7)
    # the value is the policy's exact value
    assert evaluate_policy(model, result.policy, 1.0) == pytest.approx(result.value, abs=1e-9)


@pytest.mark.parametrize(
    "row", _golden_rows(), ids=lambda r: f"{r['problem']}-{r['discount'][:4]}-{r['horizon']}"
)
def test_golden_optima(row):
    model = decpomdp.load(row["problem"])
    result = fbhsvi(model, int(row["horizon"]), discount=float(row["discount"]))
    assert result.optimal
    assert result.value == pytest.approx(float(row["value"]), abs=1e-6)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 100_000),
    n_states=st.integers(1, 3),
    n_actions=st.tuples(st.integers(1, 3), st.integers(1, 2)),
    n_obs=st.tuples(st.integers(1, 2), st.integers(1, 2)),
    horizon=st.integers(1, 3),
    discount=st.sampled_from([1.0, 0.9, 0.0]),
    heuristic=st.sampled_from(["auto", "qpomdp", "qmdp", "bound"]),
)
def test_equals_brute_force_on_random_models(
    random_model, seed, n_states, n_actions, n_obs, horizon, discount, heuristic
):
    model = random_model(np.random.default_rng(seed), n_states, n_actions, n_obs)
    oracle = brute_force(model, horizon, discount=discount, work_limit=3000)
    if not oracle.optimal:
        return  # too many policies for the oracle
    result = fbhsvi(model, horizon, discount=discount, heuristic=heuristic)
    assert result.optimal
    assert result.value == pytest.approx(oracle.value, abs=1e-8)


@pytest.mark.parametrize("seed", range(4))
def test_three_agents_equal_brute_force(random_model, seed):
    """Three agents: no Q_BG, no two-stage game (decision rules enumerated to the end)."""
    model = random_model(np.random.default_rng(seed), 2, (2, 2, 2), (2, 1, 2))
    oracle = brute_force(model, 2, discount=0.9)
    result = fbhsvi(model, 2, discount=0.9)
    assert result.optimal and result.settings["heuristic"] == "qpomdp"
    assert result.value == pytest.approx(oracle.value, abs=1e-9)


@pytest.mark.parametrize("problem,horizon,expected",
                         [("dectiger", 3, 0), ("dectiger", 5, 4), ("dectiger", 8, 7),
                          ("dectiger", 10, 7), ("Mars", 5, 3), ("boxPushingUAI07", 4, 3),
                          ("GridSmall", 8, 7)])
def test_auto_recursion_is_h_minus_1_capped_by_the_nested_histories(problem, horizon, expected):
    """``recursion="auto"``: ``K = H - 1`` while ``|Z_i|^(K - 1) <= 64`` (Dec-Tiger and
    GridSmall |Z_i| = 2: 7; Mars 8 and boxPushing 5: 3), 0 below 3 and with ``"bound"``."""
    model = decpomdp.load(problem)
    assert choose_recursion(model, horizon, "qbg") == expected
    assert choose_recursion(model, horizon, "bound") == 0


def test_the_default_runs_the_auto_recursion_and_proves_dectiger_7(tiger):
    result = fbhsvi(tiger, 7, discount=1.0)
    assert result.settings["recursion"] == 6 and result.stats["nested_searches"] > 0
    assert result.optimal and result.value == pytest.approx(9.993568, abs=1e-6)


def test_the_default_planner_proves_firefighting_h4_at_the_published_optimum():
    """``plan(model, H)`` with no method and no options (the default planner, FB-HSVI, and
    its defaults) proves fireFighting_2_3_3's published h4 optimum (MADP's -6.578834): a
    case of the field's list besides Dec-Tiger, Mars and BoxPushing."""
    from decpomdp.problems.optima import known_optimum

    published = known_optimum("fireFighting_2_3_3", 1.0, 4)
    assert published is not None and "madp" in published.source
    result = plan(decpomdp.load("fireFighting_2_3_3"), 4, discount=1.0)
    assert result.method == "fbhsvi" and result.optimal and result.budget is None
    assert result.value == pytest.approx(published.value, rel=1e-9)


@pytest.mark.parametrize("problem,horizon,recursion",
                         [("dectiger", 5, 4), ("dectiger", 6, 5), ("recycling", 5, 4),
                          ("broadcastChannel", 5, 4), ("GridSmall", 4, 3)])
def test_the_recursive_payoffs_prove_the_same_optimum(problem, horizon, recursion):
    model = decpomdp.load(problem)
    plain = fbhsvi(model, horizon, discount=1.0, recursion=0)
    result = fbhsvi(model, horizon, discount=1.0, recursion=recursion)
    assert result.optimal and result.settings["recursion"] == recursion
    assert result.value == pytest.approx(plain.value, abs=1e-9)
    # k = 3 is the two-stage game (no nested search) unless the joint trees are too many
    # for it (GridSmall: 125 two-step trees per agent)
    assert (result.stats["nested_searches"] > 0) == (recursion >= 4 or problem == "GridSmall")
    _check_trace(result)
    assert evaluate_policy(model, result.policy, 1.0) == pytest.approx(result.value, abs=1e-9)


def _recursive_q(model, b, k):
    """``Q^dec_k(b, .)`` from the payoffs of a search with ``recursion = k``."""
    flat = dataclasses.replace(model.flatten(), b0=np.asarray(b, dtype=float), validate=False)
    search = occupancy_module._Search(flat, k + 1, 1.0, "qbg" if flat.n_agents == 2 else "qpomdp",
                                      0.0, Budget(), recursion=k)
    search.payoffs = Payoffs(flat, k + 1, 1.0, search.kind, Budget(), search.two, depth=k,
                             nested=search._nested)
    return flat, search.payoffs, search.payoffs._recursive(flat.b0, k)


@pytest.mark.parametrize("k", [4, 5])
@pytest.mark.parametrize("b", [(0.5, 0.5), (0.85, 0.15), (0.03, 0.97)])
def test_recursive_payoffs_at_a_public_belief_are_its_decentralized_optimum(tiger, k, b):
    """At a belief every agent knows (b0 of a model started there), ``max_a Q^dec_k(b, a)``
    is the decentralized optimum of ``k`` steps (GMAA*-ICE), and each ``Q^dec_k(b, a)`` lies
    at most at Q_BG's (which shares the joint observations one step late)."""
    flat, payoffs, q = _recursive_q(tiger, b, k)
    assert q.max() == pytest.approx(gmaa_ice(flat, k, discount=1.0).value, abs=1e-9)
    qbg = payoffs.heuristic(flat.b0[None, :], k)[0]
    assert np.all(q <= qbg + 1e-9) and np.any(q < qbg - 1e-3)


@settings(max_examples=20, deadline=None)
@given(
    seed=st.integers(0, 100_000),
    n_states=st.integers(1, 3),
    n_actions=st.tuples(st.integers(1, 3), st.integers(1, 2)),
    n_obs=st.tuples(st.integers(1, 2), st.integers(1, 2)),
    horizon=st.integers(4, 5),
    discount=st.sampled_from([1.0, 0.9]),
)
def test_recursion_equals_gmaa_ice_on_random_models(
    random_model, seed, n_states, n_actions, n_obs, horizon, discount
):
    model = random_model(np.random.default_rng(seed), n_states, n_actions, n_obs)
    oracle = gmaa_ice(model, horizon, discount=discount, work_limit=20000)
    if not oracle.optimal:
        return
    result = fbhsvi(model, horizon, discount=discount, recursion=horizon - 1)
    assert result.optimal
    assert result.value == pytest.approx(oracle.value, abs=1e-8)


def test_recursion_with_three_agents_equals_gmaa_ice(random_model):
    """Three agents: no two-stage game, so k = 3 is a nested search too."""
    nested = 0
    for seed in range(4):
        model = random_model(np.random.default_rng(seed), 2, (2, 2, 1), (2, 1, 2))
        oracle = gmaa_ice(model, 4, discount=0.9)
        assert oracle.optimal
        result = fbhsvi(model, 4, discount=0.9, recursion=3)
        assert result.optimal
        assert result.value == pytest.approx(oracle.value, abs=1e-9)
        nested += result.stats["nested_searches"]
    assert nested > 0


def test_a_work_budget_stops_a_nested_search_and_the_bounds_still_hold(tiger):
    optimum = 10.381625
    for work in (5, 40, 90):
        result = fbhsvi(tiger, 6, discount=1.0, recursion=5, work_limit=work)
        assert result.budget == "work" and result.work == work
        assert result.value <= optimum + 1e-9 <= result.upper + 2e-9


@pytest.mark.parametrize("heuristic", ["qbg", "qpomdp", "qmdp", "bound"])
def test_every_heuristic_and_the_enumerated_last_stages(monkeypatch, heuristic):
    """Dec-Tiger h4 with each heuristic, with and without the two-stage game at H - 2."""
    model = decpomdp.load("dectiger")
    with_game = fbhsvi(model, 4, discount=1.0, heuristic=heuristic)
    monkeypatch.setattr(occupancy_module, "_TWO_STAGE_ENTRIES", 0)
    without = fbhsvi(model, 4, discount=1.0, heuristic=heuristic)
    for result in (with_game, without):
        assert result.optimal and result.settings["heuristic"] == heuristic
        assert result.value == pytest.approx(4.80275515625, abs=1e-9)
    assert without.stats["nodes"][3] > 0 and with_game.stats["nodes"][3] == 0


def _check_trace(result):
    trace = np.array(result.stats["trace"], dtype=float)
    # one entry per trial, and one where a budget cut a trial short
    assert 1 <= trace.shape[0] <= result.stats["trials"] + 1
    lower, upper = trace[:, 2], trace[:, 3]
    assert np.all(lower <= upper + 1e-9)
    assert np.all(np.diff(upper) <= 1e-12) and np.all(np.diff(lower) >= -1e-12)
    assert np.all(np.diff(trace[:, 1]) >= 0)  # work only grows


@pytest.mark.parametrize("problem,horizon", [("dectiger", 5), ("GridSmall", 4),
                                             ("recycling", 4)])
def test_lower_at_most_upper_at_every_trial(problem, horizon):
    result = fbhsvi(decpomdp.load(problem), horizon, discount=1.0)
    _check_trace(result)
    assert result.stats["trace"][-1][2] <= result.value + 1e-9


@pytest.mark.parametrize("work", [1, 2, 3, 5, 8, 13, 21])
def test_a_work_budget_brackets_the_optimum(tiger, work):
    """Stopped by work at Dec-Tiger h6: the value is a real policy's, the upper bound holds
    the optimum and lies within the centralized bound and the MMDP value."""
    optimum = 10.381625
    result = fbhsvi(tiger, 6, discount=1.0, work_limit=work)
    assert result.budget == "work" and not result.optimal and result.work == work
    assert result.complete
    assert result.value <= optimum + 1e-9 <= result.upper + 2e-9
    assert evaluate_policy(tiger, result.policy, 1.0) == pytest.approx(result.value, abs=1e-9)
    assert result.upper <= _centralized_upper(tiger, 6) + 1e-9
    assert result.upper <= finite_horizon_mmdp(tiger, 6, discount=1.0).value + 1e-9
    _check_trace(result)


def _centralized_upper(model, horizon, discount=1.0):
    """The upper end of the centralized POMDP bound as the library reports it (default gap)."""
    return pomdp_bound(model, horizon, discount=discount).upper


@pytest.mark.parametrize("problem,horizon,heuristic",
                         [("dectiger", 5, "qpomdp"), ("GridSmall", 4, "bound"),
                          ("broadcastChannel", 4, "qmdp")])
def test_upper_between_the_optimum_and_the_relaxations(problem, horizon, heuristic):
    model = decpomdp.load(problem)
    optimum = gmaa_ice(model, horizon, discount=1.0).value
    mmdp = finite_horizon_mmdp(model, horizon, discount=1.0).value
    for work in (1, 2, 4, 8):
        result = fbhsvi(model, horizon, discount=1.0, work_limit=work, heuristic=heuristic)
        assert result.value <= optimum + 1e-9 <= result.upper + 2e-9
        assert result.upper <= mmdp + 1e-9
        if heuristic != "qmdp":
            assert result.upper <= _centralized_upper(model, horizon) + 1e-9
        if heuristic == "bound":
            assert result.upper <= result.stats["centralized_upper"] + 1e-12


def test_a_bound_work_limit_loosens_the_upper_bound_but_keeps_it_valid():
    model = decpomdp.load("GridSmall")
    optimum = gmaa_ice(model, 4, discount=1.0).value
    full = fbhsvi(model, 4, discount=1.0, work_limit=1, heuristic="bound")
    assert full.stats["centralized_budget"] is None  # reached its 1e-3 gap
    mmdp = finite_horizon_mmdp(model, 4, discount=1.0).value
    uppers = []
    # 1: the work runs out inside the FIB (no upper sets: the MMDP's values stand in)
    for limit in (1, 2000, 3000):
        cut = fbhsvi(model, 4, discount=1.0, work_limit=1, heuristic="bound",
                     bound_work_limit=limit)
        again = fbhsvi(model, 4, discount=1.0, work_limit=1, heuristic="bound",
                       bound_work_limit=limit)
        assert cut.upper == again.upper and cut.settings["bound_work_limit"] == limit
        assert cut.stats["centralized_budget"] == "work"
        assert cut.stats["centralized_work"] <= limit
        assert full.upper - 1e-12 <= cut.upper <= cut.stats["centralized_upper"] + 1e-12
        assert optimum - 1e-9 <= cut.upper <= mmdp + 1e-9
        uppers.append(cut.upper)
    assert uppers[0] == pytest.approx(mmdp, abs=1e-9)
    # a prefix of the same centralized run: more backups, a tighter upper bound
    assert uppers[0] > uppers[1] > uppers[2] > full.upper


def test_bound_gap_and_work_rerun_the_centralized_bound_exactly():
    """With the bound's own gap and work limit, the heuristic's centralized bound is the
    bound planner's run: the decentralized upper bound is at most its upper end."""
    model = decpomdp.load("GridSmall")
    for work in (2500, 6000):
        bound = plan(model, 4, "bound", discount=1.0, work_limit=work)
        result = fbhsvi(model, 4, discount=1.0, work_limit=1, heuristic="bound",
                        bound_work_limit=work, bound_gap=0.01)
        assert result.stats["centralized_upper"] == bound.upper
        assert result.stats["centralized_work"] == bound.work
        assert result.upper <= bound.upper and result.settings["bound_gap"] == 0.01


def test_the_gap_option_stops_early(tiger):
    loose = fbhsvi(tiger, 6, discount=1.0, gap=0.5)
    exact = fbhsvi(tiger, 6, discount=1.0)
    assert loose.stats["converged"] and loose.budget is None
    assert loose.upper - loose.value <= 0.5 * abs(loose.upper) + 1e-9
    assert loose.work <= exact.work and loose.settings["gap"] == 0.5


def test_a_time_budget_stops_safely(tiger, slow_machine):
    slow_machine(1e6)
    result = fbhsvi(tiger, 6, discount=1.0, time_limit=1.0)
    assert result.budget == "time" and not result.complete and not result.optimal
    assert result.value <= 10.381625 + 1e-9 <= result.upper


def test_time_running_out_before_the_bound_heuristic_is_a_time_stop(tiger, slow_machine):
    # the "bound" heuristic's centralized bound gets the search's time left; when none is
    # left (a loaded machine), the search stops on time instead of refusing the limit
    slow_machine(1e6)
    result = fbhsvi(tiger, 4, discount=1.0, heuristic="bound", time_limit=1.0)
    assert result.budget == "time" and not result.complete and not result.optimal


def test_policy_is_a_policy_that_evaluate_scores(tiger):
    result = fbhsvi(tiger, 4, discount=1.0)
    assert isinstance(result.policy, JointPolicy)
    scores = evaluate(tiger, result.policy, test_steps=4, episodes=4000, discount=1.0, seed=2)
    stderr = scores.std(ddof=1) / math.sqrt(scores.size)
    assert abs(scores.mean() - result.value) <= 4 * stderr


def test_large_tables_come_back_as_a_graph(tiger, monkeypatch):
    monkeypatch.setattr(occupancy_module, "_TABLE_LIMIT", 1)
    result = fbhsvi(tiger, 4, discount=1.0)
    assert isinstance(result.policy, PolicyGraph)
    assert evaluate_policy(tiger, result.policy, 1.0) == pytest.approx(result.value, abs=1e-12)


def test_registered_and_planned_by_name(tiger):
    result = plan(tiger, 3, "fbhsvi", discount=1.0)
    assert result.method == "fbhsvi" and result.work_unit == "BG solutions"
    assert result.value == pytest.approx(5.1908125)


@pytest.mark.parametrize("bad", [{"heuristic": "nope"}, {"gap": -1.0}, {"gap": math.inf},
                                 {"gap": "wide"}, {"horizon": 0}, {"discount": 2.0},
                                 {"work_limit": 0}, {"seed": None}, {"bound_work_limit": 0},
                                 {"bound_work_limit": 2.5}, {"bound_work_limit": True},
                                 {"recursion": 2}, {"recursion": -1}, {"recursion": 4.0},
                                 {"bound_gap": 0.0}, {"bound_gap": math.nan},
                                 {"bound_gap": "wide"}])
def test_bad_arguments_raise_config_error(tiger, bad):
    kwargs = {"discount": 1.0, **bad}
    horizon = kwargs.pop("horizon", 3)
    with pytest.raises(ConfigError):
        fbhsvi(tiger, horizon, **kwargs)


def test_qbg_needs_two_agents(random_model):
    model = random_model(np.random.default_rng(0), 2, (2, 2, 2), (2, 2, 2))
    with pytest.raises(ConfigError, match="two agents"):
        fbhsvi(model, 2, heuristic="qbg")


# -- the pieces ---------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(3))
def test_occupancy_states_score_a_policy_as_the_evaluator_does(tiger, seed):
    """Random decision rules over the types, moved through eq. 3 with clustering: the sum of
    the stage rewards (eq. 4) is the exact value of the same rules as a policy graph.
    (Dec-Tiger's observations all have positive probability: no type is dropped.)"""
    rng = np.random.default_rng(seed)
    ja = joint_action_table(tiger.n_actions)
    P, budget, total, H = initial_state(tiger), Budget(), 0.0, 4
    actions: list[list[np.ndarray]] = [[], []]
    successors: list[list[np.ndarray]] = [[], []]
    for t in range(H):
        beta = tuple(rng.integers(0, tiger.n_actions[k], P.shape[k]) for k in range(2))
        a = joint_actions(ja, beta, P.shape[:-1])
        flat = P.reshape(-1, tiger.n_states)
        total += float((flat @ tiger.R.T)[np.arange(a.size), a].sum())
        for k in range(2):
            actions[k].append(beta[k])
        if t + 1 < H:
            P, succ = successor(tiger, P, a, budget, t)
            assert P.sum() == pytest.approx(1.0) and all((x >= 0).all() for x in succ)
            for k in range(2):
                successors[k].append(succ[k])
    graph = PolicyGraph(tuple(tuple(x) for x in actions), tuple(tuple(x) for x in successors),
                        tiger.n_actions, tiger.n_observations, H)
    assert total == pytest.approx(evaluate_policy(tiger, graph, 1.0), abs=1e-10)


def test_canonical_order_makes_relabelled_states_equal():
    rng = np.random.default_rng(3)
    P = rng.random((3, 4, 2))
    P /= P.sum()
    Q = P[[2, 0, 1]][:, [3, 1, 0, 2]]
    a, _ = canonical_order(P)
    b, _ = canonical_order(Q)
    assert state_key(a) == state_key(b)
    other = P.copy()
    other[0, 0] = other[0, 0][::-1]
    assert state_key(a) != state_key(canonical_order(other)[0])


def test_two_stage_game_equals_two_enumerated_stages(tiger):
    """The two-stage game's best policy from b0 is the horizon-2 optimum, and its payoffs
    equal a direct evaluation of tree pairs."""
    game = TwoStageGame(tiger, 1.0)
    P = initial_state(tiger)
    U = game.payoffs(P)
    bg = BGEnumerator(U, (1, 1), game.trees)
    value, _ = bg.best()
    assert value == pytest.approx(brute_force(tiger, 2, discount=1.0).value)
    # one tree pair by hand: both listen, then agent 1 opens left on its first observation
    rules1, rules2 = game.rules
    b1 = int(np.nonzero((rules1 == [1, 0]).all(axis=1))[0][0])
    b2 = int(np.nonzero((rules2 == [0, 0]).all(axis=1))[0][0])
    listen = 0
    m1, m2 = listen * rules1.shape[0] + b1, listen * rules2.shape[0] + b2
    tables = (np.array([listen, 1, 0]), np.array([listen, 0, 0]))
    policy = JointPolicy(tables, tiger.n_actions, tiger.n_observations, 2)
    assert U[0, m1 * game.trees[1] + m2] == pytest.approx(evaluate_policy(tiger, policy, 1.0))


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 100_000),
    sizes=st.tuples(st.integers(1, 5), st.integers(1, 5), st.integers(1, 5), st.integers(1, 5)),
    with_threshold=st.booleans(),
)
def test_compiled_best_policy_equals_the_enumerator(seed, sizes, with_threshold):
    """The compiled two-agent branch and bound (either agent branched on) finds the score of
    :meth:`BGEnumerator.best`, and its policy scores what it says."""
    rng = np.random.default_rng(seed)
    T1, T2, M1, M2 = sizes
    u = rng.normal(size=(T1 * T2, M1 * M2)) * (rng.random((T1 * T2, M1 * M2)) > 0.3)
    weights = rng.random(T1 * T2)
    threshold = float(rng.normal()) if with_threshold else -np.inf
    reference = BGEnumerator(u, (T1, T2), (M1, M2), type_weights=weights).best(threshold)
    found = best_policy(u, (T1, T2), (M1, M2), weights, threshold)
    assert (reference is None) == (found is None)
    if found is not None:
        assert found[0] == pytest.approx(reference[0], abs=1e-9)
        x = np.concatenate(found[1]).astype(np.int16)
        assert BGEnumerator(u, (T1, T2), (M1, M2)).score(x) == pytest.approx(found[0], abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 100_000),
    sizes=st.tuples(st.integers(1, 6), st.integers(1, 6), st.integers(1, 6), st.integers(1, 6)),
    swap=st.booleans(),
)
def test_compiled_tables_equal_the_numpy_transposes_bit_for_bit(seed, sizes, swap):
    """``_prepare`` and ``_alternate`` read the game (swapped or not) without copying it and
    give exactly what the NumPy transposes and ``_alternating`` give on the copied game
    (payoffs on a coarse grid, so that ties, and their breaking, are common)."""
    from decpomdp.planning.occupancy import _kernels as OK

    rng = np.random.default_rng(seed)
    U = np.round(rng.normal(size=sizes) * 4) / 4
    G = np.ascontiguousarray(U.transpose(1, 0, 3, 2)) if swap else U  # the game branched on
    Mx = G.max(axis=2)
    Ut = np.ascontiguousarray(G.transpose(0, 2, 1, 3) - Mx[:, None])
    got_Ut, got_Mx = OK._prepare(U, swap)
    np.testing.assert_array_equal(got_Mx, Mx)
    np.testing.assert_array_equal(got_Ut, Ut)
    score, x1, x2 = OK._alternating(G)
    y1, y2 = OK._alternate(U, swap, OK._ROUNDS)
    np.testing.assert_array_equal(y1, x1)
    np.testing.assert_array_equal(y2, x2)


@pytest.mark.parametrize("problem,horizon,kind", [("dectiger", 8, "qbg"), ("GridSmall", 5, "qbg"),
                                                  ("GridSmall", 6, "bound")])
def test_auto_memoises_while_the_beliefs_are_few(problem, horizon, kind):
    assert choose_payoffs(decpomdp.load(problem).flatten(), horizon) == kind


@pytest.mark.parametrize("problem", ["dectiger", "Mars", "recycling"])
def test_successors_equal_the_three_operand_einsum(problem):
    m = decpomdp.load(problem).flatten()
    rng = np.random.default_rng(3)
    B = rng.dirichlet(np.ones(m.n_states), size=5)
    expected = np.einsum("bs,asy,ayz->bazy", B, m.T, m.O)
    np.testing.assert_allclose(successors(B, m.T, m.O), expected, rtol=1e-12, atol=1e-15)


def test_a_gridsmall_h7_policy_is_worth_more_than_the_published_optimum():
    """The policy FB-HSVI found for GridSmall h7 (committed), scored by brute force over all
    joint observation histories (no node merging, plain NumPy): 4.473953, above the 4.4657
    masplan.org lists as optimal. So that value is not this model's optimum (docs/planners.md)."""
    import json
    from pathlib import Path

    from decpomdp.models.joint import component_table

    path = Path(__file__).parents[1] / "data" / "gridsmall_h7_fbhsvi.json"
    record = json.loads(path.read_text())
    m = decpomdp.load("GridSmall").flatten()
    H, Z = record["horizon"], m.n_observations
    actions = [np.array(a) for a in record["actions"]]
    offsets = [np.concatenate([[0], np.cumsum([Z[k] ** u for u in range(H)])]) for k in range(2)]
    joint = {tuple(c): j for j, c in enumerate(component_table(m.n_actions))}
    pairs = component_table(m.n_observations)

    def value(t, p, h):  # p: P(s, joint history so far), unnormalised; h: the agents' histories
        a = joint[tuple(int(actions[k][offsets[k][t] + h[k]]) for k in range(2))]
        v = float(p @ m.R[a])
        if t < H - 1:
            after = p @ m.T[a]
            for z, (z1, z2) in enumerate(pairs):
                q = after * m.O[a][:, z]
                if q.any():
                    v += value(t + 1, q, (h[0] * Z[0] + int(z1), h[1] * Z[1] + int(z2)))
        return v

    brute = value(0, m.b0.copy(), (0, 0))
    policy = JointPolicy(tuple(actions), m.n_actions, m.n_observations, H)
    assert brute == pytest.approx(evaluate_policy(m, policy, 1.0), abs=1e-12)
    assert brute == pytest.approx(record["value"], abs=1e-12)
    assert brute > 4.4657 + 0.008  # the published h7 optimum, by far more than its rounding
