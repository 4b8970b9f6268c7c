"""Exact best response of one agent to fixed policies of the others (finite horizon).

With the other agents' policy trees fixed, agent ``i`` faces a POMDP whose hidden
state is ``(s, h^{-i})``, the world state and the others' observation histories
(Nair, Tambe, Yokoo, Pynadath and Marsella, IJCAI 2003, section 4: the
DP-JESP best response). The recursion below walks agent ``i``'s own
action-observation tree carrying the unnormalised joint distribution
``D(h^{-i}, s)`` of the positive-probability others' histories, and takes
``max_{a^i}`` at every node. Nodes with the same normalised distribution (and
the same others' histories) at the same stage have the same optimal
continuation up to the scale of ``D``, so they are memoised.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from decpomdp.budget import Budget
from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP
from decpomdp.models.joint import component_table
from decpomdp.planning._budgeting import Meter
from decpomdp.planning.policies.evaluate import joint_action_table
from decpomdp.planning.policies.trees import JointPolicy, extend_history, history_offsets
from decpomdp.planning.result import check_problem

__all__ = ["best_response"]


def best_response(
    model: DecPOMDP,
    policy: JointPolicy,
    agent: int,
    discount: float | None = None,
    *,
    budget: Budget | None = None,
) -> tuple[JointPolicy, float]:
    """Agent ``agent``'s optimal policy tree against the others' trees in ``policy``.

    Parameters
    ----------
    model : DecPOMDP or TIDecPOMDP
        The model (a TI model is flattened).
    policy : JointPolicy
        A joint policy of horizon ``H`` for ``model``'s agents; agent ``agent``'s own
        table is ignored.
    agent : int
        Index of the responding agent.
    discount : float, optional
        ``gamma`` in ``[0, 1]`` (default: the model's).
    budget : Budget, optional
        Time / memory budget, checked at every node of the recursion (raises
        :class:`~decpomdp.budget.BudgetExceeded`); no work is spent here (the callers
        count best responses).

    Returns
    -------
    (policy', value) : ``policy`` with agent ``agent``'s table replaced by the best
        response, and the exact value of ``policy'`` (no other response does better).

    Raises
    ------
    ConfigError
        ``policy`` is not a JointPolicy of ``model``'s sizes, ``agent`` is not one of
        its agents, or a bad discount.
    """
    if not isinstance(policy, JointPolicy):
        raise ConfigError(
            f"best_response needs a JointPolicy (action tables), got {type(policy).__name__}"
        )
    model, H, gamma = check_problem(model, policy.horizon, discount)
    _check_policy(model, policy, agent)
    assert H is not None
    responder = _Responder(model, policy, int(agent), gamma, budget)
    hist0 = np.zeros((1, model.n_agents), dtype=np.int64)
    value, tables = responder.recurse(0, hist0, model.b0[None, :].astype(float))
    new_actions = list(policy.actions)
    new_actions[int(agent)] = np.concatenate(tables)
    out = JointPolicy(tuple(new_actions), policy.n_actions, policy.n_observations, H)
    return out, float(value)


class _Responder:
    """The dynamic program of one agent's best response (see the module docstring).

    A node of agent ``i``'s tree at stage ``t`` is given by the others' histories
    ``hist (K, n)`` of positive probability (agent ``i``'s column unused) and the
    unnormalised joint distribution ``D (K, S)`` over them and the state.
    """

    def __init__(
        self, model: DecPOMDP, policy: JointPolicy, agent: int, gamma: float, budget: Budget | None
    ):
        self.m, self.policy, self.i, self.gamma = model, policy, agent, gamma
        self.H, self.n = policy.horizon, model.n_agents
        self.ja = joint_action_table(model.n_actions)
        self.zc = component_table(model.n_observations)
        self.Zi, self.Ai = model.n_observations[agent], model.n_actions[agent]
        self.offsets = [history_offsets(z, self.H) for z in model.n_observations]
        # the joint observations whose own part is z, for each z of agent i
        self.z_of = [np.nonzero(self.zc[:, agent] == z)[0] for z in range(self.Zi)]
        self.memo: dict[bytes, tuple[float, list[np.ndarray]]] = {}
        self.meter = Meter(budget)

    def recurse(self, t: int, hist: np.ndarray, D: np.ndarray) -> tuple[float, list[np.ndarray]]:
        """Best value of the subtree below a node at stage ``t`` and its actions by depth."""
        self.meter.tick("computing a best response")
        mass = float(D.sum())
        Dn = D / mass
        # nodes with the same normalised distribution have the same best continuation
        key = np.int64(t).tobytes() + hist.tobytes() + np.round(Dn, 12).tobytes()
        if key in self.memo:
            value, tables = self.memo[key]
            return value * mass, tables
        others = [self.policy.actions[k][self.offsets[k][t] + hist[:, k]] for k in range(self.n)]
        best_value, best_tables = -np.inf, [np.zeros(1, np.int64)]
        for ai in range(self.Ai):
            value, children = self._act(t, hist, Dn, others, ai)
            if value > best_value + 1e-12:
                best_value = value
                best_tables = [np.array([ai], np.int64)]
                if t + 1 < self.H:
                    best_tables += [
                        np.concatenate([c[d] for c in children]) for d in range(self.H - t - 1)
                    ]
        self.memo[key] = (best_value, best_tables)
        return best_value * mass, best_tables

    def _act(
        self, t: int, hist: np.ndarray, Dn: np.ndarray, others: list[np.ndarray], ai: int
    ) -> tuple[float, list[list[np.ndarray]]]:
        """The value of own action ``ai`` at a node (normalised ``Dn``) with the best
        continuation after each own observation, and those continuations' tables."""
        m, H, i = self.m, self.H, self.i
        acts = list(others)
        acts[i] = np.full(hist.shape[0], ai, dtype=np.int64)
        a = self.ja[tuple(acts)]
        value = float(np.einsum("ks,ks->", Dn, m.R[a]))
        children: list[list[np.ndarray]] = []
        if t + 1 >= H:
            return value, children
        nxt = (Dn[:, :, None] * m.T[a]).sum(axis=1)[:, :, None] * m.O[a]
        for zi in range(self.Zi):
            part = nxt[:, :, self.z_of[zi]]  # (K, S', Z_-i)
            pm = part.sum(axis=1)
            kk, jj = np.nonzero(pm > 0.0)
            if kk.size == 0:
                children.append([np.zeros(self.Zi**d, np.int64) for d in range(H - t - 1)])
                continue
            zz = self.z_of[zi][jj]
            h2 = np.stack(
                [
                    extend_history(hist[kk, k], self.zc[zz, k], m.n_observations[k])
                    for k in range(self.n)
                ],
                axis=1,
            )
            h2[:, i] = 0  # own history is implicit in the recursion
            v, tables = self.recurse(t + 1, h2, part[kk, :, jj])
            value += self.gamma * v
            children.append(tables)
        return value, children


def _check_policy(model: DecPOMDP, policy: JointPolicy, agent: Any) -> None:
    """A :class:`ConfigError` unless ``policy`` fits ``model`` and ``agent`` is one of its."""
    if policy.n_actions != tuple(model.n_actions) or policy.n_observations != tuple(
        model.n_observations
    ):
        raise ConfigError(
            f"the policy is for agents with {policy.n_actions} actions and "
            f"{policy.n_observations} observations; the model's have {tuple(model.n_actions)} "
            f"and {tuple(model.n_observations)}"
        )
    if isinstance(agent, bool) or not isinstance(agent, int | np.integer) or not (
        0 <= agent < model.n_agents
    ):
        raise ConfigError(f"agent must be an integer in 0 .. {model.n_agents - 1}, got {agent!r}")
