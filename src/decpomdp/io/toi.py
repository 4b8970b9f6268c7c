"""MADP's transition-and-observation-independent set ``NAME.toi-dpomdp`` (SPEC 2).

The set is a group of files next to each other:

- ``NAME.toi-dpomdp.base``: line 1 the number of agents ``n``, line 2 the discount;
- ``NAME.toi-dpomdp.agentK`` (``K = 0 .. n-1``): a one-agent ``.dpomdp`` file,
  agent K's local model (local ``T``, ``O``, start distribution and,
  optionally, local rewards);
- ``NAME.toi-dpomdp.rewards``: lines ``x_0 .. x_{n-1} a_0 .. a_{n-1} r``, the
  joint reward at those local states and actions; entries not listed are 0
  (a missing file means no joint reward, as in MADP). The agents' own local
  rewards are added: ``R[a, x] = rewards[x, a] + sum_k R_k[a^k, x^k]``.

``interactionStates`` / ``interactionReward`` are planner hints and are not
read. The model stays factored (:class:`TIDecPOMDP`): twoCorridors_2 has 6561
joint states, and its flat ``T`` would take 3 GB. Local rewards that depend on
the end state enter ``R`` as their expectation (the TI model keeps no
``(A, S, S)`` table for them).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from decpomdp.errors import ModelError, ParseError
from decpomdp.io._source import (
    content_lines,
    decode,
    is_index,
    parse_number,
    read_bytes,
    token_columns,
)
from decpomdp.io.dpomdp import _parse, model_name
from decpomdp.models import TIDecPOMDP
from decpomdp.models.joint import component_table, joint_index
from decpomdp.models.ti import kron_all

__all__ = ["read_toi_dpomdp", "toi_stem"]

_MEMBERS = (".base", ".rewards", ".interactionStates", ".interactionReward")
#: More agents than this is surely a corrupt ``.base`` (the joint model could not be built).
MAX_AGENTS = 64


def toi_stem(path: str | os.PathLike) -> str:
    """``NAME.toi-dpomdp`` for the set's name or any of its member files."""
    text = os.fspath(path)
    for suffix in _MEMBERS:
        if text.endswith(".toi-dpomdp" + suffix):
            return text[: -len(suffix)]
    head, dot, tail = text.rpartition(".agent")
    if dot and head.endswith(".toi-dpomdp") and tail.isdigit():
        return head
    return text


def _content(path: str) -> list[tuple[int, str]]:
    """(line number, text) of the lines of a member file that are not blank or comments."""
    lines = content_lines(decode(read_bytes(path), path))
    return [(i + 1, t) for i, t in enumerate(lines) if t and not t.isspace()]


def _read_base(path: str) -> tuple[int, float]:
    lines = _content(path)
    if len(lines) < 2:
        line = lines[-1][0] + 1 if lines else 1
        what = "the discount (line 2)" if lines else "the number of agents (line 1)"
        raise ParseError(f"expected {what}, found the end of the file", path, line)
    (l1, t1), (l2, t2) = lines[0], lines[1]
    tokens = token_columns(t1, 1)
    if len(tokens) != 1 or not is_index(tokens[0][0]) or not 1 <= int(tokens[0][0]) <= MAX_AGENTS:
        column = tokens[0][1] if tokens else 1
        raise ParseError(
            f"expected the number of agents (1..{MAX_AGENTS}) alone on the first line",
            path,
            l1,
            column,
        )
    tokens2 = token_columns(t2, 1)
    discount = parse_number(tokens2[0][0]) if len(tokens2) == 1 else None
    if discount is None:
        raise ParseError("expected the discount alone on the second line", path, l2, tokens2[0][1])
    if len(lines) > 2:
        line, text = lines[2]
        raise ParseError(
            "unexpected content after the discount (the file has two lines)",
            path,
            line,
            len(text) - len(text.lstrip()) + 1,
        )
    return int(tokens[0][0]), discount


def _read_rewards(
    path: str, n_local_states: tuple[int, ...], n_actions: tuple[int, ...]
) -> np.ndarray:
    """The joint reward table ``(n_joint_actions, n_states)`` of a ``.rewards`` file."""
    n = len(n_actions)
    R = np.zeros((int(np.prod(n_actions)), int(np.prod(n_local_states))))
    if not os.path.exists(path):
        return R
    for line, text in _content(path):
        tokens = token_columns(text, 1)
        if len(tokens) != 2 * n + 1:
            column = tokens[2 * n + 1][1] if len(tokens) > 2 * n + 1 else len(text) + 1
            raise ParseError(
                f"expected {n} local states, {n} actions and a reward ({2 * n + 1} numbers), "
                f"found {len(tokens)}",
                path,
                line,
                column,
            )
        parts = []
        for i, (token, column) in enumerate(tokens[:-1]):
            k, is_state = i % n, i < n
            size = n_local_states[k] if is_state else n_actions[k]
            what = f"local state of agent {k}" if is_state else f"action of agent {k}"
            if not is_index(token):
                raise ParseError(
                    f"expected the {what} (an index), found '{token}'", path, line, column
                )
            if int(token) >= size:
                raise ParseError(
                    f"{what} {token} is out of range (agent {k} has {size})", path, line, column
                )
            parts.append(int(token))
        reward = parse_number(tokens[-1][0])
        if reward is None:
            raise ParseError(
                f"expected a reward, found '{tokens[-1][0]}'", path, line, tokens[-1][1]
            )
        x = joint_index(parts[:n], n_local_states)
        a = joint_index(parts[n:], n_actions)
        R[a, x] = reward  # a later line for the same entry overrides, as in .dpomdp
    return R


def read_toi_dpomdp(path: str | os.PathLike, validate: bool = True) -> TIDecPOMDP:
    """Read a ``NAME.toi-dpomdp`` set into a factored :class:`TIDecPOMDP` (never flattened).

    Args:
        path: ``NAME.toi-dpomdp`` (the files are ``NAME.toi-dpomdp.base``, ``.agentK``,
            ``.rewards``); the path of any member file is accepted too.
        validate: check the model's distributions.

    Returns:
        ``TIDecPOMDP`` with ``local_T[k]`` (A^k, X^k, X^k), ``local_O[k]`` (A^k, X^k, Z^k),
        ``R`` (A, S) the joint reward plus the agents' local rewards, and ``b0`` the
        product of the local start distributions (last agent fastest).

    Raises:
        ParseError: a member file is malformed or missing (the error names it).
        ModelError: the set parses but is not a valid model.
    """
    stem = toi_stem(path)
    n_agents, discount = _read_base(stem + ".base")
    agents = []
    for k in range(n_agents):
        member = f"{stem}.agent{k}"
        text = decode(read_bytes(member), member)
        try:
            parsed = _parse(text, member, validate)
        except MemoryError:
            raise ParseError("not enough memory for the sizes this file declares", member) from None
        if len(parsed.n_actions) != 1:
            raise ParseError(
                "an agent file holds one agent's local model, found "
                f"'agents: {len(parsed.n_actions)}'",
                member,
                parsed.header_lines["agents"],
            )
        agents.append(parsed)
    n_local = tuple(p.T.shape[1] for p in agents)
    n_actions = tuple(p.n_actions[0] for p in agents)
    A, S = int(np.prod(n_actions)), int(np.prod(n_local))
    if A * S > 2**27:
        raise ParseError(f"model too large: R would have {A * S:,} entries", stem + ".base", 1)
    R = _read_rewards(stem + ".rewards", n_local, n_actions)
    a_table, x_table = component_table(n_actions), component_table(n_local)
    for k, p in enumerate(agents):
        if np.any(p.R):
            R += p.R[a_table[:, k][:, None], x_table[:, k][None, :]]
    try:
        return TIDecPOMDP(
            local_T=tuple(p.T for p in agents),
            n_observations=tuple(p.n_observations[0] for p in agents),
            R=R,
            b0=kron_all([p.b0 for p in agents]),
            discount=discount,
            local_O=tuple(p.O for p in agents),
            local_state_names=tuple(
                p.state_names or tuple(f"x{i}" for i in range(p.T.shape[1])) for p in agents
            ),
            action_names=tuple(p.action_names[0] for p in agents),
            observation_names=tuple(p.observation_names[0] for p in agents),
            name=model_name(Path(stem)),
            validate=validate,
        )
    except ModelError as e:
        raise ModelError(f"{stem}: {e}") from e
