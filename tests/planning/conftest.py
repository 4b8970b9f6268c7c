"""Fixtures for the planner tests: a factory of tiny random Dec-POMDPs."""

from __future__ import annotations

import numpy as np
import pytest

from decpomdp.models import DecPOMDP


def _random_model(
    rng: np.random.Generator,
    n_states: int,
    n_actions: tuple[int, ...],
    n_observations: tuple[int, ...],
    discount: float = 0.9,
    sparsity: float = 0.3,
) -> DecPOMDP:
    """A random flat Dec-POMDP with some zero probabilities (so that clustering and pruning act)."""
    A = int(np.prod(n_actions))
    Z = int(np.prod(n_observations))

    def dist(shape):
        x = rng.random(shape) * (rng.random(shape) > sparsity)
        x[..., 0] += x.sum(axis=-1) == 0
        return x / x.sum(axis=-1, keepdims=True)

    return DecPOMDP(
        n_actions,
        n_observations,
        dist((A, n_states, n_states)),
        dist((A, n_states, Z)),
        rng.normal(size=(A, n_states)),
        dist((n_states,)),
        discount,
        name="random",
    )


@pytest.fixture(scope="session")
def random_model():
    """``random_model(rng, n_states, n_actions, n_observations, discount=0.9)``."""
    return _random_model
