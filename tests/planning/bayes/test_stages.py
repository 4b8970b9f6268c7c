"""The stages shared by GMAA*-ICE and FB-HSVI (decpomdp.planning.bayes.stages)."""

from __future__ import annotations

import numpy as np
import pytest

import decpomdp
from decpomdp.budget import Budget, BudgetExceeded
from decpomdp.planning.bayes.stages import (
    initial_state,
    joint_actions,
    next_types,
    rule_stage,
    type_graph,
    type_payoffs,
)
from decpomdp.planning.policies.evaluate import joint_action_table


@pytest.fixture(scope="module")
def tiger():
    return decpomdp.load("dectiger").flatten()


def test_the_next_stage_keeps_the_mass_and_merges_equivalent_histories(tiger):
    ja = joint_action_table(tiger.n_actions)
    P = initial_state(tiger)
    assert P.shape == (1, 1, tiger.n_states) and P.sum() == pytest.approx(1.0)
    listen = (np.array([0]), np.array([0]))  # both agents listen
    a = joint_actions(ja, listen, P.shape[:-1])
    nxt, succ = next_types(tiger, P, a, Budget(), "the stage-1 game")
    # after one listen each agent has two histories, not equivalent (hear left / right)
    assert nxt.shape == (2, 2, tiger.n_states)
    assert nxt.sum() == pytest.approx(1.0)
    assert [s.shape for s in succ] == [(1, 2), (1, 2)]
    assert sorted(succ[0][0]) == [0, 1] and sorted(succ[1][0]) == [0, 1]
    # a second listen: the histories left-right and right-left merge (equal counts)
    a = joint_actions(ja, (np.zeros(2, np.int64), np.zeros(2, np.int64)), nxt.shape[:-1])
    two, succ2 = next_types(tiger, nxt, a, Budget(), "the stage-2 game")
    assert two.shape == (3, 3, tiger.n_states)
    assert two.sum() == pytest.approx(1.0)
    assert len(set(succ2[0].ravel())) == 3  # four extended histories, three types


def test_the_next_stage_reserves_its_memory_first_and_names_it(tiger):
    ja = joint_action_table(tiger.n_actions)
    P = initial_state(tiger)
    a = joint_actions(ja, (np.array([0]), np.array([0])), P.shape[:-1])
    with pytest.raises(BudgetExceeded) as info:
        next_types(tiger, P, a, Budget(memory_limit=1), "the stage-1 game")
    assert info.value.budget == "memory" and "the stage-1 game (1 joint types)" in str(info.value)


def test_payoffs_weight_each_live_type_by_its_probability_and_skip_the_others():
    flat = np.array([[0.2, 0.2], [0.0, 0.0], [0.6, 0.0]])  # P(s, theta), type 1 impossible
    seen = []

    def q(beliefs):
        seen.append(beliefs.copy())
        return np.column_stack([beliefs[:, 0], 10.0 * beliefs[:, 1]])

    u = type_payoffs(flat, q, 2)
    np.testing.assert_array_equal(seen[0], [[0.5, 0.5], [1.0, 0.0]])  # b_theta, live only
    np.testing.assert_allclose(u, [[0.2, 2.0], [0.0, 0.0], [0.6, 0.0]])
    assert u.shape == (3, 2)


def test_a_rule_stage_sends_impossible_histories_to_an_extra_node_acting_zero():
    actions: list[np.ndarray] = []
    successors: list[np.ndarray] = []
    zero = rule_stage(actions, successors, np.array([2, 1]), np.array([[0, -1], [1, 0]]), 2,
                      False)
    assert zero  # a history of probability zero: the next stage has the extra node
    np.testing.assert_array_equal(successors[0], [[0, 2], [1, 0]])
    zero = rule_stage(actions, successors, np.array([1, 1]), np.array([[0, 0], [1, 1]]), 2,
                      zero)
    assert zero  # the extra node carries on to the end
    np.testing.assert_array_equal(actions[1], [1, 1, 0])  # the extra node acts 0
    np.testing.assert_array_equal(successors[1], [[0, 0], [1, 1], [2, 2]])  # ... and stays
    assert not rule_stage([], [], np.array([0]), np.array([[0, 0]]), 1, False)
    assert rule_stage(actions, successors, np.array([0, 2, 0]), None, 0, True)
    np.testing.assert_array_equal(actions[2], [0, 2, 0, 0])
    assert len(successors) == 2


def test_a_type_graph_of_listening_stages_is_the_always_listen_policy(tiger):
    ja = joint_action_table(tiger.n_actions)
    P, H = initial_state(tiger), 3
    actions: list[list[np.ndarray]] = [[], []]
    successors: list[list[np.ndarray]] = [[], []]
    zero = [False, False]
    for t in range(H):
        rules = tuple(np.zeros(n, np.int64) for n in P.shape[:-1])
        last = t + 1 == H
        if not last:
            nxt, succ = next_types(tiger, P, joint_actions(ja, rules, P.shape[:-1]), Budget(),
                                   f"the stage-{t + 1} game")
        for k in range(2):
            zero[k] = rule_stage(actions[k], successors[k], rules[k],
                                 None if last else succ[k], 0 if last else nxt.shape[k],
                                 zero[k])
        if not last:
            P = nxt
    graph = type_graph(tiger, H, actions, successors)
    assert graph.horizon == H and graph.n_nodes(0) == [1, 2, 3]
    value = decpomdp.planning.evaluate_policy(tiger, graph, 1.0)
    assert value == pytest.approx(-6.0)  # listening costs 1 per agent and step
