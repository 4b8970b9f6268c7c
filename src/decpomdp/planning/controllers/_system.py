"""The Markov chain of two finite-state controllers, its exact value and its gradient
(private to :mod:`~decpomdp.planning.controllers.planner`).

:func:`controller_system` builds the chain over ``(joint node, state)`` that two
controllers induce; :func:`_evaluate` solves its linear system for the value from the start,
``J = sum_{q, s} iota(q) b0(s) V(q, s)``, and, with ``grad``, the exact gradient of ``J`` with
respect to ``psi``, ``eta`` and ``iota`` (through the discounted occupancy; the planner's
module docstring gives the equations). One call of :func:`_evaluate` is one unit of the
controllers' work.
"""

from __future__ import annotations

import numpy as np

from decpomdp.models import DecPOMDP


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


def _to_shape(model: DecPOMDP) -> tuple[int, ...]:
    """Shape of ``TO[a, s, z, s']`` (:func:`_to`)."""
    S = model.n_states
    return (model.n_joint_actions, S, model.n_joint_observations, S)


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
