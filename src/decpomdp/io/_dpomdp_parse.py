"""The ``.dpomdp`` parser (SPEC 2): text -> the arrays and names a file declares.

One pass over the lines: the header (:class:`~decpomdp.io._dpomdp_header.HeaderReader`,
above the line reader of :mod:`decpomdp.io._dpomdp_lines`), then the ``T:``, ``O:``
and ``R:`` entries, read here: each field resolved to indices (a name, an index,
``*`` or, for joint actions and observations, one component per agent with its
wildcards expanded) and the values written into the tables (the rewards into
:class:`~decpomdp.io._dpomdp_rewards.RewardTable`). Malformed input raises
:class:`~decpomdp.errors.ParseError` with file, line and column; the public entry
points are in :mod:`decpomdp.io.dpomdp`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from decpomdp.errors import ParseError
from decpomdp.io._dpomdp_header import HEADER, ORDER, HeaderReader, list_names
from decpomdp.io._dpomdp_lines import ENTRY, KEY, SKIP
from decpomdp.io._dpomdp_rewards import FULL, Index, RewardTable
from decpomdp.io._source import is_index, is_name, token_columns
from decpomdp.models.decpomdp import default_names
from decpomdp.models.joint import component_table, joint_index

__all__ = ["parse_text"]

_USAGE = {
    "T": "'T: <a> : <s> : <s'> : <p>', or 'T: <a> : <s> :' and a row, or 'T: <a> :' and a matrix",
    "O": "'O: <a> : <s'> : <z> : <p>', or 'O: <a> : <s'> :' and a row, or 'O: <a> :' and a matrix",
    "R": "'R: <a> : <s> : <s'> : <z> : <r>', or 'R: <a> : <s> : <s'> :' and a row, or "
    "'R: <a> : <s> :' and a matrix",
}


@dataclass
class _Parsed:
    """What a ``.dpomdp`` file says, before it becomes a model."""

    n_actions: tuple[int, ...]
    n_observations: tuple[int, ...]
    T: np.ndarray
    O: np.ndarray
    R: np.ndarray
    R_next: np.ndarray | None
    R_obs: np.ndarray | None
    b0: np.ndarray
    discount: float
    state_names: tuple[str, ...]
    action_names: tuple[tuple[str, ...], ...]
    observation_names: tuple[tuple[str, ...], ...]
    header_lines: dict[str, int]


def _column_of(start: int, fields: list[str], i: int) -> int:
    """1-based column of ``fields[i]`` (fields are the text after ``start`` split on ':')."""
    return start + 1 + sum(len(f) + 1 for f in fields[:i])


class _Parser(HeaderReader):
    """One pass over the lines of a file: the header, then the entries."""

    def __init__(self, text: str, path: str, validate: bool, max_entries: int):
        super().__init__(text, path, validate, max_entries)
        # each distinct field text is resolved once (entries repeat their fields)
        self.ja_cache: dict[str, Index] = {}
        self.jo_cache: dict[str, Index] = {}
        self.state_cache: dict[str, Index] = {}
        self.tables: dict[tuple[int, ...], np.ndarray] = {}

    # -- element references ------------------------------------------------
    def resolve_state(self, field: str, line: int, column: int) -> Index:
        tokens = token_columns(field, column)
        if not tokens:
            raise self.error("expected a state (name, index or '*') before ':'", line, column)
        if len(tokens) > 1:
            raise self.error(
                f"expected one state, found '{tokens[1][0]}' after '{tokens[0][0]}'",
                line,
                tokens[1][1],
            )
        token, column = tokens[0]
        return FULL if token == "*" else self.state_token(token, line, column)

    def table(self, sizes: tuple[int, ...]) -> np.ndarray:
        if sizes not in self.tables:
            self.tables[sizes] = component_table(sizes)
        return self.tables[sizes]

    def resolve_joint(self, field: str, line: int, column: int, what: str) -> Index:
        """A joint action or observation: a joint index, ``*``, or one component per agent."""
        if what == "action":
            sizes, names, index = self.n_actions, self.action_names, self.action_index
        else:
            sizes, names, index = (
                self.n_observations,
                self.observation_names,
                self.observation_index,
            )
        n, total = self.n_agents, math.prod(sizes)
        tokens = token_columns(field, column)
        if not tokens:
            raise self.error(f"expected a joint {what} before ':'", line, column)
        if len(tokens) == 1 and n > 1:
            token, column = tokens[0]
            if token == "*":
                return FULL
            if is_index(token):
                j = int(token)
                if j < total:
                    return j
                return self.skip_or_fail(
                    f"joint {what} index {j} is out of range (there are {total} joint {what}s)",
                    line,
                    column,
                )
            raise self.error(
                f"expected a joint {what}: an index, '*', or one {what} per agent "
                f"({n} agents), found '{token}'",
                line,
                column,
            )
        if len(tokens) != n:
            column = tokens[n][1] if len(tokens) > n else tokens[-1][1]
            raise self.error(
                f"expected one {what} per agent ({n} agents), found {len(tokens)}", line, column
            )
        components: list[int | None] = []
        for k, (token, column) in enumerate(tokens):
            if token == "*":
                components.append(None)
            elif is_index(token):
                c = int(token)
                if c >= sizes[k]:
                    return self.skip_or_fail(
                        f"{what} index {c} of agent {k} is out of range (agent {k} has "
                        f"{sizes[k]} {what}s)",
                        line,
                        column,
                    )
                components.append(c)
            elif token in index[k]:
                components.append(index[k][token])
            elif not is_name(token):
                raise self.error(
                    f"expected {what} of agent {k} (name, index or '*'), found '{token}'",
                    line,
                    column,
                )
            else:
                listing = list_names(names[k], sizes[k], f"agent {k}'s {what}s")
                raise self.error(f"unknown {what} '{token}' of agent {k} ({listing})", line, column)
        if all(c is None for c in components):
            return FULL
        if all(c is not None for c in components):
            return joint_index([c for c in components if c is not None], sizes)
        table = self.table(tuple(sizes))
        mask = np.ones(total, dtype=bool)
        for k, comp in enumerate(components):
            if comp is not None:
                mask &= table[:, k] == comp
        return np.flatnonzero(mask)

    # -- entries ---------------------------------------------------------------
    def parse_body(self) -> None:
        A, S, Z = self.A, self.S, self.Z
        self.T = np.zeros((A, S, S))
        self.O = np.zeros((A, S, Z))
        self.rewards = RewardTable(A, S, Z, self.max_entries, self.error)
        while (got := self.next_line()) is not None:
            line, text = got
            if len(text) > 1 and text[1] == ":" and text[0] in "TOR":
                kind, start = text[0], 2
            else:
                m = ENTRY.match(text)
                if m is None:
                    raise self.not_an_entry(line, text)
                kind, start = m.group(1), m.end()
            fields = text[start:].split(":")
            if kind == "T":
                self.entry_T(line, text, start, fields)
            elif kind == "O":
                self.entry_O(line, text, start, fields)
            else:
                self.entry_R(line, text, start, fields)

    def not_an_entry(self, line: int, text: str) -> ParseError:
        """The error for a line where an entry should start."""
        m = KEY.match(text)
        column = self.first_column(text)
        if m is not None and m.group(1) in HEADER:
            key = m.group(1)
            if key in self.seen:
                return self.error(
                    f"duplicate '{key}:' (first given on line {self.seen[key]})", line, column
                )
            return self.error(
                f"'{key}:' must come before the T/O/R entries; {ORDER}", line, column
            )
        return self.error(
            f"expected an entry 'T:', 'O:' or 'R:', found '{text.split()[0]}'", line, column
        )

    def ja(self, fields: list[str], i: int, line: int, start: int) -> Index:
        field = fields[i]
        r = self.ja_cache.get(field)
        if r is None:
            r = self.resolve_joint(field, line, _column_of(start, fields, i), "action")
            self.ja_cache[field] = r
        return r

    def jo(self, fields: list[str], i: int, line: int, start: int) -> Index:
        field = fields[i]
        r = self.jo_cache.get(field)
        if r is None:
            r = self.resolve_joint(field, line, _column_of(start, fields, i), "observation")
            self.jo_cache[field] = r
        return r

    def state(self, fields: list[str], i: int, line: int, start: int) -> Index:
        field = fields[i]
        r = self.state_cache.get(field)
        if r is None:
            r = self.resolve_state(field, line, _column_of(start, fields, i))
            self.state_cache[field] = r
        return r

    def value(self, fields: list[str], i: int, line: int, start: int, what: str) -> float:
        field = fields[i]
        token = field.strip()
        v = self.numbers.get(token)
        if v is not None:
            return v
        column = _column_of(start, fields, i)
        tokens = token_columns(field, column)
        if not tokens:
            raise self.error(f"expected {what} after ':'", line, column + len(field))
        if len(tokens) > 1:
            raise self.error(
                f"expected one number ({what}) after ':', found '{tokens[1][0]}' after it",
                line,
                tokens[1][1],
            )
        return self.number(tokens[0][0], line, tokens[0][1], what)

    def form_error(self, line: int, text: str, start: int, fields: list[str], kind: str):
        """A T/O/R entry with the wrong number of ':' fields."""
        usage = _USAGE[kind]
        n = 5 if kind == "R" else 4
        if len(fields) > n:
            column = _column_of(start, fields, n) - 1
            raise self.error(f"too many ':' in this entry; expected {usage}", line, column)
        raise self.error(f"expected {usage}", line, len(text.rstrip()) + 1)

    @staticmethod
    def blank(field: str) -> bool:
        return not field or field.isspace()

    def entry_T(self, line: int, text: str, start: int, fields: list[str]) -> None:
        n = len(fields)
        if n == 4:
            # the bulk of big files: look the fields up in the caches directly (resolving
            # only on a miss), as a method call per field costs as much as the rest
            states = self.state_cache
            a = self.ja_cache.get(fields[0])
            if a is None:
                a = self.ja(fields, 0, line, start)
            s = states.get(fields[1])
            if s is None:
                s = self.state(fields, 1, line, start)
            y = states.get(fields[2])
            if y is None:
                y = self.state(fields, 2, line, start)
            p = self.numbers.get(fields[3].strip())
            if p is None:
                p = self.value(fields, 3, line, start, "a probability")
            if a is SKIP or s is SKIP or y is SKIP:
                return
            self.T[a, s, y] = p
        elif n == 3 and self.blank(fields[2]):
            a = self.ja(fields, 0, line, start)
            s = self.state(fields, 1, line, start)
            row = self.row(self.S, "a row of T", line, uniform=True)
            if a is not SKIP and s is not SKIP:
                self.T[a, s, :] = row
        elif n == 1 or (n == 2 and self.blank(fields[1])):
            a = self.ja(fields, 0, line, start)
            M = self.matrix(self.S, self.S, "the matrix of T", line, ("uniform", "identity"))
            if a is not SKIP:
                self.T[a] = M
        else:
            self.form_error(line, text, start, fields, "T")

    def entry_O(self, line: int, text: str, start: int, fields: list[str]) -> None:
        n = len(fields)
        if n == 4:
            a = self.ja(fields, 0, line, start)
            y = self.state(fields, 1, line, start)
            z = self.jo(fields, 2, line, start)
            p = self.value(fields, 3, line, start, "a probability")
            if a is SKIP or y is SKIP or z is SKIP:
                return
            if isinstance(a, np.ndarray) and isinstance(z, np.ndarray):
                for ai in a:  # two index arrays would pair up, not cross
                    self.O[ai, y, z] = p
            else:
                self.O[a, y, z] = p
        elif n == 3 and self.blank(fields[2]):
            a = self.ja(fields, 0, line, start)
            y = self.state(fields, 1, line, start)
            row = self.row(self.Z, "a row of O (one number per joint observation)", line, True)
            if a is not SKIP and y is not SKIP:
                self.O[a, y, :] = row
        elif n == 1 or (n == 2 and self.blank(fields[1])):
            a = self.ja(fields, 0, line, start)
            M = self.matrix(self.S, self.Z, "the matrix of O", line, ("uniform",))
            if a is not SKIP:
                self.O[a] = M
        else:
            self.form_error(line, text, start, fields, "O")

    def entry_R(self, line: int, text: str, start: int, fields: list[str]) -> None:
        n = len(fields)
        if n == 5:
            a = self.ja(fields, 0, line, start)
            s = self.state(fields, 1, line, start)
            y = self.state(fields, 2, line, start)
            z = self.jo(fields, 3, line, start)
            r = self.value(fields, 4, line, start, "a reward")
            if a is SKIP or s is SKIP or y is SKIP or z is SKIP:
                return
            need = 2 if z is not FULL else (1 if y is not FULL else 0)
            self.rewards.set(a, s, y, z, r, need, line)
        elif n == 4 and self.blank(fields[3]):
            a = self.ja(fields, 0, line, start)
            s = self.state(fields, 1, line, start)
            y = self.state(fields, 2, line, start)
            row = self.row(self.Z, "a row of rewards (one per joint observation)", line, False)
            if a is SKIP or s is SKIP or y is SKIP:
                return
            if np.all(row == row[0]):  # does not depend on the observation after all
                need = 1 if y is not FULL else 0
                self.rewards.set(a, s, y, FULL, float(row[0]), need, line)
            else:
                self.rewards.set(a, s, y, FULL, row, 2, line)
        elif n == 3 and self.blank(fields[2]):
            a = self.ja(fields, 0, line, start)
            s = self.state(fields, 1, line, start)
            M = self.matrix(self.S, self.Z, "the matrix of rewards (s' by z)", line, ())
            if a is SKIP or s is SKIP:
                return
            if np.all(M == M[:, :1]):
                column = M[:, 0]
                if np.all(column == column[0]):
                    self.rewards.set(a, s, FULL, FULL, float(column[0]), 0, line)
                else:
                    self.rewards.set(a, s, FULL, FULL, column, 1, line)
            else:
                self.rewards.set(a, s, FULL, FULL, M, 2, line)
        else:
            self.form_error(line, text, start, fields, "R")

    # -- result ----------------------------------------------------------------
    def finish(self) -> _Parsed:
        R, R_next, R_obs = self.rewards.expected(self.T, self.O, self.cost)
        return _Parsed(
            n_actions=self.n_actions,
            n_observations=self.n_observations,
            T=self.T,
            O=self.O,
            R=R,
            R_next=R_next,
            R_obs=R_obs,
            b0=self.b0,
            discount=self.discount,
            state_names=self.state_names or (),
            action_names=tuple(
                n or default_names("a", c) for n, c in zip(self.action_names, self.n_actions)
            ),
            observation_names=tuple(
                n or default_names("o", c)
                for n, c in zip(self.observation_names, self.n_observations)
            ),
            header_lines=dict(self.seen),
        )


def parse_text(text: str, path: str, validate: bool, max_entries: int) -> _Parsed:
    """What the text of a ``.dpomdp`` file declares (``max_entries``: the largest table)."""
    parser = _Parser(text, path, validate, max_entries)
    parser.parse_header()
    parser.parse_body()
    return parser.finish()
