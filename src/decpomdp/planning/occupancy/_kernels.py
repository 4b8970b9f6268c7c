"""The best policy of a two-agent collaborative Bayesian game: a compiled branch and bound.

The occupancy search solves many two-agent games for their best policy only (the last
stage, the two-stage game over two-step trees, ``Q^dec_3``). :func:`best_two` does what
:meth:`decpomdp.planning.bayes.game.BGEnumerator.best` does for two agents (its twin;
the tests check that they agree) with the branch and bound compiled by Numba and started
from a local optimum:

- **incumbent**: alternating best responses (each agent's best response to the other's
  policy, until neither changes), started from each type's best action against the
  others' best; its score starts the branch and bound when it beats ``threshold``;
- **branch and bound** over agent 1's types, most probable first, agent 2 best-responding:
  with agent 1's types ``tau_1`` assigned and the rest free,
  ``C[tau_2, a_2] = sum_{assigned} u(tau_1, tau_2, beta^1(tau_1), a_2)
  + sum_{free} max_{a_1} u(tau_1, tau_2, a_1, a_2)`` bounds the score by
  ``sum_{tau_2} max_{a_2} C[tau_2, a_2]``, exact once agent 1 is assigned (the bound of
  :meth:`BGEnumerator._best_two`). The search runs in chunks of :data:`_CHUNK` branchings,
  between which the budget's clock and memory are checked.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from decpomdp.planning._budgeting import Meter
from decpomdp.planning.bayes.game import BGEnumerator

__all__ = ["best_two", "best_policy"]

#: Branchings of the compiled search between two checks of the budget.
_CHUNK = 4096
#: Rounds of alternating best responses at most.
_ROUNDS = 50


@njit(cache=True)
def _prepare(U, swap):
    """The branch and bound's tables from the payoffs ``U (T1, T2, M1, M2)`` in one pass.

    With ``swap`` False, agent 1 is branched on: ``Mx[t1, t2, m2] = max_c U[t1, t2, c, m2]``
    and ``Ut[t1, c, t2, m2] = U[t1, t2, c, m2] - Mx[t1, t2, m2]``. With ``swap`` True the
    agents trade places (agent 2 is branched on): ``Mx[t2, t1, m1] = max_c U[t1, t2, m1, c]``
    and ``Ut[t2, c, t1, m1] = U[t1, t2, m1, c] - Mx[t2, t1, m1]``. Equal to the NumPy
    transposes it replaces, bit for bit (the same subtractions), without their copies.
    The two branches differ only in which agent is branched on. Each reads ``U`` in its
    memory order: one loop body over a transposed view was tried, and it made the
    two-stage games 1.28x faster than the NumPy set-up instead of 1.59x
    (benchmarks/bench_best_two.py).
    """
    T1, T2, M1, M2 = U.shape
    if not swap:
        Mx = np.full((T1, T2, M2), -np.inf)
        for t1 in range(T1):
            for t2 in range(T2):
                for c in range(M1):
                    for m2 in range(M2):
                        if U[t1, t2, c, m2] > Mx[t1, t2, m2]:
                            Mx[t1, t2, m2] = U[t1, t2, c, m2]
        Ut = np.empty((T1, M1, T2, M2))
        for t1 in range(T1):
            for t2 in range(T2):
                for c in range(M1):
                    for m2 in range(M2):
                        Ut[t1, c, t2, m2] = U[t1, t2, c, m2] - Mx[t1, t2, m2]
        return Ut, Mx
    Mx = np.full((T2, T1, M1), -np.inf)
    for t1 in range(T1):
        for t2 in range(T2):
            for m1 in range(M1):
                top = -np.inf
                for c in range(M2):
                    if U[t1, t2, m1, c] > top:
                        top = U[t1, t2, m1, c]
                Mx[t2, t1, m1] = top
    Ut = np.empty((T2, M2, T1, M1))
    for t1 in range(T1):
        for t2 in range(T2):
            for m1 in range(M1):
                for c in range(M2):
                    Ut[t2, c, t1, m1] = U[t1, t2, m1, c] - Mx[t2, t1, m1]
    return Ut, Mx


@njit(cache=True)
def _alternate(U, swap, rounds):
    """:func:`_alternating`'s best responses read from ``U (T1, T2, M1, M2)`` directly.

    With ``swap`` the agents trade places (the game ``U'[t2, t1, m2, m1] = U[t1, t2, m1,
    m2]``, never copied). Every sum runs over the types in the order NumPy's reductions
    over a leading axis take (sequential), so the responses equal :func:`_alternating`'s on
    the same game bit for bit. Returns agent 1's and agent 2's policies (of the game as
    branched on: ``U'`` when swapped).
    """
    if swap:
        T2, T1, M2, M1 = U.shape
    else:
        T1, T2, M1, M2 = U.shape
    x1 = np.zeros(T1, dtype=np.int64)
    row = np.empty(M1)
    col = np.empty(M2)
    for t1 in range(T1):  # U.max(axis=3).sum(axis=1).argmax(axis=1)
        row[:] = 0.0
        for t2 in range(T2):
            for c in range(M1):
                top = -np.inf
                for m2 in range(M2):
                    v = U[t2, t1, m2, c] if swap else U[t1, t2, c, m2]
                    if v > top:
                        top = v
                row[c] += top
        x1[t1] = np.argmax(row)
    x2 = np.zeros(T2, dtype=np.int64)
    new = np.zeros(T1, dtype=np.int64)
    for r in range(rounds + 1):
        for t2 in range(T2):  # U[arange(T1), :, x1, :].sum(axis=0).argmax(axis=1)
            col[:] = 0.0
            for t1 in range(T1):
                c = x1[t1]
                for m2 in range(M2):
                    col[m2] += U[t2, t1, m2, c] if swap else U[t1, t2, c, m2]
            x2[t2] = np.argmax(col)
        if r == rounds:
            break
        same = True
        for t1 in range(T1):  # U[:, arange(T2), :, x2].sum(axis=0).argmax(axis=1)
            row[:] = 0.0
            for t2 in range(T2):
                m2 = x2[t2]
                for c in range(M1):
                    row[c] += U[t2, t1, m2, c] if swap else U[t1, t2, c, m2]
            new[t1] = np.argmax(row)
            if new[t1] != x1[t1]:
                same = False
        if same:
            break
        x1[:] = new
    return x1, x2


@njit(cache=True)
def _dominated(Ut):
    """``out[tau, c]``: agent 1's action ``c`` at type ``tau`` is weakly dominated.

    ``c`` is dominated by ``c'`` when ``u(tau, ., c', .) >= u(tau, ., c, .)`` everywhere
    (equal payoffs: the higher index is the dominated one); replacing it by ``c'`` never
    lowers a policy's score, so the best score is the same without it.
    """
    T1, M1, T2, M2 = Ut.shape
    out = np.zeros((T1, M1), dtype=np.bool_)
    for tau in range(T1):
        for c in range(M1):
            for other in range(M1):
                if other == c or out[tau, other]:
                    continue
                covers, strict = True, False
                for t2 in range(T2):
                    for m2 in range(M2):
                        diff = Ut[tau, other, t2, m2] - Ut[tau, c, t2, m2]
                        if diff < 0.0:
                            covers = False
                            break
                        if diff > 0.0:
                            strict = True
                    if not covers:
                        break
                if covers and (strict or other < c):
                    out[tau, c] = True
                    break
    return out


@njit(cache=True)
def _expand(Ut, order, C, d, children, cbound, nchild, best, tol, removed):
    """Agent 1's type ``order[d]``: its actions whose bound beats ``best``, best first
    (dominated actions left out)."""
    M1, T2, M2 = Ut.shape[1], Ut.shape[2], Ut.shape[3]
    tau = order[d]
    bounds = np.empty(M1)
    for c in range(M1):
        if removed[tau, c]:
            bounds[c] = -np.inf
            continue
        total = 0.0
        for t2 in range(T2):
            top = -np.inf
            for m2 in range(M2):
                v = C[d, t2, m2] + Ut[tau, c, t2, m2]
                if v > top:
                    top = v
            total += top
        bounds[c] = total
    ranked = np.argsort(-bounds, kind="mergesort")
    n = 0
    for c in ranked:
        if bounds[c] > best + tol:
            children[d, n] = c
            cbound[d, n] = bounds[c]
            n += 1
    nchild[d] = n


@njit(cache=True)
def _search(Ut, order, C, state, pos, nchild, children, cbound, assign, best, best_assign,
            max_steps, removed):
    """Run the depth-first branch and bound for up to ``max_steps`` branchings.

    ``state = [depth, found]``; ``best[0]`` the incumbent's score. Returns True when done.
    """
    T1, T2, M2 = Ut.shape[0], Ut.shape[2], Ut.shape[3]
    steps = 0
    while steps < max_steps:
        d = state[0]
        if d < 0:
            return True
        if pos[d] >= nchild[d]:
            state[0] = d - 1
            continue
        tol = 1e-12 * max(1.0, abs(best[0])) if np.isfinite(best[0]) else 0.0
        if cbound[d, pos[d]] <= best[0] + tol:  # sorted: the rest cannot beat it either
            pos[d] = nchild[d]
            continue
        c = children[d, pos[d]]
        pos[d] += 1
        steps += 1
        tau = order[d]
        assign[tau] = c
        for t2 in range(T2):
            for m2 in range(M2):
                C[d + 1, t2, m2] = C[d, t2, m2] + Ut[tau, c, t2, m2]
        if d + 1 == T1:
            score = 0.0
            for t2 in range(T2):
                top = -np.inf
                for m2 in range(M2):
                    if C[T1, t2, m2] > top:
                        top = C[T1, t2, m2]
                score += top
            if score > best[0]:
                best[0] = score
                best_assign[:] = assign
                state[1] = 1
            continue
        _expand(Ut, order, C, d + 1, children, cbound, nchild, best[0], tol, removed)
        pos[d + 1] = 0
        state[0] = d + 1
    return False


def _alternating(U: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """A local optimum by alternating best responses, ``(score, beta^1, beta^2)``.

    ``U (T1, T2, M1, M2)``; agent 1 starts at each type's action of best
    ``sum_{tau_2} max_{a_2} u``.
    """
    T1, T2 = U.shape[:2]
    x1 = U.max(axis=3).sum(axis=1).argmax(axis=1)  # (T1,)
    x2 = np.zeros(T2, dtype=np.int64)
    for _ in range(_ROUNDS):
        x2 = U[np.arange(T1), :, x1, :].sum(axis=0).argmax(axis=1)  # (T2,)
        new = U[:, np.arange(T2), :, x2].sum(axis=0).argmax(axis=1)  # from (T2, T1, M1)
        if np.array_equal(new, x1):
            break
        x1 = new
    x2 = U[np.arange(T1), :, x1, :].sum(axis=0).argmax(axis=1)
    score = float(U[np.arange(T1)[:, None], np.arange(T2)[None, :], x1[:, None],
                    x2[None, :]].sum())
    return score, x1, x2


def best_two(
    u: np.ndarray,
    type_sizes: tuple[int, int],
    action_sizes: tuple[int, int],
    type_weights: np.ndarray,
    threshold: float = -np.inf,
    meter: Meter | None = None,
) -> tuple[float, tuple[np.ndarray, np.ndarray]] | None:
    """The best policy of a two-agent game if it scores above ``threshold`` (else ``None``).

    Parameters
    ----------
    u : (T1 T2, M1 M2) float64
        Payoffs, joint types and joint actions indexed last agent fastest.
    type_sizes, action_sizes : ``(T1, T2)`` and ``(M1, M2)``.
    type_weights : (T1 T2,) the joint types' probabilities (agent 1's types are branched
        on most probable first).
    threshold : only a policy scoring above it is looked for.
    meter : ticked between chunks of the search (time and memory; ``BudgetExceeded``).

    Returns
    -------
    ``(score, (beta^1, beta^2))`` with ``beta^k (T_k,)`` int64, or ``None``.
    """
    (T1, T2), (M1, M2) = type_sizes, action_sizes
    U = np.ascontiguousarray(np.asarray(u, dtype=np.float64).reshape(T1, T2, M1, M2))
    weights = np.asarray(type_weights).reshape(T1, T2).sum(axis=1)
    return _best_two(U, False, weights, threshold, meter)


def _best_two(U: np.ndarray, swap: bool, weights: np.ndarray, threshold: float,
              meter: Meter | None) -> tuple[float, tuple[np.ndarray, np.ndarray]] | None:
    """:func:`best_two` of the game ``U (T1, T2, M1, M2)``, or with ``swap`` of the game with
    the agents' places traded (``U'[t2, t1, m2, m1] = U[t1, t2, m1, m2]``, never copied: the
    kernels read ``U`` with the swap folded in). ``weights``: the branched agent's type
    probabilities. The policies returned are those of the game as branched on."""
    V = U.transpose(1, 0, 3, 2) if swap else U  # the game as branched on (a view)
    T1, T2, M1, M2 = V.shape
    alt1, alt2 = _alternate(U, swap, _ROUNDS)
    alt_score = float(V[np.arange(T1)[:, None], np.arange(T2)[None, :], alt1[:, None],
                        alt2[None, :]].sum())
    best = np.array([threshold], dtype=np.float64)
    best_assign = np.zeros(T1, dtype=np.int64)
    state = np.array([0, 0], dtype=np.int64)
    if alt_score > threshold:
        best[0], best_assign[:], state[1] = alt_score, alt1, 1
    Ut, Mx = _prepare(U, swap)  # (T1, M1, T2, M2) and (T1, T2, M2) of the game branched on
    order = np.argsort(-weights, kind="stable")
    C = np.empty((T1 + 1, T2, M2))
    C[0] = Mx.sum(axis=0)
    pos = np.zeros(T1, dtype=np.int64)
    nchild = np.zeros(T1, dtype=np.int64)
    children = np.zeros((T1, M1), dtype=np.int64)
    cbound = np.zeros((T1, M1))
    assign = np.zeros(T1, dtype=np.int64)
    removed = _dominated(Ut)
    _expand(Ut, order, C, 0, children, cbound, nchild, best[0],
            1e-12 * max(1.0, abs(best[0])) if np.isfinite(best[0]) else 0.0, removed)
    meter = meter if meter is not None else Meter(None)
    while not _search(Ut, order, C, state, pos, nchild, children, cbound, assign, best,
                      best_assign, _CHUNK, removed):
        meter.tick("solving a Bayesian game")
    if not state[1]:
        return None
    x1 = best_assign.copy()
    if np.array_equal(x1, alt1) and best[0] == alt_score:
        return alt_score, (x1, alt2)
    final = Mx.sum(axis=0) + Ut[np.arange(T1), x1].sum(axis=0)  # (T2, M2)
    return float(best[0]), (x1, final.argmax(axis=1))


def best_policy(
    u: np.ndarray,
    type_sizes: tuple[int, ...],
    action_sizes: tuple[int, ...],
    type_weights: np.ndarray,
    threshold: float = -np.inf,
    meter: Meter | None = None,
) -> tuple[float, tuple[np.ndarray, ...]] | None:
    """:func:`best_two` for two agents, :meth:`BGEnumerator.best` for any other number."""
    if len(type_sizes) == 2:
        (T1, T2), (M1, M2) = type_sizes, action_sizes
        if T1 * M1 <= T2 * M2:
            return best_two(u, (T1, T2), (M1, M2), type_weights, threshold, meter)
        # branch on the agent with fewer (type, action) pairs: the other best-responds
        U = np.ascontiguousarray(np.asarray(u, dtype=np.float64).reshape(T1, T2, M1, M2))
        weights = np.ascontiguousarray(np.asarray(type_weights).reshape(T1, T2).T).sum(axis=1)
        found = _best_two(U, True, weights, threshold, meter)
        return None if found is None else (found[0], (found[1][1], found[1][0]))
    game = BGEnumerator(u, type_sizes, action_sizes, type_weights=type_weights, meter=meter)
    return game.best(threshold)
