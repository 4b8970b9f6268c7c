"""Admissible heuristics ``Q^k(b, a)`` over the remaining ``k`` stages, for GMAA*.

All three upper-bound the value of the optimal decentralized continuation, in the
order ``Q_MDP >= Q_POMDP >= Q_BG >= Q*`` (Oliehoek, Spaan and Vlassis, JAIR 2008,
section 4):

- ``Q_MDP^k(s, a)``: the state is observed from now on (finite-horizon value iteration);
- ``Q_POMDP^k(b, a) = R(b, a) + gamma sum_z P(z|b, a) max_a' Q_POMDP^{k-1}(b^{az}, a')``:
  the joint observation is shared at once;
- ``Q_BG^k(b, a) = R(b, a) + gamma max_beta sum_z P(z|b, a) Q_BG^{k-1}(b^{az}, beta(z))``,
  ``beta = (beta^1, beta^2)`` with ``beta^i: z^i -> a^i``: observations are shared
  one step late, so the next choice is a Bayesian game (eq. 4.6).

``Q_POMDP`` and ``Q_BG`` depend on the joint history only through its joint belief
``b``, so they are computed on demand over the beliefs reachable from the beliefs
asked for and memoised by belief; one backup at ``k = 2`` is vectorised over all
successors at once. Where the memo would outgrow ``max_beliefs``, the
recursion bottoms out in ``Q_MDP`` (still admissible: every backup is monotone).
"""

from __future__ import annotations

import itertools

import numpy as np

from decpomdp.errors import ConfigError
from decpomdp.models import DecPOMDP
from decpomdp.planning._budgeting import Meter

__all__ = ["Heuristic", "choose_heuristic", "HEURISTICS"]

#: The heuristics :class:`Heuristic` computes (``"auto"`` is :func:`choose_heuristic`'s).
HEURISTICS = ("qbg", "qpomdp", "qmdp")

_BG_ENUM_LIMIT = 4096


def _bg_policies(n_actions: int, n_obs: int) -> np.ndarray:
    """Every map ``z -> a`` of one agent: ``(n_actions ** n_obs, n_obs)`` int64."""
    return np.array(list(itertools.product(range(n_actions), repeat=n_obs)), dtype=np.int64)


def choose_heuristic(model: DecPOMDP) -> str:
    """``"qbg"`` where the one-step Bayesian games are small (two agents), else ``"qpomdp"``."""
    if model.n_agents == 2 and model.n_actions[0] ** model.n_observations[0] <= _BG_ENUM_LIMIT:
        return "qbg"
    return "qpomdp"


class Heuristic:
    """``Q^k(b, a)`` on demand, memoised by ``(k, rounded b)``.

    Parameters
    ----------
    model : flat Dec-POMDP.
    discount : ``gamma``.
    kind : ``"qbg"``, ``"qpomdp"`` or ``"qmdp"``.
    max_beliefs : memo size beyond which deeper backups use ``Q_MDP``.
    meter : optional budget meter, ticked per backup (raises ``BudgetExceeded``).

    Raises
    ------
    ConfigError
        An unknown ``kind``, ``"qbg"`` for other than two agents, or a discount
        outside ``[0, 1]``.
    """

    def __init__(
        self,
        model: DecPOMDP,
        discount: float,
        kind: str,
        max_beliefs: int = 200_000,
        meter: Meter | None = None,
    ):
        if kind not in HEURISTICS:
            raise ConfigError(f"unknown heuristic {kind!r}; choose qbg, qpomdp or qmdp")
        if kind == "qbg" and model.n_agents != 2:
            raise ConfigError("the Q_BG heuristic is implemented for two agents; use qpomdp")
        if not 0.0 <= float(discount) <= 1.0:
            raise ConfigError(f"discount must lie in [0, 1], got {discount}")
        self.model, self.gamma, self.kind = model, float(discount), kind
        self.max_beliefs = int(max_beliefs)
        self.memo: dict[bytes, np.ndarray] = {}
        self.fallbacks = 0
        self.meter = meter if meter is not None else Meter(None)
        self._qmdp: list[np.ndarray] = [np.zeros_like(model.R), model.R.copy()]
        if kind == "qbg":
            A1, A2 = model.n_actions
            Z1, Z2 = model.n_observations
            self._beta1 = _bg_policies(A1, Z1)  # (NB1, Z1)
            self._shape5 = (model.n_joint_actions, Z1, Z2, A1, A2)

    def qmdp(self, k: int) -> np.ndarray:
        """``Q_MDP^k``, shape ``(A, S)``."""
        while len(self._qmdp) <= k:
            V = self._qmdp[-1].max(axis=0)
            self._qmdp.append(self.model.R + self.gamma * (self.model.T @ V))
        return self._qmdp[k]

    def __call__(self, beliefs: np.ndarray, k: int) -> np.ndarray:
        """``Q^k(b, a)`` for each row of ``beliefs (B, S)``: ``(B, A)``."""
        R = self.model.R
        if k <= 1:
            return beliefs @ R.T
        if self.kind == "qmdp":
            return beliefs @ self.qmdp(k).T
        return np.stack([self._single(b, k) for b in beliefs])

    def _single(self, b: np.ndarray, k: int) -> np.ndarray:
        key = np.int32(k).tobytes() + np.round(b, 11).tobytes()
        hit = self.memo.get(key)
        if hit is not None:
            return hit
        m = self.model
        if len(self.memo) >= self.max_beliefs:
            self.fallbacks += 1
            return b @ self.qmdp(k).T
        self.meter.tick("computing the heuristic")
        # X[a, s', z] = P(s', z | b, a): the unnormalised successor beliefs
        X = (b @ m.T)[:, :, None] * m.O
        if k == 2:
            W = np.einsum("asz,bs->azb", X, m.R)  # P(z|b,a) * R(b^{az}, a')
        else:
            pz = X.sum(axis=1)
            W = np.zeros((m.n_joint_actions, m.n_joint_observations, m.n_joint_actions))
            for a, z in zip(*np.nonzero(pz > 1e-14)):
                W[a, z] = pz[a, z] * self._single(X[a, :, z] / pz[a, z], k - 1)
        if self.kind == "qpomdp":
            future = W.max(axis=2).sum(axis=1)
        else:
            future = self._bg_value(W)
        q = b @ m.R.T + self.gamma * future
        self.memo[key] = q
        return q

    def _bg_value(self, W: np.ndarray) -> np.ndarray:
        """``max_beta sum_z W[a, z, beta(z)]`` per ``a``: agent 1 enumerated, 2 responds."""
        A, Z1, Z2, A1, A2 = self._shape5
        W5 = W.reshape(A, Z1, Z2, A1, A2).transpose(1, 3, 0, 2, 4)  # (Z1, A1, A, Z2, A2)
        G = W5[np.arange(Z1)[None, :], self._beta1].sum(axis=1)  # (NB1, A, Z2, A2)
        return G.max(axis=3).sum(axis=2).max(axis=0)
