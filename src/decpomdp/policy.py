"""The one policy interface: every policy kind the library makes or reads implements it.

A decentralized joint policy is driven one episode at a time (POMDPs.jl's
vocabulary: a policy *acts*, it is told what it *observes*):

- :meth:`Policy.reset` starts an episode: every agent's internal state (its
  observation history, controller node or belief) returns to its start; a
  policy whose internal transitions are random (a stochastic finite-state
  controller) draws them from the Generator ``rng`` it is given there;
- :meth:`Policy.act` returns each agent's action, ``(n_agents,)`` int64, each
  chosen from that agent's own internal state only; ``u`` holds one uniform
  in ``[0, 1)`` per agent for stochastic policies (inverse-CDF draws, as in
  :func:`decpomdp.simulate.sample_index`); deterministic policies ignore it;
- :meth:`Policy.observe` hands agent ``k`` its own action ``actions[k]`` and
  observation ``observations[k]`` and the shared reward; an implementation
  must not let agent ``k``'s state depend on another agent's entries.

A *centralized* policy of a relaxation may read more than one agent's entries:
the centralized POMDP bound's policy uses the joint observation, and the MMDP's
policy sees the state itself. The latter announces it with a class attribute
``sees_state = True`` and a method ``see_state(state)``, which the simulator calls
with the current state before every :meth:`Policy.act`. Their scores bound, and are
not reachable by, any team whose agents see only their own observations.

The policy kinds (learned policies, policy trees, finite-state controllers,
MBDP policies, hand-written controllers) implement it in their own modules;
:func:`decpomdp.evaluation.evaluate` evaluates any of them with the one
simulator :mod:`decpomdp.simulate`.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Policy"]


@runtime_checkable
class Policy(Protocol):
    """A decentralized joint policy (see the module docstring for the contract)."""

    @property
    def n_agents(self) -> int:
        """Number of agents."""
        ...

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Start an episode: every agent back to its initial internal state.

        ``rng`` serves policies with random internal transitions; others ignore it.
        """
        ...

    def act(self, u: np.ndarray) -> np.ndarray:
        """``(n_agents,)`` individual actions; ``u``: ``(n_agents,)`` uniforms in ``[0, 1)``."""
        ...

    def observe(self, actions: np.ndarray, observations: np.ndarray, reward: float) -> None:
        """Agent ``k`` sees ``actions[k]``, ``observations[k]`` and the shared ``reward``."""
        ...
