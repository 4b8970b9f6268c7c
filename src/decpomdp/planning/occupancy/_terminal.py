"""The last two stages of the occupancy MDP as one Bayesian game over two-step policy trees.

With two stages to go, Bellman's equation over decision rules ([OM-Bellman] of
:mod:`decpomdp.planning.occupancy.search`),

    V*_{H-2}(eta) = max_{d_{H-2}} [ R(eta, d_{H-2})
                                    + gamma max_{d_{H-1}} R(P(eta, d_{H-2}), d_{H-1}) ],

needs no search over successors: the types of ``P(eta, d_{H-2})`` are (type, observation)
pairs before clustering, so the pair of decision rules is one map per agent from its type
``tau^k`` to a two-step policy tree ``(a^k, beta^k: z^k -> a'^k)``, and the joint payoff of
a joint type ``theta`` and a pair of trees is

    u(theta, (a, beta)) = sum_s eta(s, theta) R(s, a)
        + gamma sum_{s, s', z} eta(s, theta) T^a(s, s') O^a(s', z) R(s', beta(z)),

with ``beta(z) = (beta^1(z^1), beta^2(z^2))``. ``V*_{H-2}(eta)`` is the value of the best
policy of this one collaborative Bayesian game (two agents; its actions are the
``|A^k|^{1 + |Z^k|}`` trees), which replaces enumerating the stage-``H-2`` decision rules
one at a time and solving each successor's last-stage game.
"""

from __future__ import annotations

import itertools

import numpy as np

from decpomdp.models import DecPOMDP

__all__ = ["TwoStageGame", "two_stage_size"]


def two_stage_size(model: DecPOMDP, sizes: tuple[int, ...]) -> int:
    """Entries of the two-stage game's payoff table: joint types times joint trees."""
    entries = 1
    for n, a, z in zip(sizes, model.n_actions, model.n_observations):
        entries *= int(n) * int(a) ** (1 + int(z))
    return entries


class TwoStageGame:
    """The payoffs of the two-stage game of a two-agent model (module docstring).

    Built once per model: the kernel
    ``K[s, (a, z, a')] = sum_s' T^a(s, s') O^a(s', z) R(s', a')``, so that the second stage's
    expected reward of every joint type, first joint action, joint observation and second
    joint action is one product ``eta(theta, .) @ K``, and per agent the one-hot table
    ``E^k[b, (z, a')] = 1[beta_b(z) = a']`` of its maps ``beta_b: z^k -> a^k`` (all
    ``|B^k| = |A^k| ** |Z^k|`` of them, lexicographic in ``rules[k]``), so that summing over
    the joint observation with both maps applied is ``E^1 W (E^2)^T``.

    Parameters
    ----------
    model : flat two-agent Dec-POMDP.
    gamma : discount.
    """

    def __init__(self, model: DecPOMDP, gamma: float):
        self.m, self.gamma = model, float(gamma)
        A, Z, S = model.n_joint_actions, model.n_joint_observations, model.n_states
        K = np.einsum("asy,ayz,by->sazb", model.T, model.O, model.R)
        (A1, A2), (Z1, Z2) = model.n_actions, model.n_observations
        # columns ordered (a1, a2, z1, a'1, z2, a'2): a state's row times the kernel is then
        # already in the layout the maps' sums (E^1 W (E^2)^T) read, with no copy
        K = K.reshape(S, A1, A2, Z1, Z2, A1, A2).transpose(0, 1, 2, 3, 5, 4, 6)
        self.kernel = np.ascontiguousarray(K.reshape(S, A * Z * A))
        self.rules = [
            np.array(list(itertools.product(range(a), repeat=z)), dtype=np.int64).reshape(-1, z)
            for a, z in zip(model.n_actions, model.n_observations)
        ]
        self.onehot = []
        for (a, z), rules in zip(zip(model.n_actions, model.n_observations), self.rules):
            E = np.zeros((rules.shape[0], z, a))
            for obs in range(z):
                E[np.arange(rules.shape[0]), obs, rules[:, obs]] = 1.0
            self.onehot.append(E.reshape(rules.shape[0], z * a))

    @property
    def trees(self) -> tuple[int, ...]:
        """Trees per agent, ``|A^k| |B^k|``: agent ``k``'s tree ``m = a |B^k| + b`` takes
        ``a`` and then ``rules[k][b]``."""
        return tuple(int(a) * r.shape[0] for a, r in zip(self.m.n_actions, self.rules))

    def payoffs(self, P: np.ndarray) -> np.ndarray:
        """``u(theta, (a, beta))`` for the occupancy state ``P (n_1, n_2, S)`` at ``H - 2``.

        Returns ``(n_1 n_2, M_1 M_2)`` float64, joint types and joint trees indexed last
        agent fastest, as :class:`~decpomdp.planning.bayes.game.BGEnumerator` expects.
        """
        m = self.m
        (A1, A2), (Z1, Z2) = m.n_actions, m.n_observations
        E1, E2 = self.onehot
        NB1, NB2 = E1.shape[0], E2.shape[0]
        flat = P.reshape(-1, m.n_states)
        n_types = flat.shape[0]
        reward = (flat @ m.R.T).reshape(n_types, A1, A2)  # sum_s eta(s, theta) R(s, a)
        # W[theta, a1, a2, (z1, a'1), (z2, a'2)]: the second stage's expected reward
        W = (flat @ self.kernel).reshape(n_types, A1, A2, Z1 * A1, Z2 * A2)
        # U[theta, a1, b1, a2, b2], written through a view in the (a1, a2, b1, b2) order that
        # the products give: sum_z W[..., beta1(z1), beta2(z2)], then scaled and shifted
        U = np.empty((n_types, A1, NB1, A2, NB2))
        G = U.transpose(0, 1, 3, 2, 4)
        np.matmul(np.matmul(E1, W), E2.T, out=G)
        G *= self.gamma
        G += reward[:, :, :, None, None]
        return U.reshape(n_types, -1)
