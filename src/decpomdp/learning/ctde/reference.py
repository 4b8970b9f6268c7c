"""The ``ctde`` learner's NumPy reference engine: one line here per line of docs/ctde.md.

Twin, tested equal to 1e-9: :mod:`decpomdp._kernels.ctde` (``learn_episodes``). A trial is
:class:`Trial` (``theta``, ``w`` ``(n, M, A)`` and the critic, padded to the largest
agent's ``M`` and ``A``: ``v0 (S,)`` and ``v (n, S, M)`` for ``V(s, m)``, or ``v0 (S,
A_joint)`` and ``v (n, S, M, A)`` for the counterfactual ``Q(s, m, a)``); :func:`episode`
runs one learning episode of a trial from its row of uniforms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from decpomdp.learning.ctde.arrays import CtdeArrays
from decpomdp.simulate import sample_index, step

__all__ = ["Trial", "new_trial", "episode", "policy_row", "next_memory"]


@dataclass
class Trial:
    theta: np.ndarray
    w: np.ndarray | None  # the state critic's compatible weights (None: counterfactual)
    v0: np.ndarray
    v: np.ndarray


def new_trial(arr: CtdeArrays) -> Trial:
    """``θ = 0`` (uniform policies; ``arr.theta_start`` if given), ``v = w = 0`` (``q0`` from
    ``arr.q0_start`` if given)."""
    n, M, A, S = arr.n_agents, int(arr.memories.max()), int(arr.n_actions.max()), arr.n_states
    theta = np.zeros((n, M, A)) if arr.theta_start is None else arr.theta_start.copy()
    if arr.counterfactual:
        q0 = np.zeros((S, len(arr.act_table))) if arr.q0_start is None else arr.q0_start.copy()
        return Trial(theta=theta, w=None, v0=q0, v=np.zeros((n, S, M, A)))
    return Trial(theta=theta, w=np.zeros((n, M, A)), v0=np.zeros(S), v=np.zeros((n, S, M)))


def policy_row(theta_row: np.ndarray) -> np.ndarray:
    """``π_k(· | m) = softmax θ_k[m, :]`` (stable: the max subtracted)."""
    e = np.exp(theta_row - theta_row.max())
    return e / e.sum()


def next_memory(arr: CtdeArrays, k: int, m: int, a: int, z: int) -> int:
    """``m' = next_k[m, a |Z_k| + z]`` (``arr.transitions``; for a window,
    ``(m · B_k + 1 + a |Z_k| + z) mod B_k^{K_k}``)."""
    return int(arr.transitions[k, m, a * int(arr.n_observations[k]) + z])


def _act(arr: CtdeArrays, trial: Trial, s: int, mem: list[int], row: np.ndarray):
    """One step's actions and outcome from ``row`` (each agent's uniform, then the next
    state's and the joint observation's): ``(probs, acts, a, y, r, new memories)``."""
    n = arr.n_agents
    probs, acts = [], []
    for k in range(n):
        p = policy_row(trial.theta[k, mem[k], : arr.n_actions[k]])
        probs.append(p)
        acts.append(sample_index(p, row[k]))
    a = int(sum(acts[k] * arr.strides[k] for k in range(n)))
    y, z, r = step(arr.T, arr.O, arr.reward, s, a, row[n], row[n + 1])
    new = [next_memory(arr, k, mem[k], acts[k], int(arr.obs_table[z, k])) for k in range(n)]
    return probs, acts, a, y, r, new


def episode(arr: CtdeArrays, trial: Trial, u: np.ndarray, steps: int) -> float:
    """``steps`` learning steps from ``s ~ b0`` and memories 0; returns the reward's sum.

    ``u``: ``1 + steps (n + 2)`` uniforms (the start state, then per step each agent's
    action, the next state and the joint observation). The last step's TD target has no
    successor (the episode ends there).
    """
    if arr.counterfactual:
        return _episode_counterfactual(arr, trial, u, steps)
    n = arr.n_agents
    s = sample_index(arr.b0, u[0])
    mem = [0] * n
    total = 0.0
    share = arr.beta / (n + 1)
    for t in range(steps):
        # 1-2. each agent samples its own action from its window; the environment moves
        probs, acts, a, y, r, new = _act(arr, trial, s, mem, u[1 + t * (n + 2):])
        total += r
        # 3. the centralized critic's TD error, V(s, m) = v0[s] + Σ_k v_k[s, m_k]
        value = trial.v0[s] + sum(trial.v[k, s, mem[k]] for k in range(n))
        last = t == steps - 1
        after = 0.0 if last else trial.v0[y] + sum(trial.v[k, y, new[k]] for k in range(n))
        delta = r / arr.scale + arr.gamma * after - value
        trial.v0[s] += share * delta
        for k in range(n):
            trial.v[k, s, mem[k]] += share * delta
        # 4. each agent: compatible advantage weights, then the actor's natural step
        for k in range(n):
            A = arr.n_actions[k]
            wrow = trial.w[k, mem[k], :A]
            phi = -probs[k]
            phi[acts[k]] += 1.0  # e_a - π(·|m): φ restricted to row m
            coef = arr.beta * (delta - phi @ wrow)
            wrow += coef * phi
            trial.theta[k, mem[k], :A] += arr.alpha * wrow
        s, mem = y, new
    return total


def _episode_counterfactual(arr: CtdeArrays, trial: Trial, u: np.ndarray, steps: int) -> float:
    """:func:`episode` with the counterfactual critic ``Q(s, m, a) = q0[s, a] + Σ_k
    q_k[s, m_k, a_k]`` (``trial.v0``, ``trial.v``).

    Per step: each agent ``k``'s advantage of each own action ``c``, the others' actions
    held at what they took, ``A_k(c) = Q(s, m, (c, a_-k)) - Σ_c' π_k(c'|m_k) Q(s, m, (c',
    a_-k))`` (only ``q0[s, (c, a_-k)] + q_k[s, m_k, c]`` depends on ``c``), and the
    natural step ``θ_k[m_k, c] += α (A_k(c) - λ (θ_k[m_k, c] - mean_c' θ_k[m_k, c']))`` (``λ``
    the entropy weight; the natural gradient of the policy's entropy is ``-(θ - mean θ)``
    for a softmax row); then expected SARSA for the critic: ``δ = r +
    γ Σ_a' π(a' | m') Q(s', m', a') - Q(s, m, a)`` (no successor at the episode's last
    step), each of the ``n + 1`` active weights ``+= β δ / (n + 1)``.
    """
    n = arr.n_agents
    s = sample_index(arr.b0, u[0])
    mem = [0] * n
    total = 0.0
    share = arr.beta / (n + 1)
    q0, q = trial.v0, trial.v
    for t in range(steps):
        probs, acts, a, y, r, new = _act(arr, trial, s, mem, u[1 + t * (n + 2):])
        total += r
        # the actors: each agent's counterfactual advantages, the others' actions held
        for k in range(n):
            A = arr.n_actions[k]
            others = a - acts[k] * arr.strides[k]
            qc = np.array([q0[s, others + c * arr.strides[k]] + q[k, s, mem[k], c]
                           for c in range(A)])
            th = trial.theta[k, mem[k], :A]
            th += arr.alpha * ((qc - probs[k] @ qc) - arr.entropy * (th - th.mean()))
        # the critic: expected SARSA on Q(s, m, a) = q0[s, a] + Σ_k q_k[s, m_k, a_k]
        value = q0[s, a] + sum(q[k, s, mem[k], acts[k]] for k in range(n))
        after = 0.0
        if t != steps - 1:
            nxt = [policy_row(trial.theta[k, new[k], : arr.n_actions[k]]) for k in range(n)]
            joint = np.ones(len(arr.act_table))
            for k in range(n):
                joint = joint * nxt[k][arr.act_table[:, k]]
            after = joint @ q0[y] + sum(nxt[k] @ q[k, y, new[k], : arr.n_actions[k]]
                                        for k in range(n))
        delta = r / arr.scale + arr.gamma * after - value
        q0[s, a] += share * delta
        for k in range(n):
            q[k, s, mem[k], acts[k]] += share * delta
        s, mem = y, new
    return total
