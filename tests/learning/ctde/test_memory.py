"""The ctde learner's belief memory (decpomdp.learning.ctde.memory): against closed forms
on Dec-Tiger, an exact evaluation of the counting rule it can express, and both engines."""

from __future__ import annotations

import numpy as np
import pytest

import decpomdp
from decpomdp.errors import ConfigError
from decpomdp.learning.ctde import CtdeConfig, learn_ctde
from decpomdp.learning.ctde.arrays import prepare_ctde
from decpomdp.learning.ctde.memory import belief_transitions

ROOT = __import__("pathlib").Path(__file__).resolve().parents[3]

LISTEN, OPEN_LEFT, OPEN_RIGHT = 0, 1, 2
HEAR_LEFT, HEAR_RIGHT = 0, 1


@pytest.fixture(scope="module")
def tiger():
    return decpomdp.load("dectiger").flatten()


def _count_belief(d: int) -> np.ndarray:
    """P(tiger-left) after d more "hear left" than "hear right", both agents listening."""
    left = 0.85**d / (0.85**d + 0.15**d) if d >= 0 else 0.15**-d / (0.15**-d + 0.85**-d)
    return np.array([left, 1.0 - left])


def test_on_dectiger_the_mirror_beliefs_are_the_clipped_listening_counts(tiger):
    table, memories, beliefs = belief_transitions(tiger, 7, "mirror")
    assert memories.tolist() == [7, 7]
    for k in range(2):
        counts = []
        for b in beliefs[k]:  # each node is one count d in -3 .. 3
            d = [d for d in range(-3, 4) if np.abs(_count_belief(d) - b).sum() < 1e-12]
            assert len(d) == 1
            counts.append(d[0])
        assert sorted(counts) == list(range(-3, 4)) and counts[0] == 0  # node 0 is b0
        node = {d: m for m, d in enumerate(counts)}
        for d in range(-3, 4):
            row = table[k, node[d]]
            assert row[LISTEN * 2 + HEAR_LEFT] == node[min(d + 1, 3)]
            assert row[LISTEN * 2 + HEAR_RIGHT] == node[max(d - 1, -3)]
            for a in (OPEN_LEFT, OPEN_RIGHT):  # an open resets the tiger: back to b0
                assert row[a * 2 + HEAR_LEFT] == row[a * 2 + HEAR_RIGHT] == node[0]


def test_uniform_partners_and_fewer_nodes(tiger):
    table, memories, beliefs = belief_transitions(tiger, 3, "uniform")
    assert memories.tolist() == [3, 3]
    assert np.allclose(beliefs[0][0], tiger.b0)
    # with a uniform partner an open is likely: a "hear left" is weaker evidence than 0.85
    assert 0.5 < beliefs[0][1][0] < 0.85 or 0.5 < beliefs[0][2][0] < 0.85
    assert table.shape == (2, 3, 6) and table.min() >= 0 and table.max() < 3


def _value_of_rule(model, nodes, act, step, start, horizon, gamma):
    """Exact value from b0 of two agents whose memories (in ``nodes``) start at ``start`` and
    move by ``step(k, m, a, z)``, acting ``act(k, m)``: a DP over (state, m_1, m_2)."""
    index = {m: i for i, m in enumerate(nodes)}
    N, S = len(nodes), model.n_states
    R = model.R  # (A, S): expected reward
    V = np.zeros((S, N, N))
    for _ in range(horizon):
        new = np.zeros_like(V)
        for i, m1 in enumerate(nodes):
            for j, m2 in enumerate(nodes):
                a1, a2 = act(0, m1), act(1, m2)
                a = a1 * 3 + a2
                for s in range(S):
                    total = R[a, s]
                    for y in range(S):
                        for z in range(4):
                            p = model.T[a, s, y] * model.O[a, y, z]
                            if p:
                                n1, n2 = step(0, m1, a1, z // 2), step(1, m2, a2, z % 2)
                                total += gamma * p * V[y, index[n1], index[n2]]
                    new[s, i, j] = total
        V = new
    return float(model.b0 @ V[:, index[start], index[start]])


def test_the_memory_expresses_the_margin_3_counting_rule_exactly(tiger):
    """Listen until one's own count reaches +-3, then open the other door: its exact
    50-step value through the learner's memory table equals the same rule on explicit
    counts (an independent DP): 10.8739, the margin-3 counting controllers' value, which a
    window of 2 or 3 pairs cannot express (docs/ctde.md)."""
    arr = prepare_ctde(decpomdp.load("dectiger"), CtdeConfig(memory="belief", nodes=7,
                                                             discount=0.95))
    beliefs = belief_transitions(tiger, 7, "mirror")[2]
    count = [[next(d for d in range(-3, 4) if np.abs(_count_belief(d) - b).sum() < 1e-12)
              for b in beliefs[k]] for k in range(2)]

    def rule(d):
        return OPEN_RIGHT if d >= 3 else OPEN_LEFT if d <= -3 else LISTEN

    via_table = _value_of_rule(
        tiger, range(7), lambda k, m: rule(count[k][m]),
        lambda k, m, a, z: int(arr.transitions[k, m, a * 2 + z]), 0, 50, 0.95)

    def counter(k, d, a, z):
        if a != LISTEN:
            return 0
        return min(d + 1, 3) if z == HEAR_LEFT else max(d - 1, -3)

    direct = _value_of_rule(tiger, range(-3, 4), lambda k, d: rule(d), counter, 0, 50, 0.95)
    assert via_table == pytest.approx(direct, abs=1e-9)
    assert direct == pytest.approx(10.8739, abs=1e-4)
    page = " ".join((ROOT / "docs" / "ctde.md").read_text().split())
    assert f"is worth {direct:.4f} at the paper's criterion through this memory" in page
    assert "7 nodes are exactly the counts -3 to 3" in page and len(beliefs[0]) == 7
    assert f"(`--nodes`, default {CtdeConfig().nodes};" in page


@pytest.mark.parametrize("critic", ["state", "counterfactual"])
@pytest.mark.parametrize("problem, partner", [("dectiger", "mirror"), ("paper-grid", "uniform"),
                                              ("random-ti", "mirror")])
def test_engines_agree_with_the_belief_memory(problem, partner, critic, request):
    model = request.getfixturevalue("ti3") if problem == "random-ti" else decpomdp.load(problem)
    config = CtdeConfig(memory="belief", nodes=5, belief_partner=partner, alpha=0.2, beta=0.2,
                        episode=7, discount=0.9, critic=critic)
    a = learn_ctde(model, config, steps=300, trials=3, seed=2, engine="reference")
    b = learn_ctde(model, config, steps=300, trials=3, seed=2, engine="compiled")
    np.testing.assert_allclose(a.theta, b.theta, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(a.scores, b.scores)
    assert a.windows.tolist() == [0] * model.n_agents and a.memories.max() <= 5
    assert np.abs(a.theta).max() > 0.01


@pytest.mark.parametrize("kwargs, match", [({"nodes": 0}, "nodes"),
                                           ({"memory": "fsc"}, "memory"),
                                           ({"belief_partner": "copy"}, "belief_partner")])
def test_belief_options_are_checked(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        CtdeConfig(**kwargs)


def _plain_transitions(flat, nodes, partner):
    """An independent plain version of :func:`belief_transitions`: each filtered belief
    summed term by term over joint actions, states and joint observations."""
    from itertools import product

    n = flat.n_agents
    acts = list(product(*(range(int(a)) for a in flat.n_actions)))
    obs = list(product(*(range(int(z)) for z in flat.n_observations)))
    out = []
    for k in range(n):
        A_k, Z_k = int(flat.n_actions[k]), int(flat.n_observations[k])

        def filtered(b, a_k, z_k, k=k):
            if partner == "mirror":
                joint = [j for j, a in enumerate(acts) if a[k] == a_k and all(
                    a[i] == a_k % int(flat.n_actions[i]) for i in range(n) if i != k)]
            else:
                joint = [j for j, a in enumerate(acts) if a[k] == a_k]
            new = np.zeros(flat.n_states)
            for j in joint:
                seen = sum(flat.O[j][:, z] for z, zz in enumerate(obs) if zz[k] == z_k)
                new += (b @ flat.T[j]) * seen / len(joint)
            return new

        found, frontier, edges = [flat.b0.astype(float)], [0], []
        while frontier:
            m = frontier.pop(0)
            for a_k in range(A_k):
                for z_k in range(Z_k):
                    new = filtered(found[m], a_k, z_k)
                    if new.sum() <= 0:
                        continue
                    b = new / new.sum()
                    edges.append((m, a_k * Z_k + z_k, b))
                    if len(found) < nodes and min(np.abs(f - b).sum() for f in found) > 1e-9:
                        found.append(b)
                        frontier.append(len(found) - 1)
        table = np.array([[m] * (A_k * Z_k) for m in range(len(found))])
        after = {}
        for m, pair, b in edges:
            table[m, pair] = int(np.argmin([np.abs(f - b).sum() for f in found]))
            after[(m, pair)] = b
        out.append((table, np.array(found), after))
    return out


@pytest.mark.parametrize("problem", ["dectiger", "paper-grid", "recycling", "Mars"])
@pytest.mark.parametrize("partner", ["mirror", "uniform"])
def test_the_memory_equals_a_plain_filter(problem, partner):
    """The memory's tables and node beliefs against the plain version above (the claim of
    docs/ctde.md's third results: the same numbers on four problems, both partner models).
    Where a next belief lies as near two nodes (a tie the rounding of either summation
    breaks), both choices are nearest to 1e-12."""
    flat = decpomdp.load(problem).flatten()
    table, memories, beliefs = belief_transitions(flat, 9, partner)
    for k, (want, nodes, after) in enumerate(_plain_transitions(flat, 9, partner)):
        assert memories[k] == len(nodes)
        np.testing.assert_allclose(beliefs[k], nodes, rtol=0, atol=1e-12)
        got = table[k, : len(nodes), : want.shape[1]]
        for m, pair in zip(*np.nonzero(got != want)):
            b = after[(m, pair)]
            assert np.abs(nodes[got[m, pair]] - b).sum() == pytest.approx(
                np.abs(nodes[want[m, pair]] - b).sum(), abs=1e-12)
        assert (got != want).sum() <= 1
