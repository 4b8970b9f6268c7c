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

from decpomdp._rng import RngLike, resolve_rng
from decpomdp.models import DecPOMDP
from decpomdp.models.joint import component_table
from decpomdp.planning._blas import blas_single_threaded
from decpomdp.planning.evaluate import (
    MonteCarloResult,
    joint_action_table,
    realized_rewards,
    sample_rows,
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
    psi: tuple[np.ndarray, np.ndarray],
    eta: tuple[np.ndarray, np.ndarray],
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


@blas_single_threaded
def optimize_controllers(
    model: DecPOMDP,
    n_nodes: int,
    *,
    discount: float | None = None,
    restarts: int = 8,
    iterations: int = 400,
    seed: int = 0,
    time_limit: float | None = None,
    learning_rate: float = 0.2,
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> ControllerResult:
    """Best ``n_nodes``-node stochastic controllers per agent by exact-gradient ascent.

    Parameters
    ----------
    model : flat (or TI, flattened here) two-agent Dec-POMDP.
    n_nodes : nodes per agent ``N >= 1``.
    discount : ``gamma`` in ``[0, 1)`` (default: the model's).
    restarts : random starts (logits drawn from ``N(0, 1)``, seeded by ``seed``).
    iterations : Adam steps per start.
    seed : non-negative integer seed.
    time_limit : seconds; stops the current start early and starts no new one after it.
    learning_rate : Adam step size on the logits.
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
    gen = resolve_rng(int(seed))
    start_time = time.perf_counter()
    deadline = None if time_limit is None else start_time + float(time_limit)
    A1, A2 = model.n_actions
    Z1, Z2 = model.n_observations
    shapes = [(N, A1), (N, A2), (N, Z1, N), (N, Z2, N), (N,), (N,)]
    best: tuple[float, Any] = (-np.inf, None)
    values: list[float] = []
    for restart in range(int(restarts)):
        if deadline is not None and values and time.perf_counter() > deadline:
            break
        logits = [gen.normal(size=s) for s in shapes]
        m1 = [np.zeros(s) for s in shapes]
        m2 = [np.zeros(s) for s in shapes]
        b1, b2, eps = 0.9, 0.999, 1e-8
        run_best: tuple[float, Any] = (-np.inf, None)
        for it in range(1, int(iterations) + 2):
            probs = [_softmax(x) for x in logits]
            psi, eta, iota = (probs[0], probs[1]), (probs[2], probs[3]), (probs[4], probs[5])
            J, grads = _evaluate(model, psi, eta, iota, gamma, grad=it <= iterations)
            if J > run_best[0]:
                run_best = (J, [p.copy() for p in probs])
            if grads is None or (deadline is not None and time.perf_counter() > deadline):
                break
            flat = [grads[0][0], grads[0][1], grads[1][0], grads[1][1], grads[2][0], grads[2][1]]
            for j in range(6):
                g = _softmax_grad(probs[j], flat[j])
                m1[j] = b1 * m1[j] + (1 - b1) * g
                m2[j] = b2 * m2[j] + (1 - b2) * g * g
                step = m1[j] / (1 - b1**it) / (np.sqrt(m2[j] / (1 - b2**it)) + eps)
                logits[j] = logits[j] + learning_rate * step  # ascent
        values.append(run_best[0])
        if run_best[0] > best[0]:
            best = run_best
        if progress is not None:
            progress({"done": restart + 1, "best": best[0]})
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
    )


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
    s = sample_rows(np.broadcast_to(model.b0, (n, model.n_states)), gen.random(n))
    q = [
        sample_rows(np.broadcast_to(result.iota[k], (n, result.n_nodes)), gen.random(n))
        for k in range(2)
    ]
    total = np.zeros(n)
    for t in range(int(horizon)):
        acts = [sample_rows(result.psi[k][q[k]], gen.random(n)) for k in range(2)]
        a = ja[acts[0], acts[1]]
        s2 = sample_rows(model.T[a, s], gen.random(n))
        z = sample_rows(model.O[a, s2], gen.random(n))
        total += result.discount**t * realized_rewards(model, a, s, s2, z)
        q = [sample_rows(result.eta[k][q[k], zc[z, k]], gen.random(n)) for k in range(2)]
        s = s2
    mean = float(total.mean())
    se = float(total.std(ddof=1) / np.sqrt(n))
    return MonteCarloResult(mean, se, (mean - 1.96 * se, mean + 1.96 * se), n)
