"""MBDP's selection at a belief, the code production runs, against brute force.

The references here enumerate every candidate tree of every agent with plain loops
(itertools.product over actions and maps) and value each joint candidate by its
definition, ``b . (R[a] + gamma T[a] sum_z O[a, ., z] V_{t+1}(m(z)))``, so they share
nothing with the search's broadcasting except the model arrays.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import decpomdp
from decpomdp.models.joint import component_table
from decpomdp.planning.mbdp.backup import Problem, backup, complete, search, select
from decpomdp.planning.mbdp.planner import mbdp
from decpomdp.planning.policies.evaluate import joint_action_table

GAMMA = 0.9


# -- references ---------------------------------------------------------------------------


def _candidates(n_actions: int, n_obs: int, n_next: int) -> list[tuple[int, ...]]:
    """Every tree ``(action, map...)`` of one agent: ``|A^k| K'^{|Z^k|}`` of them."""
    maps = itertools.product(range(n_next), repeat=n_obs)
    return [(a, *m) for a, m in itertools.product(range(n_actions), list(maps))]


def _tree_value(model, gamma: float, trees: tuple, Vn: np.ndarray, b: np.ndarray) -> float:
    """``b . V(q)`` of the joint tree ``trees`` (one ``(action, map...)`` per agent): the
    definition, one joint observation at a time."""
    n = model.n_agents
    ja = joint_action_table(model.n_actions)
    zc = component_table(model.n_observations)
    a = int(ja[tuple(tree[0] for tree in trees)])
    cont = np.zeros(model.n_states)  # cont[y] = sum_z O[a, y, z] V_{t+1}(m(z))[y]
    for zi in range(model.n_joint_observations):
        nxt = tuple(trees[k][1 + zc[zi, k]] for k in range(n))
        cont += model.O[a, :, zi] * Vn[nxt]
    return float(b @ (model.R[a] + gamma * model.T[a] @ cont))


def _all_values(model, gamma: float, Vn: np.ndarray, b: np.ndarray):
    """Every joint candidate with its value at ``b``: ``{joint tree: value}``."""
    K_next = Vn.shape[:-1]
    per_agent = [
        _candidates(model.n_actions[k], model.n_observations[k], K_next[k])
        for k in range(model.n_agents)
    ]
    return {
        joint: _tree_value(model, gamma, joint, Vn, b) for joint in itertools.product(*per_agent)
    }


def _restricted_optimum(model, gamma: float, Vn: np.ndarray, b: np.ndarray, M: int) -> float:
    """IMBDP's search space at ``b``: under each joint action, agents ``0 .. n-2`` map only
    their ``M`` most likely own observations (ties: lower index), the others to tree 0;
    the last agent maps freely. The best value over that space."""
    n, Z = model.n_agents, model.n_observations
    K_next = Vn.shape[:-1]
    ja = joint_action_table(model.n_actions)
    zc = component_table(Z)
    best = -np.inf
    for acts in itertools.product(*(range(A) for A in model.n_actions)):
        a = int(ja[acts])
        pz = (b @ model.T[a]) @ model.O[a]  # P(z | b, a)
        options = []
        for k in range(n):
            if k == n - 1 or M >= Z[k]:
                searched = set(range(Z[k]))
            else:
                marg = np.array([pz[zc[:, k] == z].sum() for z in range(Z[k])])
                searched = set(np.argsort(-marg, kind="stable")[:M].tolist())
            maps = [
                m
                for m in itertools.product(range(K_next[k]), repeat=Z[k])
                if all(m[z] == 0 for z in range(Z[k]) if z not in searched)
            ]
            options.append([(acts[k], *m) for m in maps])
        for joint in itertools.product(*options):
            best = max(best, _tree_value(model, gamma, joint, Vn, b))
    return best


def _setup(random_model, seed: int, n_agents: int, n_states: int, max_obs: int = 2):
    rng = np.random.default_rng(seed)
    n_actions = tuple(int(x) for x in rng.integers(1, 3, size=n_agents))
    n_obs = tuple(int(x) for x in rng.integers(1, max_obs + 1, size=n_agents))
    model = random_model(rng, n_states, n_actions, n_obs)
    K_next = tuple(int(x) for x in rng.integers(1, 3, size=n_agents))
    Vn = rng.normal(size=K_next + (n_states,))
    b = rng.dirichlet(np.ones(n_states))
    return model, Vn, b


def _select_once(model, Vn, b, max_obs=None, K=1, distinct=False, times=1):
    """Production's :func:`select` at ``b`` (``times`` times): each agent's kept trees."""
    P = Problem(model, GAMMA)
    chosen: list[dict[tuple, int]] = [{} for _ in range(model.n_agents)]
    for _ in range(times):
        select(P, b, Vn, max_obs, K, [False] * model.n_agents, chosen, distinct)
    return [list(c) for c in chosen]


# -- the selection at one belief ----------------------------------------------------------


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), n_agents=st.integers(1, 3), n_states=st.integers(1, 3))
def test_select_keeps_the_best_joint_candidate(random_model, seed, n_agents, n_states):
    model, Vn, b = _setup(random_model, seed, n_agents, n_states)
    kept = _select_once(model, Vn, b)
    assert all(len(trees) == 1 for trees in kept)
    joint = tuple(trees[0] for trees in kept)
    best = max(_all_values(model, GAMMA, Vn, b).values())
    # values, not trees: ties between candidates (zero-probability observations) are allowed
    assert _tree_value(model, GAMMA, joint, Vn, b) == pytest.approx(best, abs=1e-9)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), n_agents=st.integers(1, 3), n_states=st.integers(1, 3))
def test_imbdp_search_is_the_best_of_its_search_space(random_model, seed, n_agents, n_states):
    model, Vn, b = _setup(random_model, seed, n_agents, n_states, max_obs=3)
    P = Problem(model, GAMMA)
    value, acts, maps, _, _ = search(P, backup(P, b, Vn), Vn.shape[:-1], 1)
    assert value == pytest.approx(_restricted_optimum(model, GAMMA, Vn, b, 1), abs=1e-9)
    joint = tuple((int(acts[k]), *map(int, maps[k])) for k in range(n_agents))
    assert _tree_value(model, GAMMA, joint, Vn, b) == pytest.approx(value, abs=1e-9)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), n_agents=st.integers(1, 3), n_states=st.integers(1, 3))
def test_completion_is_one_pass_of_coordinate_ascent(random_model, seed, n_agents, n_states):
    model, Vn, b = _setup(random_model, seed, n_agents, n_states, max_obs=3)
    rng = np.random.default_rng(seed + 1)
    K_next, Z = Vn.shape[:-1], model.n_observations
    P = Problem(model, GAMMA)
    acts = np.array([rng.integers(A) for A in model.n_actions])
    given_maps = [rng.integers(K_next[k], size=Z[k]) for k in range(n_agents)]
    out = complete(P, backup(P, b, Vn), K_next, acts, given_maps)

    def value(maps) -> float:
        return _tree_value(model, GAMMA, tuple((int(acts[k]), *maps[k]) for k in range(n_agents)),
                           Vn, b)

    def best_for(k: int, maps) -> float:
        return max(
            value([m if j == k else maps[j] for j in range(n_agents)])
            for m in itertools.product(range(K_next[k]), repeat=Z[k])
        )

    # agent 0 best-responds to the others' given maps, the last agent to everyone's new ones
    first = [out[0]] + list(given_maps[1:])
    assert value(first) == pytest.approx(best_for(0, given_maps), abs=1e-9)
    assert value(out) == pytest.approx(best_for(n_agents - 1, out), abs=1e-9)
    assert value(out) >= value(given_maps) - 1e-9


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), n_agents=st.integers(1, 3), n_states=st.integers(1, 3))
def test_imbdp_selection_lies_between_its_search_space_and_the_full_one(
    random_model, seed, n_agents, n_states
):
    model, Vn, b = _setup(random_model, seed, n_agents, n_states)
    kept = _select_once(model, Vn, b, max_obs=1)
    value = _tree_value(model, GAMMA, tuple(t[0] for t in kept), Vn, b)
    # the completion (coordinate ascent) never lowers the searched optimum ...
    assert value >= _restricted_optimum(model, GAMMA, Vn, b, 1) - 1e-9
    # ... and nothing beats the full search
    assert value <= max(_all_values(model, GAMMA, Vn, b).values()) + 1e-9


def test_imbdp_selection_completes_what_it_searched(random_model):
    raised = 0
    for seed in range(30):
        model, Vn, b = _setup(random_model, seed, 2, 3, max_obs=3)
        searched = _restricted_optimum(model, GAMMA, Vn, b, 1)
        kept = _select_once(model, Vn, b, max_obs=1)
        value = _tree_value(model, GAMMA, tuple(t[0] for t in kept), Vn, b)
        assert value >= searched - 1e-9
        raised += value > searched + 1e-9
    # the unsearched branches get their best subtrees: on some beliefs that is worth more
    assert raised >= 3


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), n_agents=st.integers(2, 3), n_states=st.integers(1, 3))
def test_distinct_keeps_the_best_tree_not_yet_kept(random_model, seed, n_agents, n_states):
    model, Vn, b = _setup(random_model, seed, n_agents, n_states)
    values = _all_values(model, GAMMA, Vn, b)
    kept = _select_once(model, Vn, b, K=2, distinct=True, times=2)
    for k in range(n_agents):
        # agent k's value of its tree c: the best joint candidate that contains it
        own: dict[tuple, float] = {}
        for joint, v in values.items():
            own[joint[k]] = max(own.get(joint[k], -np.inf), v)
        if len(own) == 1:
            assert len(kept[k]) == 1  # nothing else to keep
            continue
        first, second = kept[k]
        assert own[first] == pytest.approx(max(own.values()), abs=1e-9)
        rest = max(v for c, v in own.items() if c != first)
        assert own[second] == pytest.approx(rest, abs=1e-9)


def test_plain_rule_keeps_one_tree_for_a_repeated_belief(random_model):
    model, Vn, b = _setup(random_model, 11, 2, 3)
    assert [len(t) for t in _select_once(model, Vn, b, K=3, distinct=False, times=3)] == [1, 1]


# -- the whole planner: its stage 0 against every candidate on its kept trees --------------


def _kept_values(model, policy, t: int, gamma: float) -> np.ndarray:
    """``(K_t^1, ..., K_t^n, S)``: value vectors of the kept joint trees of stage ``t``."""
    ja = joint_action_table(model.n_actions)
    zc = component_table(model.n_observations)
    H, n = policy.horizon, policy.n_agents

    def value(s: int, q: tuple[int, ...]) -> np.ndarray:
        a = int(ja[tuple(int(policy.actions[s][k][q[k]]) for k in range(n))])
        v = np.array(model.R[a], dtype=float)
        if s + 1 < H:
            for zi in range(model.n_joint_observations):
                nq = tuple(int(policy.next[s][k][q[k], zc[zi, k]]) for k in range(n))
                v += gamma * model.T[a] @ (model.O[a, :, zi] * value(s + 1, nq))
        return v

    sizes = policy.n_trees(t)
    out = np.empty(sizes + (model.n_states,))
    for q in np.ndindex(*sizes):
        out[q] = value(t, q)
    return out


@pytest.mark.parametrize(
    "problem,horizon,kwargs",
    [
        ("dectiger", 3, {"max_trees": 2}),
        ("dectiger", 4, {"max_trees": 3, "distinct": False}),
        ("dectiger", 4, {"max_trees": 2, "max_observations": 1}),
        ("recycling", 4, {"max_trees": 3}),
        ("broadcastChannel", 3, {"max_trees": 2, "distinct": False}),
    ],
)
def test_stage_zero_is_the_best_candidate_on_the_kept_trees(problem, horizon, kwargs):
    model = decpomdp.load(problem).flatten()
    gamma = 0.95
    result = mbdp(model, horizon, discount=gamma, seed=3, passes=1, improve_rounds=0, **kwargs)
    policy = result.policy
    assert policy.n_trees(0) == (1,) * model.n_agents
    Vn = _kept_values(model, policy, 1, gamma)
    values = _all_values(model, gamma, Vn, model.b0)
    if kwargs.get("max_observations") is None:
        # the full search at b0 over every candidate built on the kept stage-1 trees
        assert result.stats["dp_value"] == pytest.approx(max(values.values()), abs=1e-9)
    else:
        low = _restricted_optimum(model, gamma, Vn, model.b0, kwargs["max_observations"])
        assert low - 1e-9 <= result.stats["dp_value"] <= max(values.values()) + 1e-9
    # and the policy's exact value is that backed-up value
    assert result.value == pytest.approx(result.stats["dp_value"], abs=1e-9)
