"""The beliefs MBDP selects its trees at: the heuristic portfolio's and the policy's own.

MBDP keeps, at each stage, the trees that are best at a few beliefs that good policies
are likely to reach (Seuken and Zilberstein 2007, section 4: beliefs from heuristic
policies run forward). :func:`sample_beliefs` draws them from the portfolio of
heuristics (the MMDP policy, its Q on the trajectory's belief, random joint actions);
:func:`policy_beliefs` gives the beliefs that a policy found by an earlier pass reaches
(each agent's own belief in each of its trees and the joint belief of each joint tree),
from its exact occupancy.
"""

from __future__ import annotations

import numpy as np

from decpomdp.models import DecPOMDP
from decpomdp.planning.mbdp.backup import Problem
from decpomdp.planning.mbdp.policy import MBDPPolicy, occupancy
from decpomdp.planning.relaxations.mmdp import solve_mmdp_finite
from decpomdp.simulate import sample_index, sample_start

__all__ = ["HEURISTICS", "DEFAULT_HEURISTICS", "sample_beliefs", "policy_beliefs"]

#: The heuristics of the belief portfolio (see :func:`sample_beliefs`).
HEURISTICS = ("mmdp", "qmdp", "random")
#: The default portfolio: the MMDP policy with probability 0.5, else random actions.
DEFAULT_HEURISTICS: dict[str, float] = {"mmdp": 0.5, "random": 0.5}


def sample_beliefs(
    P: Problem,
    horizon: int,
    n_traj: int,
    weights: dict[str, float],
    own_belief_probability: float,
    gen: np.random.Generator,
) -> np.ndarray:
    """``(H, n_traj, S)``: the portfolio's beliefs of each stage (stage 0: ``b0``).

    Trajectory ``i`` draws one heuristic from ``weights`` and follows it from ``s_0 ~ b0``:
    ``"mmdp"``, the finite-horizon MMDP policy ``argmax_a Q_t[s_t, a]`` on the true state;
    ``"qmdp"``, the same Q on the trajectory's belief, ``argmax_a sum_s b_t(s) Q_t[s, a]``;
    ``"random"``, uniformly random joint actions. Its belief is the exact joint belief
    ``b'(y) ∝ O[a, y, z] sum_s b(s) T[a, s, y]`` given its actions and joint observations
    (Seuken and Zilberstein 2007, section 4: beliefs from heuristic policies run forward).
    """
    S, nA = P.S, P.T.shape[0]
    out = np.empty((horizon, n_traj, S))
    out[0] = P.m.b0
    if horizon == 1 or n_traj == 0:
        return out
    names = sorted(weights)
    p = np.array([weights[h] for h in names], dtype=float)
    kind = np.array(names)[gen.choice(len(names), size=n_traj, p=p / p.sum())]
    observer = np.where(
        gen.random(n_traj) < own_belief_probability, gen.integers(P.n, size=n_traj), -1
    )
    mmdp_Q = solve_mmdp_finite(P.m, horizon, P.gamma).Q  # (H, S, A)
    s = np.array([sample_start(P.m.b0, u) for u in gen.random(n_traj)])
    b = np.repeat(P.m.b0[None], n_traj, axis=0)
    for t in range(horizon - 1):
        rand_a = gen.integers(nA, size=n_traj)
        uy, uz = gen.random(n_traj), gen.random(n_traj)
        on_state = mmdp_Q[t].argmax(axis=1)[s]
        on_belief = (b @ mmdp_Q[t]).argmax(axis=1)
        a = np.where(kind == "mmdp", on_state, np.where(kind == "qmdp", on_belief, rand_a))
        for i in range(n_traj):
            y = sample_index(P.T[a[i], s[i]], uy[i])
            z = sample_index(P.O[a[i], y], uz[i])
            if observer[i] < 0:
                like = P.O[a[i], :, z]
            else:  # agent observer[i]'s own belief: its observation only
                like = P.O[a[i]][:, P.zc[:, observer[i]] == P.zc[z, observer[i]]].sum(axis=1)
            nb = like * (b[i] @ P.T[a[i]])
            total = nb.sum()
            b[i] = nb / total if total > 0 else b[i] @ P.T[a[i]]
            s[i] = y
        out[t + 1] = b
    return out


def policy_beliefs(model: DecPOMDP, policy: MBDPPolicy, n_max: int) -> list[list[np.ndarray]]:
    """Per stage, up to ``n_max`` beliefs that ``policy`` reaches, the most probable first.

    Each agent's own belief in each of its trees, ``b(s | q^k) ∝ sum_{q^-k} P_t(q, s)``,
    and the joint belief of each joint tree, ``b(s | q) ∝ P_t(q, s)``
    (:func:`~decpomdp.planning.mbdp.policy.occupancy`).
    """
    out: list[list[np.ndarray]] = []
    for t, P, _ in occupancy(model, policy):
        sizes = policy.n_trees(t)
        full = P.reshape(sizes + (model.n_states,))
        rows, mass = [P], [P.sum(axis=1)]
        for k in range(policy.n_agents):
            own = full.sum(axis=tuple(j for j in range(len(sizes)) if j != k))
            rows.append(own)
            mass.append(own.sum(axis=1))
        B, m = np.concatenate(rows), np.concatenate(mass)
        keep = [i for i in np.argsort(-m, kind="stable") if m[i] > 1e-12][:n_max]
        out.append([B[i] / m[i] for i in keep])
    return out
