"""The one place where a step of a model is sampled (SPEC 1, SPEC 4.2).

Every draw is an inverse-CDF lookup of a given uniform ``u`` in ``[0, 1)``
(:func:`sample_index`): the first index ``i`` with ``u < p[0] + ... + p[i]``;
when rounding leaves the cumulative sum below ``u`` the last index of positive
probability is taken, so a zero-probability outcome is never drawn.

A step from state ``s`` under joint action ``a`` consumes two uniforms:
``u_y`` for the next state ``y ~ T[a, s, .]`` and ``u_z`` for the joint
observation ``z ~ O[a, y, .]``; the agents receive the realized reward
``reward[a, s, y, z]`` of that outcome (``reward`` as built by
:func:`realized_reward_table`). The learner, the evaluation of every policy
kind, the environments and the planners' Monte Carlo checks call this module,
so that a seeded environment replays a learning trial.
"""

from __future__ import annotations

import numpy as np

__all__ = ["sample_index", "sample_start", "step", "realized_reward_table"]


def sample_index(p: np.ndarray, u: float) -> int:
    """Inverse CDF of ``p`` at ``u``: first ``i`` with ``u < cumsum(p)[i]``, else the last p > 0."""
    i = int(np.searchsorted(np.cumsum(p), u, side="right"))
    if i >= len(p):
        i = int(np.flatnonzero(p > 0.0)[-1])
    return i


def sample_start(b0: np.ndarray, u: float) -> int:
    """A start state ``s ~ b0`` from the uniform ``u``."""
    return sample_index(b0, u)


def realized_reward_table(model) -> np.ndarray:
    """The reward of each outcome, ``(A, S, S, Z or 1)``: ``R_obs``, else ``R_next``, else ``R``.

    The last axis has length 1 when the reward does not depend on the
    observation; a model without outcome rewards repeats ``R[a, s]``.
    """
    flat = model.flatten() if hasattr(model, "flatten") else model
    if getattr(flat, "R_obs", None) is not None:
        return np.asarray(flat.R_obs)
    return np.asarray(flat.realized_reward())[:, :, :, None]


def step(
    T: np.ndarray, O: np.ndarray, reward: np.ndarray, s: int, a: int, u_y: float, u_z: float
) -> tuple[int, int, float]:
    """One step: ``y ~ T[a, s, .]``, ``z ~ O[a, y, .]``, the realized reward ``r``.

    Parameters
    ----------
    T : (A, S, S) transitions. O : (A, S, Z) joint observations given the new state.
    reward : (A, S, S, Z or 1) realized rewards (:func:`realized_reward_table`).
    s, a : state and joint action. u_y, u_z : the step's two uniforms.

    Returns
    -------
    (y, z, r) : next state, joint observation index, realized shared reward.
    """
    y = sample_index(T[a, s], u_y)
    z = sample_index(O[a, y], u_z)
    r = float(reward[a, s, y, z if reward.shape[3] > 1 else 0])
    return y, z, r
