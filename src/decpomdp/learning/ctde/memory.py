"""The ``ctde`` learner's belief memory: each agent's own belief, discretised to a few nodes.

With ``memory="belief"`` (docs/ctde.md, "Memory") agent ``k`` carries one of at most
``nodes`` memories, each a belief over states that its own filter reaches from ``b0``:

    b'(s') ∝ Σ_{a_-k} w(a_-k) Σ_s b(s) T[(a_k, a_-k), s, s'] Σ_{z: z_k} O[(a_k, a_-k), s', z],

the others' actions ``a_-k`` drawn from a fixed model ``w`` that does not depend on any
learned policy: ``"mirror"`` (each other agent ``j`` takes ``a_k mod |A_j|``, the same
action where the action sets agree) or ``"uniform"``. The nodes are the distinct beliefs in
breadth-first order from ``b0`` (node 0), over every own action and observation, until
``nodes`` exist; a belief within ``1e-9`` (L1) of a node is that node, and once the nodes are
all made, each further belief goes to its nearest node (L1; the lowest index on ties). An
observation the filter gives probability 0 leaves the memory where it is. The result is a
memory table ``next[k, m, a |Z_k| + z]`` like the windows' (:func:`~decpomdp.learning.ctde.
arrays.window_transitions`): deterministic, read from the agent's own actions and
observations only, the same in learning and in execution.

On Dec-Tiger with ``"mirror"`` the beliefs are the counts of "hear left" minus "hear right"
since the last door was opened (an open resets the tiger, and the belief to ``b0``), so 7
nodes are the counts ``-3 .. 3``, clipped: the memory of the margin-3 counting
controllers.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from decpomdp.errors import ConfigError
from decpomdp.learning.ctde.config import PARTNERS
from decpomdp.models.joint import component_table

__all__ = ["belief_transitions", "PARTNERS"]

#: Beliefs this close (L1) are one node.
_SAME = 1e-9


def _partner_rows(flat, k: int, partner: str) -> list[tuple[np.ndarray, float]]:
    """Per own action ``a_k``: the joint actions the filter sums over and their weight
    ``w(a_-k)`` (one joint action for ``"mirror"``, all of them alike for ``"uniform"``)."""
    n_actions = tuple(int(a) for a in flat.n_actions)
    acts = component_table(n_actions)  # (A, n)
    out = []
    for a_k in range(n_actions[k]):
        mine = acts[:, k] == a_k
        if partner == "mirror":
            for j in range(len(n_actions)):
                if j != k:
                    mine &= acts[:, j] == a_k % n_actions[j]
        rows = np.flatnonzero(mine)
        out.append((rows, 1.0 / len(rows)))
    return out


def _successors(flat, b: np.ndarray, rows: np.ndarray, weight: float,
                seen: np.ndarray) -> np.ndarray:
    """``[z_k] -> Σ_{a in rows} w (b T[a]) ⊙ seen[a, z_k]``, ``(Z_k, S)``: the unnormalised
    filtered beliefs after each own observation (``b T[a]`` formed once per joint action)."""
    out = np.zeros((seen.shape[1], flat.n_states))
    for a in rows:
        moved = b @ flat.T[a]
        for z_k in range(seen.shape[1]):
            out[z_k] += weight * moved * seen[a, z_k]
    return out


def belief_transitions(flat, nodes: int, partner: str = "mirror"
                       ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Every agent's belief memory (module docstring) of at most ``nodes`` nodes.

    Returns ``(transitions, memories, beliefs)``: the table ``(n, max M_k, max |A_k| |Z_k|)``
    int64 (0 where an agent has fewer), ``M_k`` per agent, and each agent's node beliefs
    ``(M_k, S)``.
    """
    if isinstance(nodes, bool) or not isinstance(nodes, int) or nodes < 1:
        raise ConfigError(f"nodes must be an integer >= 1, got {nodes!r}")
    if partner not in PARTNERS:
        raise ConfigError(f"partner must be one of {', '.join(PARTNERS)}, got {partner!r}")
    n = flat.n_agents
    obs = component_table(tuple(int(z) for z in flat.n_observations))  # (Z, n)
    tables, beliefs = [], []
    for k in range(n):
        A_k, Z_k = int(flat.n_actions[k]), int(flat.n_observations[k])
        # seen[a, z_k, s'] = Σ_{z: z_k} O[a, s', z]
        seen = np.stack([flat.O[:, :, obs[:, k] == z].sum(axis=2) for z in range(Z_k)], axis=1)
        partners = _partner_rows(flat, k, partner)
        found = [np.asarray(flat.b0, dtype=np.float64)]
        edges: list[tuple[int, int, np.ndarray]] = []  # (memory, a|Z_k| + z, next belief)
        queue = deque([0])
        while queue:
            m = queue.popleft()
            for a in range(A_k):
                after = _successors(flat, found[m], *partners[a], seen)
                for z in range(Z_k):
                    mass = after[z].sum()
                    if mass <= 0.0:
                        continue  # unreachable: the memory stays (the table's default below)
                    b = after[z] / mass
                    edges.append((m, a * Z_k + z, b))
                    if len(found) < nodes and min(np.abs(f - b).sum() for f in found) > _SAME:
                        found.append(b)
                        queue.append(len(found) - 1)
        stack = np.array(found)
        table = np.repeat(np.arange(len(found), dtype=np.int64)[:, None], A_k * Z_k, axis=1)
        for m, pair, b in edges:
            table[m, pair] = int(np.argmin(np.abs(stack - b).sum(axis=1)))
        tables.append(table)
        beliefs.append(stack)
    memories = np.array([t.shape[0] for t in tables], dtype=np.int64)
    out = np.zeros((n, int(memories.max()), max(t.shape[1] for t in tables)), dtype=np.int64)
    for k, t in enumerate(tables):
        out[k, : t.shape[0], : t.shape[1]] = t
    return out, memories, beliefs
