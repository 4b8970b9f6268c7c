"""Joint indexing: the one place that converts between joint and individual indices.

Convention (MADP's, ``problems/example.dpomdp``): the last agent's index varies
fastest. The joint action ``(a^1, ..., a^n)`` has index
``((a^1 * |A^2|) + a^2) * |A^3| + ...``; joint observations and the joint states
of factored models use the same rule. Everything else in the library calls the
functions here instead of doing index arithmetic itself.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = [
    "joint_index",
    "joint_indices",
    "joint_components",
    "component_table",
    "n_joint",
    "agent_masks",
]


def n_joint(sizes: Sequence[int]) -> int:
    """Number of joint elements for individual sizes ``sizes``."""
    return int(np.prod(np.asarray(sizes, dtype=np.int64))) if len(sizes) else 1


def joint_index(components: Sequence[int], sizes: Sequence[int]) -> int:
    """Joint index of ``components`` (one per agent), last agent fastest."""
    return int(np.ravel_multi_index(tuple(int(c) for c in components), tuple(sizes)))


def joint_indices(components: np.ndarray, sizes: Sequence[int]) -> np.ndarray:
    """:func:`joint_index` of each row of ``components``: ``(R, n)`` -> ``(R,)`` int64."""
    components = np.asarray(components, dtype=np.int64)
    return np.ravel_multi_index(tuple(components.T), tuple(sizes)).astype(np.int64)


def joint_components(index: int, sizes: Sequence[int]) -> tuple[int, ...]:
    """Individual components of joint ``index``; inverse of :func:`joint_index`."""
    return tuple(int(c) for c in np.unravel_index(int(index), tuple(sizes)))


def component_table(sizes: Sequence[int]) -> np.ndarray:
    """Table of components of every joint index.

    Returns
    -------
    table : (n_joint, n_agents) int64
        ``table[j, k]`` is agent ``k``'s component of joint index ``j``.
    """
    sizes = tuple(int(s) for s in sizes)
    grids = np.unravel_index(np.arange(n_joint(sizes)), sizes)
    return np.stack(grids, axis=1).astype(np.int64)


def agent_masks(sizes: Sequence[int], agent: int) -> np.ndarray:
    """Boolean mask ``(|A^agent|, n_joint)``: ``mask[c, j]`` iff joint ``j`` has component ``c``."""
    table = component_table(sizes)
    return table[:, agent][None, :] == np.arange(sizes[agent])[:, None]
