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

import numpy as np

from decpomdp.budget import Budget
from decpomdp.models import DecPOMDP
from decpomdp.models.joint import component_table
from decpomdp.planning._budgeting import Meter
from decpomdp.planning.evaluate import joint_action_table
from decpomdp.planning.policy_tree import JointPolicy, extend_history, history_offsets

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
    model : flat Dec-POMDP.
    policy : joint policy of horizon ``H``; agent ``agent``'s own table is ignored.
    agent : index of the responding agent.
    discount : ``gamma`` (default: the model's).
    budget : optional time / memory budget, checked at every node of the recursion
        (raises :class:`~decpomdp.budget.BudgetExceeded`).

    Returns
    -------
    (policy', value) : ``policy`` with agent ``agent``'s table replaced by the best
        response, and the exact value of ``policy'`` (no other response does better).
    """
    model = model.flatten()
    gamma = model.discount if discount is None else float(discount)
    H = policy.horizon
    n = model.n_agents
    i = int(agent)
    ja = joint_action_table(model.n_actions)
    zc = component_table(model.n_observations)
    Zi, Ai = model.n_observations[i], model.n_actions[i]
    offsets = [history_offsets(z, H) for z in model.n_observations]
    z_of = [np.nonzero(zc[:, i] == z)[0] for z in range(Zi)]  # joint obs with own part z
    memo: dict[bytes, tuple[float, list[np.ndarray]]] = {}
    meter = Meter(budget)

    def recurse(t: int, hist: np.ndarray, D: np.ndarray) -> tuple[float, list[np.ndarray]]:
        """Best value of the subtree below a node at stage ``t`` and its actions by depth."""
        meter.tick("computing a best response")
        mass = float(D.sum())
        Dn = D / mass
        key = np.int64(t).tobytes() + hist.tobytes() + np.round(Dn, 12).tobytes()
        if key in memo:
            value, tables = memo[key]
            return value * mass, tables
        others = [policy.actions[k][offsets[k][t] + hist[:, k]] for k in range(n)]
        best_value, best_tables = -np.inf, [np.zeros(1, np.int64)]
        for ai in range(Ai):
            acts = list(others)
            acts[i] = np.full(hist.shape[0], ai, dtype=np.int64)
            a = ja[tuple(acts)]
            value = float(np.einsum("ks,ks->", Dn, model.R[a]))
            if t + 1 < H:
                nxt = (Dn[:, :, None] * model.T[a]).sum(axis=1)[:, :, None] * model.O[a]
                children: list[list[np.ndarray]] = []
                for zi in range(Zi):
                    part = nxt[:, :, z_of[zi]]  # (K, S', Z_-i)
                    pm = part.sum(axis=1)
                    kk, jj = np.nonzero(pm > 0.0)
                    if kk.size == 0:
                        children.append([np.zeros(Zi**d, np.int64) for d in range(H - t - 1)])
                        continue
                    zz = z_of[zi][jj]
                    h2 = np.stack(
                        [
                            extend_history(hist[kk, k], zc[zz, k], model.n_observations[k])
                            for k in range(n)
                        ],
                        axis=1,
                    )
                    h2[:, i] = 0  # own history is implicit in the recursion
                    v, tables = recurse(t + 1, h2, part[kk, :, jj])
                    value += gamma * v
                    children.append(tables)
            if value > best_value + 1e-12:
                best_value = value
                best_tables = [np.array([ai], np.int64)]
                if t + 1 < H:
                    best_tables += [
                        np.concatenate([c[d] for c in children]) for d in range(H - t - 1)
                    ]
        memo[key] = (best_value, best_tables)
        return best_value * mass, best_tables

    hist0 = np.zeros((1, n), dtype=np.int64)
    value, tables = recurse(0, hist0, model.b0[None, :].astype(float))
    new_actions = list(policy.actions)
    new_actions[i] = np.concatenate(tables)
    out = JointPolicy(tuple(new_actions), policy.n_actions, policy.n_observations, H)
    return out, float(value)
