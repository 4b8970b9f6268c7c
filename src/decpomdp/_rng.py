"""The one helper that turns ``rng: Generator | int | None`` into a Generator."""

from __future__ import annotations

import numpy as np

__all__ = ["RngLike", "resolve_rng", "spawn_seeds"]

RngLike = np.random.Generator | np.random.SeedSequence | int | None


def resolve_rng(rng: RngLike) -> np.random.Generator:
    """A PCG64 :class:`numpy.random.Generator` from a Generator, SeedSequence, int or None."""
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, np.random.SeedSequence):
        return np.random.Generator(np.random.PCG64(rng))
    if rng is None or isinstance(rng, (int, np.integer)):
        if rng is not None and int(rng) < 0:
            raise ValueError(f"seed must be a non-negative integer, got {rng}")
        return np.random.Generator(np.random.PCG64(rng))
    raise TypeError(f"rng must be a numpy Generator, SeedSequence, int or None, got {type(rng)}")


def spawn_seeds(
    seed: int | np.random.SeedSequence, n: int, start: int = 0
) -> list[np.random.SeedSequence]:
    """Independent child seeds ``start .. start + n - 1`` of ``seed`` (SPEC 6).

    Child ``i`` is ``SeedSequence(seed, spawn_key=(i,))`` whatever ``n`` and
    ``start`` are, so trial ``i`` can be rerun alone with the same stream.
    """
    root = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(int(seed))
    return [
        np.random.SeedSequence(root.entropy, spawn_key=(*root.spawn_key, i))
        for i in range(start, start + n)
    ]
