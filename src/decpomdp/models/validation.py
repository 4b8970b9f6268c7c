"""Validation of model arrays, with errors that name the offending entry."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["ModelError", "ATOL", "check_shape", "check_finite", "check_distributions"]

#: Tolerance on the sum of a probability row (``.dpomdp`` files carry 4-6 decimals).
ATOL = 1e-6


from decpomdp.errors import ModelError  # noqa: E402  (re-exported here)


def check_shape(name: str, array: np.ndarray, shape: tuple[int, ...]) -> None:
    """Raise :class:`ModelError` unless ``array.shape == shape``."""
    if array.shape != shape:
        raise ModelError(f"{name} has shape {array.shape}, expected {shape}")


def check_finite(name: str, array: np.ndarray, axes: Sequence[str]) -> None:
    """Raise :class:`ModelError` naming the first non-finite entry of ``array``."""
    bad = np.argwhere(~np.isfinite(array))
    if len(bad):
        where = ", ".join(f"{ax}={int(i)}" for ax, i in zip(axes, bad[0]))
        raise ModelError(
            f"{name}[{where}] is {float(array[tuple(bad[0])])}, expected a finite number"
        )


def check_distributions(
    name: str,
    array: np.ndarray,
    axes: Sequence[str],
    labels: Sequence[Sequence[str]] | None = None,
    atol: float = ATOL,
) -> None:
    """Check that every row of ``array`` over its last axis is a probability distribution.

    ``axes`` names the leading axes (for example ``("a", "s")`` for ``T``) and
    ``labels[i][j]``, when given, is the name of index ``j`` on leading axis ``i``.
    The error names the first offending row, its sum or its negative entry.
    """

    def where(index: Sequence[int]) -> str:
        parts = []
        for i, (ax, j) in enumerate(zip(axes, index)):
            label = labels[i][int(j)] if labels is not None and labels[i] is not None else None
            parts.append(f"{ax}={int(j)}" + (f" ({label})" if label and label != str(j) else ""))
        return ", ".join(parts)

    check_finite(name, array, [*axes, "next"])
    negative = np.argwhere(array < 0)
    if len(negative):
        idx = tuple(int(i) for i in negative[0])
        raise ModelError(
            f"{name}[{where(idx[:-1])}] has a negative probability "
            f"{float(array[idx]):.10g} at index {idx[-1]}"
        )
    sums = array.sum(axis=-1)
    off = np.argwhere(np.abs(sums - 1.0) > atol)
    if len(off):
        idx = tuple(int(i) for i in off[0])
        raise ModelError(
            f"{name}[{where(idx)}] sums to {float(sums[idx]):.10g}, expected 1 (within {atol:g})"
        )
