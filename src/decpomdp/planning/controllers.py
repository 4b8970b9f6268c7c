"""Stochastic finite-state controllers for infinite-horizon discounted Dec-POMDPs.

Each agent ``k`` runs an ``N``-node controller: in node ``q`` it draws its action
from ``psi^k[q, a]``, and on observing ``z`` moves to node ``q'`` with probability
``eta^k[q, z, q']``; it starts in node ``q`` with probability ``iota^k[q]``
(Bernstein, Hansen and Zilberstein, IJCAI 2005; Amato, Bernstein and Zilberstein,
JAAMAS 2010). For two agents the controllers' value solves the linear system
over joint nodes and states (the Bellman equation of the Markov chain they induce)

    V(q, s) = sum_a Psi(q, a) [R(a, s) + gamma sum_{s', z} T(a, s, s') O(a, s', z)
              sum_{q'} H(q, z, q') V(q', s')],

``Psi(q, a) = prod_k psi^k(q_k, a_k)``, ``H(q, z, q') = prod_k eta^k(q_k, z_k, q'_k)``,
and the value from the start is ``J = sum_{q, s} iota(q) b0(s) V(q, s)``.

The controllers are optimised by gradient ascent (Adam) on softmax logits of
``psi``, ``eta`` and ``iota``, using the exact gradient of ``J``: with the
discounted occupancy ``d = (I - gamma M)^{-T} (iota b0)``,
``dJ/dPsi(q, a) = sum_s d(q, s) Q(q, s, a)`` and
``dJ/dH(q, z, q') = gamma sum_{s'} F(q, z, s') V(q', s')`` (the policy-gradient
theorem for the joint controller; cf. Meuleau, Peshkin, Kim and Kaelbling,
UAI 1999), from several random starts. The ``50-step score`` is computed exactly
by propagating the joint distribution over nodes and states.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from decpomdp import simulate
from decpomdp._rng import RngLike, resolve_rng
from decpomdp.budget import Budget, BudgetExceeded, array_bytes
from decpomdp.models import DecPOMDP
from decpomdp.models.joint import component_table
from decpomdp.planning._blas import blas_single_threaded
from decpomdp.planning._budgeting import Meter, guarded, resolve_budget
from decpomdp.planning.evaluate import (
    MonteCarloResult,
    joint_action_table,
)

__all__ = [
    "ControllerResult",
    "optimize_controllers",
    "controller_system",
    "monte_carlo_controllers",
]


def _softmax(x: np.ndarray) -> np.ndarray:
    e = np.exp(x - x.max(axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)


def _check_two_agents(model: DecPOMDP) -> None:
    if model.n_agents != 2:
        raise ValueError(
            f"finite-state controllers are implemented for two agents; {model.name!r} has "
            f"{model.n_agents}"
        )


def controller_system(
    model: DecPOMDP,
    psi: tuple[np.ndarray, ...],
    eta: tuple[np.ndarray, ...],
    discount: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The Markov chain of two controllers over ``(joint node, state)``.

    Parameters
    ----------
    psi : per agent ``(N, |A^k|)`` action distributions.
    eta : per agent ``(N, |Z^k|, N)`` node transitions.

    Returns
    -------
    (r, M, Psi, H) : ``r (Q, S)`` expected reward, ``M (Q*S, Q*S)`` transition matrix of
        the chain (row ``q*S + s``), ``Psi (Q, A)`` and ``H (Q, Z, Q)``; joint nodes
        ``Q = N^2`` are indexed like joint actions (agent 1 slowest).
    """
    N1, N2 = psi[0].shape[0], psi[1].shape[0]
    S = model.n_states
    Psi = np.einsum("ia,jb->ijab", psi[0], psi[1]).reshape(N1 * N2, -1)
    H = np.einsum("iyk,jwl->ijywkl", eta[0], eta[1]).reshape(
        N1 * N2, model.n_joint_observations, N1 * N2
    )
    r = Psi @ model.R  # (Q, S)
    TO = _to(model)
    K = (Psi @ TO.reshape(model.n_joint_actions, -1)).reshape(-1, S, model.n_joint_observations, S)
    # M[q, s, q', s'] = sum_z K[q, s, z, s'] H[q, z, q']
    M = np.matmul(K.transpose(0, 1, 3, 2), H[:, None]).transpose(0, 1, 3, 2)
    Q = N1 * N2
    return r, M.reshape(Q * S, Q * S) * 1.0, Psi, H


_TO_CACHE: dict[int, tuple[DecPOMDP, np.ndarray]] = {}


def _to(model: DecPOMDP) -> np.ndarray:
    """``TO[a, s, z, s'] = T[a, s, s'] O[a, s', z]`` (cached per model)."""
    hit = _TO_CACHE.get(id(model))
    if hit is not None and hit[0] is model:
        return hit[1]
    TO = np.einsum("ast,atz->aszt", model.T, model.O)
    _TO_CACHE.clear()
    _TO_CACHE[id(model)] = (model, TO)
    return TO


@dataclass(frozen=True, eq=False)
class ControllerResult:
    """The best stochastic controllers found, their value and their finite-horizon score.

    Attributes
    ----------
    value : float
        Infinite-horizon discounted value from ``b0`` (exact linear solve).
    n_nodes : int
        Nodes per agent ``N``.
    psi : tuple of (N, |A^k|) float64
        Action distribution of each node.
    eta : tuple of (N, |Z^k|, N) float64
        Node transition distribution for each node and observation.
    iota : tuple of (N,) float64
        Start node distribution.
    discount : float
    restarts : int
        Random starts run.
    restart_values : list of float
        Final value of each start.
    seconds : float
    budget : str or None
        ``"time"`` or ``"memory"`` when that budget stopped the search early (the
        controllers are then the best found before it), ``None`` otherwise.
    """

    value: float
    n_nodes: int
    psi: tuple[np.ndarray, ...]
    eta: tuple[np.ndarray, ...]
    iota: tuple[np.ndarray, ...]
    discount: float
    restarts: int
    restart_values: list[float]
    seconds: float
    _model: DecPOMDP = field(repr=False)
    budget: str | None = None

    @blas_single_threaded
    def score(self, horizon: int = 50) -> float:
        """Exact ``E[sum_{t<horizon} gamma^t r_t]`` from ``b0`` under the controllers."""
        r, M, _, _ = controller_system(self._model, self.psi, self.eta, self.discount)
        start = np.outer(np.outer(self.iota[0], self.iota[1]).ravel(), self._model.b0).ravel()
        x, total = start, 0.0
        rr = r.ravel()
        for t in range(int(horizon)):
            total += self.discount**t * float(x @ rr)
            x = x @ M
        return float(total)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready arrays (``psi[k][q][a]``, ``eta[k][q][z][q']``, ``iota[k][q]``)."""
        return {
            "n_nodes": self.n_nodes,
            "psi": [p.tolist() for p in self.psi],
            "eta": [e.tolist() for e in self.eta],
            "iota": [i.tolist() for i in self.iota],
        }


def _evaluate(model, psi, eta, iota, gamma, grad: bool):
    S = model.n_states
    r, M, Psi, H = controller_system(model, psi, eta, gamma)
    Qn = Psi.shape[0]
    iot = np.outer(iota[0], iota[1]).ravel()
    start = np.outer(iot, model.b0).ravel()
    system = np.eye(Qn * S) - gamma * M
    V = np.linalg.solve(system, r.ravel())
    J = float(start @ V)
    if not grad:
        return J, None
    d = np.linalg.solve(system.T, start).reshape(Qn, S)
    V2 = V.reshape(Qn, S)
    TO = _to(model)
    A, Z = model.n_joint_actions, model.n_joint_observations
    W = np.einsum("qzp,pt->qzt", H, V2)  # (Q, Z, S')
    G = (TO.reshape(A * S, Z * S) @ W.reshape(Qn, Z * S).T).reshape(A, S, Qn)
    gPsi = d @ model.R.T + gamma * np.einsum("qs,asq->qa", d, G)
    DP = (d[:, None, :] * Psi[:, :, None]).reshape(Qn, A * S)
    F = (DP @ TO.reshape(A * S, Z * S)).reshape(Qn, Z, S)
    gH = gamma * np.einsum("qzt,pt->qzp", F, V2)
    gI = (V2 @ model.b0).reshape(len(iota[0]), len(iota[1]))
    N1, N2 = psi[0].shape[0], psi[1].shape[0]
    A1, A2 = model.n_actions
    Z1, Z2 = model.n_observations
    gPsi4 = gPsi.reshape(N1, N2, A1, A2)
    gH6 = gH.reshape(N1, N2, Z1, Z2, N1, N2)
    grads = (
        (np.einsum("ijab,jb->ia", gPsi4, psi[1]), np.einsum("ijab,ia->jb", gPsi4, psi[0])),
        (np.einsum("ijywkl,jwl->iyk", gH6, eta[1]), np.einsum("ijywkl,iyk->jwl", gH6, eta[0])),
        (gI @ iota[1], iota[0] @ gI),
    )
    return J, grads


def _softmax_grad(p: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Gradient with respect to the logits of ``p = softmax(logits)`` (last axis)."""
    return p * (g - (p * g).sum(axis=-1, keepdims=True))


def _one_hot(index: np.ndarray, size: int) -> np.ndarray:
    return np.eye(size)[index]


def _deterministic(act, nxt, N):
    """``(psi, eta, iota)`` of deterministic controllers that start in node 0."""
    psi = tuple(_one_hot(a, p) for a, p in act)
    eta = tuple(_one_hot(x, N) for x in nxt)
    iota = tuple(_one_hot(np.array(0), N) for _ in range(2))
    return psi, eta, iota


def _local_search(model, act, nxt, N, gamma, gen, budget, deadline):
    """Iterated local search over deterministic controllers, within ``budget`` evaluations.

    Hill climbing by first improvement, then, from the best controllers so far,
    random kicks (three random changes) followed by hill climbing again, keeping
    whatever is best (Lourenco, Martin and Stuetzle, "Iterated local search", 2003).
    """
    state = {"evals": 0}
    best = _hill_climb(model, act, nxt, N, gamma, gen, budget, deadline, state)
    sizes = [model.n_actions[k] for k in range(2)]
    while state["evals"] < budget and (deadline is None or time.perf_counter() < deadline):
        act = [a.copy() for a in best[0]]
        nxt = [x.copy() for x in best[1]]
        both = all(np.array_equal(a, b) for a, b in ((act[0], act[1]), (nxt[0], nxt[1])))
        for _ in range(3):
            k = int(gen.integers(2))
            q = int(gen.integers(N))
            agents = (0, 1) if both else (k,)
            if gen.random() < 0.5:
                c = int(gen.integers(sizes[k]))
                for j in agents:
                    act[j][q] = c
            else:
                z, c = int(gen.integers(nxt[k].shape[1])), int(gen.integers(N))
                for j in agents:
                    nxt[j][q, z] = c
        trial = _hill_climb(model, act, nxt, N, gamma, gen, budget, deadline, state)
        if trial[2] > best[2]:
            best = trial
    return best


def _hill_climb(model, act, nxt, N, gamma, gen, budget, deadline, state):
    """First-improvement hill climbing over deterministic controllers.

    A move changes one node's action or one (node, observation) successor of one
    agent; where the agents have the same sizes, the same change made for both
    is tried as well (it escapes miscoordinated optima such as both agents
    opening a door forever, and symmetric problems such as Dec-Tiger have their
    good controllers among identical ones). Returns the local optimum and its value.
    """
    sizes = [model.n_actions[k] for k in range(2)]
    act = [a.copy() for a in act]
    nxt = [x.copy() for x in nxt]
    value = _evaluate(model, *_deterministic(zip(act, sizes), nxt, N), gamma, False)[0]
    sideways = 4 * N
    improved = True
    while improved and state["evals"] < budget:
        improved = False
        moves = []
        paired = sizes[0] == sizes[1] and nxt[0].shape == nxt[1].shape
        for k in (0, 1, "both") if paired else (0, 1):
            agent = 0 if k == "both" else k
            for q in range(N):
                moves += [(k, "act", q, None, c) for c in range(sizes[agent]) if c != act[agent][q]]
                for z in range(nxt[agent].shape[1]):
                    moves += [(k, "nxt", q, z, c) for c in range(N) if c != nxt[agent][q, z]]
        for i in gen.permutation(len(moves)):
            late = deadline is not None and time.perf_counter() > deadline
            if state["evals"] >= budget or late:
                break
            k, kind, q, z, c = moves[i]
            agents = (0, 1) if k == "both" else (k,)
            trial_act = [a.copy() for a in act]
            trial_nxt = [x.copy() for x in nxt]
            for j in agents:
                if kind == "act":
                    trial_act[j][q] = c
                else:
                    trial_nxt[j][q, z] = c
            trial = _deterministic(zip(trial_act, sizes), trial_nxt, N)
            v = _evaluate(model, *trial, gamma, False)[0]
            state["evals"] += 1
            if v > value + 1e-10 * max(1.0, abs(value)):
                act, nxt, value, improved = trial_act, trial_nxt, v, True
                break
            if sideways > 0 and v >= value - 1e-10 * max(1.0, abs(value)):
                # a plateau (e.g. the grid's robots never reaching their goals, where
                # no single change matters): take a few equal-valued steps across it
                sideways -= 1
                act, nxt, improved = trial_act, trial_nxt, True
                break
    return act, nxt, value


@blas_single_threaded
def optimize_controllers(
    model: DecPOMDP,
    n_nodes: int,
    *,
    discount: float | None = None,
    restarts: int = 8,
    iterations: int = 150,
    seed: int = 0,
    time_limit: float | None = None,
    learning_rate: float = 0.2,
    local_search: int | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    memory_limit: int | None = None,
    budget: Budget | None = None,
) -> ControllerResult:
    """Best ``n_nodes``-node stochastic controllers per agent, from random restarts.

    Restarts ``0 (mod 3)`` (i) draw random deterministic controllers (the same
    for both agents where their sizes allow), (ii) improve them by iterated local
    search over deterministic controllers (:func:`_local_search`), and (iii)
    polish the result, softened to logits ``1.5 * one_hot``, by Adam ascent on
    the exact gradient of the value (module docstring). The other restarts run
    the gradient ascent alone, from logits drawn from ``N(0, 0.1^2)`` (``1 mod 3``)
    or ``N(0, 1)`` (``2 mod 3``). Where an evaluation is cheap (``N^2 |S| <= 128``,
    Dec-Tiger up to 8 nodes) every restart is of the first kind, alternately with
    identical and independent initial controllers. Local search is what escapes Dec-Tiger's
    always-listen optimum; gradient steps from stochastic controllers are what
    cross the grid's plateaus (deterministic robots that never meet their goals).
    The best controllers over all restarts are kept.

    Parameters
    ----------
    model : flat (or TI, flattened here) two-agent Dec-POMDP.
    n_nodes : nodes per agent ``N >= 1``.
    discount : ``gamma`` in ``[0, 1)`` (default: the model's).
    restarts : random starts, seeded by ``seed``.
    iterations : Adam steps per start (0: deterministic controllers only).
    seed : non-negative integer seed.
    time_limit : seconds; stops the current start early and starts no new one after it.
    memory_limit : bytes of resident memory (default: half of the machine's), checked
        before the linear systems are first built and during the gradient steps; or
        ``budget``, a ready :class:`~decpomdp.budget.Budget` (instead of both limits).
        When a budget ends the search, the best controllers so far are returned and
        ``budget`` names it (``BudgetExceeded`` only if not one was evaluated).
    learning_rate : Adam step size on the logits.
    local_search : evaluations allowed to the hill climbing of each restart (default:
        2000, 1000, 300 or 100 for systems of order ``N^2 |S|`` up to 128, 400, 800, or more).
    progress : called after each start with ``{"done", "best"}``.
    """
    model = model.flatten()
    _check_two_agents(model)
    gamma = model.discount if discount is None else float(discount)
    if not 0.0 <= gamma < 1.0:
        raise ValueError(
            f"controllers need a discount in [0, 1), got {gamma} (pass --discount 0.95)"
        )
    if int(n_nodes) < 1 or int(restarts) < 1 or int(iterations) < 0:
        raise ValueError("n_nodes and restarts must be >= 1 and iterations >= 0")
    N = int(n_nodes)
    if local_search is None:
        size = N * N * model.n_states  # the linear system's order; a solve costs ~ size^3
        local_search = (
            2000 if size <= 128 else 1000 if size <= 400 else 300 if size <= 800 else 100
        )
    gen = resolve_rng(int(seed))
    budget = resolve_budget(budget, time_limit, memory_limit)
    start_time = time.perf_counter()
    deadline = None if budget.time_limit is None else budget.start + float(budget.time_limit)
    order = N * N * model.n_states
    # the chain's matrix, I - gamma M, the solves' LU copies and the gradient's products
    budget.reserve(
        6 * array_bytes((order, order)) + 4 * array_bytes(_to_shape(model)),
        f"the {N}-node controllers' linear system (order {order})",
    )
    meter = Meter(budget, every=16)
    ended: str | None = None
    state: dict[str, Any] = {"best": (-np.inf, None), "run": (-np.inf, None), "values": []}
    try:
        with guarded("optimising controllers"):
            _restarts(
                model, N, restarts, iterations, gamma, gen, deadline, local_search,
                learning_rate, progress, meter, state,
            )
    except BudgetExceeded as error:
        ended = error.budget
        if state["run"][0] > state["best"][0]:  # the interrupted restart's best so far
            state["best"] = state["run"]
        if state["best"][1] is None:
            raise
    if ended is None and deadline is not None and time.perf_counter() > deadline:
        ended = "time"
    best, values = state["best"], state["values"]
    probs = best[1]
    psi, eta, iota = (probs[0], probs[1]), (probs[2], probs[3]), (probs[4], probs[5])
    value, _ = _evaluate(model, psi, eta, iota, gamma, grad=False)
    return ControllerResult(
        value=float(value),
        n_nodes=N,
        psi=psi,
        eta=eta,
        iota=iota,
        discount=gamma,
        restarts=len(values),
        restart_values=values,
        seconds=time.perf_counter() - start_time,
        _model=model,
        budget=ended,
    )


def _to_shape(model: DecPOMDP) -> tuple[int, ...]:
    """Shape of ``TO[a, s, z, s']`` (:func:`_to`)."""
    S = model.n_states
    return (model.n_joint_actions, S, model.n_joint_observations, S)


def _restarts(
    model, N, restarts, iterations, gamma, gen, deadline, local_search, learning_rate,
    progress, meter, state,
):
    """The restarts of :func:`optimize_controllers`, keeping ``state["best"]`` (value, probs),
    the current restart's best ``state["run"]`` and ``state["values"]`` up to date, so that a
    budget that ends a restart leaves the best so far behind."""
    values = state["values"]
    A1, A2 = model.n_actions
    Z1, Z2 = model.n_observations
    symmetric = (A1, Z1) == (A2, Z2)
    shapes = [(N, A1), (N, A2), (N, Z1, N), (N, Z2, N), (N,), (N,)]
    for restart in range(int(restarts)):
        if deadline is not None and values and time.perf_counter() > deadline:
            break
        best = state["best"]
        cheap = N * N * model.n_states <= 128
        if not cheap and restart % 3 != 0:
            # a stochastic start, gradient ascent only: logits from N(0, 1), or from
            # N(0, 0.1^2) (nearly uniform controllers, which explore the whole space)
            logits = [gen.normal(size=sh) * (1.0 if restart % 3 == 2 else 0.1) for sh in shapes]
            probs0 = [_softmax(x) for x in logits]
        else:
            # (i) random deterministic controllers, the same for both agents where sizes allow
            act = [gen.integers(0, A1, N), gen.integers(0, A2, N)]
            nxt = [gen.integers(0, N, (N, Z1)), gen.integers(0, N, (N, Z2))]
            if symmetric and (not cheap or restart % 2 == 0):
                act[1], nxt[1] = act[0].copy(), nxt[0].copy()
            # (ii) iterated local search over deterministic controllers
            act, nxt, _ = _local_search(model, act, nxt, N, gamma, gen, local_search, deadline)
            # (iii) exact-gradient ascent from the result, softened to logits 1.5 * one_hot
            psi0, eta0, iota0 = _deterministic(zip(act, (A1, A2)), nxt, N)
            probs0 = [*psi0, *eta0, *iota0]
            logits = [1.5 * x + 0.1 * gen.normal(size=x.shape) for x in probs0]
        J0 = _evaluate(model, (probs0[0], probs0[1]), (probs0[2], probs0[3]),
                       (probs0[4], probs0[5]), gamma, False)[0]
        run_best: tuple[float, Any] = (J0, probs0)
        state["run"] = run_best
        m1 = [np.zeros(sh) for sh in shapes]
        m2 = [np.zeros(sh) for sh in shapes]
        b1, b2, eps = 0.9, 0.999, 1e-8
        for it in range(1, int(iterations) + 1):
            if deadline is not None and time.perf_counter() > deadline:
                break
            probs = [_softmax(x) for x in logits]
            psi, eta, iota = (probs[0], probs[1]), (probs[2], probs[3]), (probs[4], probs[5])
            J, grads = _evaluate(model, psi, eta, iota, gamma, grad=True)
            meter.tick("optimising controllers")
            if J > run_best[0]:
                run_best = (J, [p.copy() for p in probs])
                state["run"] = run_best
            flat = [grads[0][0], grads[0][1], grads[1][0], grads[1][1], grads[2][0], grads[2][1]]
            for j in range(6):
                g = _softmax_grad(probs[j], flat[j])
                m1[j] = b1 * m1[j] + (1 - b1) * g
                m2[j] = b2 * m2[j] + (1 - b2) * g * g
                step = m1[j] / (1 - b1**it) / (np.sqrt(m2[j] / (1 - b2**it)) + eps)
                logits[j] = logits[j] + learning_rate * step  # ascent
        values.append(float(run_best[0]))
        if run_best[0] > best[0]:
            state["best"] = best = run_best
        state["run"] = (-np.inf, None)
        if progress is not None:
            progress({"done": restart + 1, "best": best[0]})


@blas_single_threaded
def monte_carlo_controllers(
    model: DecPOMDP,
    result: ControllerResult,
    horizon: int = 50,
    n_episodes: int = 10_000,
    rng: RngLike = None,
) -> MonteCarloResult:
    """Simulate the controllers for ``horizon`` steps (an independent check of :meth:`score`).

    Each agent samples its start node, its actions and its node transitions from its
    own controller and sees only its own observations; rewards are the realized ones.
    """
    model = model.flatten()
    _check_two_agents(model)
    gen = resolve_rng(rng)
    n = n_episodes
    ja = joint_action_table(model.n_actions)
    zc = component_table(model.n_observations)
    reward = simulate.realized_reward_table(model)
    s = simulate.sample_rows(np.broadcast_to(model.b0, (n, model.n_states)), gen.random(n))
    q = [
        simulate.sample_rows(np.broadcast_to(result.iota[k], (n, result.n_nodes)), gen.random(n))
        for k in range(2)
    ]
    total = np.zeros(n)
    for t in range(int(horizon)):
        acts = [simulate.sample_rows(result.psi[k][q[k]], gen.random(n)) for k in range(2)]
        a = ja[acts[0], acts[1]]
        # the one simulator's step, for every run side by side
        s2, z, r = simulate.step_rows(model.T, model.O, reward, s, a, gen.random(n),
                                      gen.random(n))
        total += result.discount**t * r
        q = [simulate.sample_rows(result.eta[k][q[k], zc[z, k]], gen.random(n)) for k in range(2)]
        s = s2
    return MonteCarloResult.of(total)
