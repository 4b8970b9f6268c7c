"""The ``.dpomdp`` writer (SPEC 2): a model -> text that reads back to the same arrays."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from decpomdp._atomic import atomic_write_bytes
from decpomdp.errors import ModelError
from decpomdp.io._source import is_name
from decpomdp.models import DecPOMDP, TIDecPOMDP
from decpomdp.models.decpomdp import default_names

__all__ = ["format_dpomdp", "write_dpomdp"]

_NOT_IN_NAMES = re.compile(r"[^A-Za-z0-9_\-]+")


def _writable_names(names: tuple[str, ...], prefix: str) -> tuple[str, ...] | None:
    """Names to write, or ``None`` to write a count (default names, or clashing once sanitised).

    A name that is not an identifier is sanitised: each run of other characters
    becomes ``_`` (``"(0,0) (2,2)"`` -> ``"s0_0_2_2"``, the prefix added where
    the name would start with a digit or ``-``).
    """
    if tuple(names) == default_names(prefix, len(names)):
        return None
    out = []
    for name in names:
        if not is_name(name):
            name = _NOT_IN_NAMES.sub("_", str(name)).strip("_")
            if not is_name(name):
                name = prefix + name
        out.append(name)
    return tuple(out) if len(set(out)) == len(out) else None


def _fmt(values) -> str:
    # float.__repr__ is the shortest text that reads back to the same double
    return " ".join("0" if v == 0 else repr(v) for v in np.asarray(values, dtype=float).tolist())


def _write_table(out: list[str], key: str, arr: np.ndarray) -> None:
    """Entries ``key: i : j : k : v`` for the non-zeros of a probability table (A, S, X).

    Rows with more than half their entries non-zero are written as rows.
    """
    nonzero = arr != 0
    dense = nonzero.sum(axis=-1) * 2 > arr.shape[-1]
    for a, s in zip(*np.nonzero(dense)):
        out.append(f"{key}: {a} : {s} :\n{_fmt(arr[a, s])}")
    sparse = nonzero & ~dense[..., None]
    idx = np.nonzero(sparse)
    for a, s, x, v in zip(*(i.tolist() for i in idx), arr[idx].tolist()):
        out.append(f"{key}: {a} : {s} : {x} : {v!r}")


def _write_rewards(out: list[str], model: DecPOMDP) -> None:
    """Reward entries at the model's detail: ``R``, by end state, or by end state and observation.

    Axes on which the table is constant (the joint action, the start state) are
    written as ``*`` so that end-state rewards such as fireFighting's stay small.
    """
    if model.R_obs is not None:
        arr, tail = model.R_obs, 2
    elif model.R_next is not None:
        arr, tail = model.R_next, 1
    else:
        arr, tail = model.R, 0
    if not np.all(np.isfinite(arr)):
        raise ModelError("cannot write non-finite rewards")
    any_a = bool(np.all(arr == arr[:1]))
    any_s = bool(np.all(arr == arr[:, :1]))
    sub = arr[:1] if any_a else arr
    sub = sub[:, :1] if any_s else sub

    def label(a: int, s: int) -> str:
        return f"{'*' if any_a else a} : {'*' if any_s else s}"

    if tail == 0:
        for (a, s), v in zip(np.argwhere(sub != 0).tolist(), sub[sub != 0].tolist()):
            out.append(f"R: {label(a, s)} : * : * : {v!r}")
        return
    if tail == 1:
        for (a, s, y), v in zip(np.argwhere(sub != 0).tolist(), sub[sub != 0].tolist()):
            out.append(f"R: {label(a, s)} : {y} : * : {v!r}")
        # an explicit end state, so that the reader keeps R_next even if it is all zero
        out.append(f"R: 0 : 0 : 0 : * : {float(arr[0, 0, 0])!r}")
        return
    rows = np.any(sub != 0, axis=-1)
    for a, s, y in np.argwhere(rows).tolist():
        out.append(f"R: {label(a, s)} : {y} :\n{_fmt(sub[a, s, y])}")
    # an explicit observation, so that the reader keeps R_obs even where rows are constant
    out.append(f"R: 0 : 0 : 0 : 0 : {float(arr[0, 0, 0, 0])!r}")


def format_dpomdp(model: DecPOMDP | TIDecPOMDP) -> str:
    """The ``.dpomdp`` text of ``model`` (a TI model is written flat, via ``flatten()``).

    Probabilities and rewards are written with ``repr`` (the shortest decimal
    that reads back to the same double), entries by index, zeros left out.
    Rewards are written in the model's most detailed form (``R_obs``, else
    ``R_next``, else ``R``); reading recomputes ``R`` from it, which gives the
    model's ``R`` back when that was its expectation (:func:`expected_reward`).
    Names are kept where they are valid identifiers (others are sanitised:
    characters outside letters, digits, ``-`` and ``_`` become ``_``).
    """
    model = model.flatten()
    for what in ("T", "O", "b0"):
        if not np.all(np.isfinite(getattr(model, what))):
            raise ModelError(f"cannot write a model whose {what} is not finite")
    out = [f"# {model.name}: written by decpomdp.io.write_dpomdp"]
    out.append(f"agents: {model.n_agents}")
    out.append(f"discount: {float(model.discount)!r}")
    out.append("values: reward")
    states = _writable_names(model.state_names, "s")
    out.append(f"states: {' '.join(states) if states else model.n_states}")
    out.append(f"start:\n{_fmt(model.b0)}")
    for key, names, counts, prefix in (
        ("actions", model.action_names, model.n_actions, "a"),
        ("observations", model.observation_names, model.n_observations, "o"),
    ):
        out.append(f"{key}:")
        for agent_names, count in zip(names, counts):
            written = _writable_names(agent_names, prefix)
            out.append(" ".join(written) if written else str(count))
    _write_table(out, "T", model.T)
    # O entries are "O: a : s' : z : p": the joint observation goes in the third field
    _write_table(out, "O", model.O)
    _write_rewards(out, model)
    out.append("")
    return "\n".join(out)


def write_dpomdp(model: DecPOMDP | TIDecPOMDP, path: str | os.PathLike) -> None:
    """Write ``model`` to ``path`` as ``.dpomdp`` (gzip-compressed if the path ends in ``.gz``).

    The file reads back (:func:`read_dpomdp`) to the same arrays. It is written
    atomically: to a temporary file in the same directory, then renamed over
    ``path``, so a reader never sees half a file.
    """
    where = Path(os.fspath(path))
    data = format_dpomdp(model).encode("ascii")
    if where.name.endswith(".gz"):
        import gzip

        data = gzip.compress(data, mtime=0)
    atomic_write_bytes(where, data)
