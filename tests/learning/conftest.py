"""Small models for the learner's tests: random TI models and fully observable chains."""

from __future__ import annotations

import numpy as np
import pytest

from decpomdp.models import DecPOMDP, TIDecPOMDP
from decpomdp.models.joint import n_joint


def _rows(rng, *shape):
    x = rng.random(shape) + 0.05
    return x / x.sum(axis=-1, keepdims=True)


def random_ti(seed=0, local_obs=False, exceptions=True, n_local=(2, 3, 2), n_actions=(2, 2, 3),
              n_obs=(2, 2, 2), product_b0=False):
    """A random three-agent TI model (local transitions; joint or local observations)."""
    rng = np.random.default_rng(seed)
    local_T = tuple(_rows(rng, a, x, x) for a, x in zip(n_actions, n_local))
    A, S, Z = n_joint(n_actions), n_joint(n_local), n_joint(n_obs)
    kw = {}
    if local_obs:
        kw["local_O"] = tuple(_rows(rng, a, x, z) for a, x, z in zip(n_actions, n_local, n_obs))
    else:
        kw["O"] = _rows(rng, A, S, Z)
    if exceptions:
        kw["exception_states"] = np.array([S - 1])
        kw["exception_T"] = _rows(rng, 1, A, S)
    if product_b0:
        b0 = np.ones(1)
        for x in n_local:
            b0 = np.kron(b0, _rows(rng, x))
    else:
        b0 = _rows(rng, S)
    return TIDecPOMDP(local_T=local_T, n_observations=n_obs, R=rng.normal(size=(A, S)) * 5,
                      b0=b0, discount=0.9, name=f"random-ti-{seed}", **kw)


def observable_chain(seed=0, S=3):
    """One agent with one action on a fully observed Markov chain: a fixed policy."""
    rng = np.random.default_rng(seed)
    T = _rows(rng, 1, S, S)
    O = np.eye(S)[None]
    R = rng.normal(size=(1, S))
    return DecPOMDP(n_actions=(1,), n_observations=(S,), T=T, O=O, R=R, b0=np.eye(S)[0],
                    discount=0.8, name="chain")


@pytest.fixture(scope="session")
def ti3():
    return random_ti(0)
