"""Fixtures of the MARL tests: a random three-agent model with equal action sets."""

from __future__ import annotations

import numpy as np

from decpomdp.models import DecPOMDP
from decpomdp.models.joint import n_joint


def random_model(n_actions=(2, 2, 2), n_observations=(2, 3, 2), n_states=3, seed=0) -> DecPOMDP:
    """A random three-agent Dec-POMDP with observation-dependent realized rewards."""
    rng = np.random.default_rng(seed)
    A, Z = n_joint(n_actions), n_joint(n_observations)
    T = rng.dirichlet(np.ones(n_states), size=(A, n_states))
    O = rng.dirichlet(np.ones(Z), size=(A, n_states))
    R_obs = rng.normal(size=(A, n_states, n_states, Z))
    R = np.einsum("asy,ayz,asyz->as", T, O, R_obs)
    return DecPOMDP(n_actions=n_actions, n_observations=n_observations, T=T, O=O, R=R,
                    R_obs=R_obs, b0=rng.dirichlet(np.ones(n_states)), discount=0.9,
                    name="random-3")
