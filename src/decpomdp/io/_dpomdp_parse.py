"""The ``.dpomdp`` parser (SPEC 2): text -> the arrays and names a file declares.

One pass over the lines: the header (``agents``, ``discount``, ``values``,
``states``, ``start``, ``actions``, ``observations``), then the ``T:``, ``O:``
and ``R:`` entries, each resolved to indices and written into the tables (the
rewards into :class:`~decpomdp.io._dpomdp_rewards.RewardTable`). Malformed
input raises :class:`~decpomdp.errors.ParseError` with file, line and column;
the public entry points are in :mod:`decpomdp.io.dpomdp`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from decpomdp.errors import ParseError
from decpomdp.io._dpomdp_rewards import FULL, Index, RewardTable
from decpomdp.io._source import (
    content_lines,
    is_index,
    is_name,
    parse_number,
    token_columns,
    warn_at,
)
from decpomdp.models.decpomdp import default_names
from decpomdp.models.joint import component_table, joint_index

__all__ = ["HEADER", "parse_text"]

HEADER = ("agents", "discount", "values", "states", "start", "actions", "observations")
_ORDER = (
    "the header is agents, discount, values, states, start, actions, observations: "
    "each once, in this order"
)
_KEY = re.compile(r"\s*([A-Za-z]+)(?:\s+(include|exclude))?\s*:")
_ENTRY = re.compile(r"\s*([TOR])\s*:")
_FULL = FULL  # '*': every index of an axis (the reward table's, compared by identity)
_USAGE = {
    "T": "'T: <a> : <s> : <s'> : <p>', or 'T: <a> : <s> :' and a row, or 'T: <a> :' and a matrix",
    "O": "'O: <a> : <s'> : <z> : <p>', or 'O: <a> : <s'> :' and a row, or 'O: <a> :' and a matrix",
    "R": "'R: <a> : <s> : <s'> : <z> : <r>', or 'R: <a> : <s> : <s'> :' and a row, or "
    "'R: <a> : <s> :' and a matrix",
}


class _Skip:
    """Marks an entry that refers to a non-existent element (validation off)."""


_SKIP = _Skip()


def _listing(names: tuple[str, ...] | None, count: int, what: str) -> str:
    if names is None:
        return f"{what} are unnamed: use indices 0..{count - 1}"
    shown = ", ".join(names[:8])
    return f"{what}: {shown}" + (f", ... ({len(names)} in all)" if len(names) > 8 else "")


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


class _Parser:
    """One pass over the lines of a file: the header, then the entries."""

    def __init__(self, text: str, path: str, validate: bool, max_entries: int):
        self.path = path
        self.max_entries = max_entries
        self.lenient = not validate
        self.lines = content_lines(text)
        self.pos = 0
        self.seen: dict[str, int] = {}
        self.numbers: dict[str, float] = {}
        self.ja_cache: dict[str, Index] = {}
        self.jo_cache: dict[str, Index] = {}
        self.state_cache: dict[str, Index] = {}
        self.tables: dict[tuple[int, ...], np.ndarray] = {}

    # -- low level ---------------------------------------------------------
    def error(self, message: str, line: int, column: int = 0) -> ParseError:
        return ParseError(message, self.path, line, column)

    @property
    def eof_line(self) -> int:
        return max(len(self.lines), 1)

    def next_line(self) -> tuple[int, str] | None:
        """The next line with content (number, text), or ``None`` at the end."""
        lines, i, n = self.lines, self.pos, len(self.lines)
        while i < n:
            text = lines[i]
            i += 1
            if text and not text.isspace():
                self.pos = i
                return i, text
        self.pos = i
        return None

    def skip_or_fail(self, message: str, line: int, column: int) -> _Skip:
        """An index out of range: an error, or with validation off a warning and a skipped entry."""
        if not self.lenient:
            raise self.error(message, line, column)
        warn_at(message + " (entry skipped: validation is off)", self.path, line, column)
        return _SKIP

    def number(self, token: str, line: int, column: int, what: str) -> float:
        value = self.numbers.get(token)
        if value is None:
            value = parse_number(token)
            if value is None:
                raise self.error(f"expected {what}, found '{token}'", line, column)
            self.numbers[token] = value
        return value

    def numbers_of(self, text: str, line: int, what: str = "a number") -> list[float]:
        """Every token of ``text`` as a number (a row or matrix line)."""
        cache = self.numbers
        out = [cache.get(t) for t in text.split()]
        if None in out:
            for i, (token, column) in enumerate(token_columns(text, 1)):
                if out[i] is None:
                    out[i] = self.number(token, line, column, what)
        return out  # type: ignore[return-value]

    @staticmethod
    def first_column(text: str) -> int:
        return len(text) - len(text.lstrip()) + 1

    # -- header ------------------------------------------------------------
    def parse_header(self) -> None:
        for expected in HEADER:
            got = self.next_line()
            if got is None:
                raise self.error(
                    f"missing '{expected}:' (the file ends before it); {_ORDER}", self.eof_line
                )
            line, text = got
            m = _KEY.match(text)
            if m is None or m.group(1) not in HEADER:
                found = text.split()[0]
                if m is not None:
                    found = m.group(1) + ":"
                raise self.error(
                    f"expected '{expected}:', found '{found}'; {_ORDER}",
                    line,
                    self.first_column(text),
                )
            key = m.group(1)
            if key != expected:
                if key in self.seen:
                    raise self.error(
                        f"duplicate '{key}:' (first given on line {self.seen[key]})",
                        line,
                        m.start(1) + 1,
                    )
                raise self.error(
                    f"expected '{expected}:' here, found '{key}:'; {_ORDER}", line, m.start(1) + 1
                )
            if m.group(2) and key != "start":
                raise self.error(f"unexpected '{m.group(2)}' after '{key}'", line, m.start(2) + 1)
            self.seen[key] = line
            getattr(self, "_header_" + key)(line, text, m.end(), m.group(2))

    def _count_or_names(
        self, tokens: list[tuple[str, int]], what: str, line: int, end: int
    ) -> tuple[int, tuple[str, ...] | None]:
        if not tokens:
            raise self.error(f"expected the number of {what} or their names", line, end)
        if len(tokens) == 1 and is_index(tokens[0][0]):
            count = int(tokens[0][0])
            if count < 1:
                raise self.error(
                    f"expected at least one of the {what}, found 0", line, tokens[0][1]
                )
            return count, None
        names: dict[str, int] = {}
        for token, column in tokens:
            if not is_name(token):
                raise self.error(
                    f"expected a name for one of the {what} (a letter, then letters, digits, "
                    f"'-' or '_'; or a single number, the count), found '{token}'",
                    line,
                    column,
                )
            if token in names:
                raise self.error(
                    f"duplicate name '{token}' among the {what} (also at column {names[token]})",
                    line,
                    column,
                )
            names[token] = column
        return len(names), tuple(names)

    def _header_agents(self, line: int, text: str, end: int, _mode: str | None) -> None:
        tokens = token_columns(text[end:], end + 1)
        self.n_agents, _ = self._count_or_names(tokens, "agents", line, len(text) + 1)

    def _header_discount(self, line: int, text: str, end: int, _mode: str | None) -> None:
        tokens = token_columns(text[end:], end + 1)
        if len(tokens) != 1:
            column = tokens[1][1] if tokens else len(text) + 1
            raise self.error("expected one number after 'discount:'", line, column)
        self.discount = self.number(tokens[0][0], line, tokens[0][1], "a number")

    def _header_values(self, line: int, text: str, end: int, _mode: str | None) -> None:
        tokens = token_columns(text[end:], end + 1)
        if len(tokens) != 1 or tokens[0][0] not in ("reward", "cost"):
            column = (
                (tokens[1][1] if len(tokens) > 1 else tokens[0][1]) if tokens else len(text) + 1
            )
            found = f", found '{tokens[0][0]}'" if len(tokens) == 1 else ""
            raise self.error(f"expected 'reward' or 'cost' after 'values:'{found}", line, column)
        self.cost = tokens[0][0] == "cost"

    def _header_states(self, line: int, text: str, end: int, _mode: str | None) -> None:
        tokens = token_columns(text[end:], end + 1)
        self.S, self.state_names = self._count_or_names(tokens, "states", line, len(text) + 1)
        self.state_index = {n: i for i, n in enumerate(self.state_names or ())}

    def _header_start(self, line: int, text: str, end: int, mode: str | None) -> None:
        S = self.S
        tokens = token_columns(text[end:], end + 1)
        b0 = np.zeros(S)
        if mode is not None:
            if not tokens:
                raise self.error(f"expected states after 'start {mode}:'", line, len(text) + 1)
            chosen = np.zeros(S, dtype=bool)
            for token, column in tokens:
                s = self.state_token(token, line, column)
                if not isinstance(s, _Skip):
                    chosen[s] = True
            if mode == "exclude":
                chosen = ~chosen
            if not chosen.any():
                if mode == "exclude" or not self.lenient:
                    raise self.error(f"'start {mode}:' leaves no start state", line, end)
                self.b0 = b0
                return
            b0[chosen] = 1.0 / np.count_nonzero(chosen)
        elif not tokens:
            got = self.next_line()
            if got is None:
                raise self.error(
                    f"expected the start distribution ({S} numbers or 'uniform') on the line "
                    "after 'start:', found the end of the file",
                    self.eof_line,
                )
            row_line, row = got
            if row.split() == ["uniform"]:
                b0[:] = 1.0 / S
            else:
                b0 = self.row_values(row_line, row, S, "the start distribution", line)
        elif len(tokens) == 1:
            if tokens[0][0] == "uniform":
                b0[:] = 1.0 / S
            else:
                s = self.state_token(tokens[0][0], line, tokens[0][1])
                if not isinstance(s, _Skip):
                    b0[s] = 1.0
        else:
            raise self.error(
                "expected one state after 'start:' (a vector of probabilities goes on the "
                "next line)",
                line,
                tokens[1][1],
            )
        self.b0 = b0

    def _per_agent(self, line: int, text: str, end: int, what: str):
        counts, names = [], []
        first = text[end:]
        for k in range(self.n_agents):
            if k == 0 and first.strip():
                row_line, tokens, row_end = line, token_columns(first, end + 1), len(text) + 1
            else:
                got = self.next_line()
                if got is None:
                    raise self.error(
                        f"expected the {what} of agent {k} (one line per agent: a count or "
                        f"names), found the end of the file",
                        self.eof_line,
                    )
                row_line, row = got
                m = _KEY.match(row)
                if m is not None:
                    raise self.error(
                        f"expected the {what} of agent {k} (one line per agent, "
                        f"{self.n_agents} agents), found '{m.group(1)}:'",
                        row_line,
                        m.start(1) + 1,
                    )
                tokens, row_end = token_columns(row, 1), len(row) + 1
            count, agent_names = self._count_or_names(
                tokens, f"{what} of agent {k}", row_line, row_end
            )
            counts.append(count)
            names.append(agent_names)
        return tuple(counts), names

    def _header_actions(self, line: int, text: str, end: int, _mode: str | None) -> None:
        self.n_actions, self.action_names = self._per_agent(line, text, end, "actions")
        self.action_index = [{n: i for i, n in enumerate(ns or ())} for ns in self.action_names]

    def _header_observations(self, line: int, text: str, end: int, _mode: str | None) -> None:
        self.n_observations, self.observation_names = self._per_agent(
            line, text, end, "observations"
        )
        self.observation_index = [
            {n: i for i, n in enumerate(ns or ())} for ns in self.observation_names
        ]
        self.A = math.prod(self.n_actions)
        self.Z = math.prod(self.n_observations)
        for what, size in (("T", self.A * self.S * self.S), ("O", self.A * self.S * self.Z)):
            if size > self.max_entries:
                raise self.error(
                    f"model too large: {what} would have {size:,} entries (the reader's limit "
                    f"is {self.max_entries:,}, decpomdp.io.dpomdp.MAX_ENTRIES)",
                    line,
                )

    # -- element references ------------------------------------------------
    def state_token(self, token: str, line: int, column: int) -> int | _Skip:
        if is_index(token):
            s = int(token)
            if s < self.S:
                return s
            return self.skip_or_fail(
                f"state index {s} is out of range (there are {self.S} states)", line, column
            )
        found = self.state_index.get(token)
        if found is not None:
            return found
        if not is_name(token):
            raise self.error(
                f"expected a state (name, index or '*'), found '{token}'", line, column
            )
        raise self.error(
            f"unknown state '{token}' ({_listing(self.state_names, self.S, 'states')})",
            line,
            column,
        )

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
        return _FULL if token == "*" else self.state_token(token, line, column)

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
                return _FULL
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
                listing = _listing(names[k], sizes[k], f"agent {k}'s {what}s")
                raise self.error(f"unknown {what} '{token}' of agent {k} ({listing})", line, column)
        if all(c is None for c in components):
            return _FULL
        if all(c is not None for c in components):
            return joint_index([c for c in components if c is not None], sizes)
        table = self.table(tuple(sizes))
        mask = np.ones(total, dtype=bool)
        for k, comp in enumerate(components):
            if comp is not None:
                mask &= table[:, k] == comp
        return np.flatnonzero(mask)

    # -- rows and matrices ---------------------------------------------------
    def row_values(self, line: int, text: str, n: int, what: str, entry_line: int) -> np.ndarray:
        m = _KEY.match(text)
        if m is not None:
            raise self.error(
                f"expected {what} ({n} numbers) after line {entry_line}, found '{m.group(1)}:'",
                line,
                m.start(1) + 1,
            )
        values = self.numbers_of(text, line)
        if len(values) != n:
            raise self.error(
                f"row has {len(values)} numbers, expected {n} ({what})",
                line,
                self.first_column(text),
            )
        return np.array(values)

    def row(self, n: int, what: str, entry_line: int, uniform: bool) -> np.ndarray:
        got = self.next_line()
        if got is None:
            raise self.error(
                f"expected {what} ({n} numbers) after line {entry_line}, found the end of the file",
                self.eof_line,
            )
        line, text = got
        words = text.split()
        if len(words) == 1 and words[0] in ("uniform", "identity"):
            if uniform and words[0] == "uniform":
                return np.full(n, 1.0 / n)
            raise self.error(
                f"'{words[0]}' is not allowed here; expected {what} ({n} numbers)",
                line,
                self.first_column(text),
            )
        return self.row_values(line, text, n, what, entry_line)

    def matrix(
        self, rows: int, cols: int, what: str, entry_line: int, keywords: tuple[str, ...]
    ) -> np.ndarray:
        got = self.next_line()
        if got is None:
            raise self.error(
                f"expected {what} ({rows} rows of {cols} numbers) after line {entry_line}, "
                "found the end of the file",
                self.eof_line,
            )
        line, text = got
        words = text.split()
        if len(words) == 1 and words[0] in ("uniform", "identity"):
            if words[0] not in keywords:
                allowed = " or ".join(f"'{k}'" for k in keywords) or "no keyword"
                raise self.error(
                    f"'{words[0]}' is not allowed here; expected {what} ({rows} rows of "
                    f"{cols} numbers) or {allowed}",
                    line,
                    self.first_column(text),
                )
            if words[0] == "uniform":
                return np.full((rows, cols), 1.0 / cols)
            return np.eye(rows, cols)
        out = np.empty((rows, cols))
        for r in range(rows):
            if r:
                got = self.next_line()
                if got is None:
                    raise self.error(
                        f"{what} has {r} rows, expected {rows} (the file ends)", self.eof_line
                    )
                line, text = got
                if _ENTRY.match(text) or _KEY.match(text):
                    raise self.error(
                        f"{what} has {r} rows, expected {rows} (of {cols} numbers each)",
                        line,
                        self.first_column(text),
                    )
            out[r] = self.row_values(line, text, cols, f"a row of {what}", entry_line)
        return out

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
                m = _ENTRY.match(text)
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
        m = _KEY.match(text)
        column = self.first_column(text)
        if m is not None and m.group(1) in HEADER:
            key = m.group(1)
            if key in self.seen:
                return self.error(
                    f"duplicate '{key}:' (first given on line {self.seen[key]})", line, column
                )
            return self.error(
                f"'{key}:' must come before the T/O/R entries; {_ORDER}", line, column
            )
        return self.error(
            f"expected an entry 'T:', 'O:' or 'R:', found '{text.split()[0]}'", line, column
        )

    @staticmethod
    def column_of(start: int, fields: list[str], i: int) -> int:
        """1-based column of ``fields[i]`` (fields are the text after ``start`` split on ':')."""
        return start + 1 + sum(len(f) + 1 for f in fields[:i])

    def ja(self, fields: list[str], i: int, line: int, start: int) -> Index:
        field = fields[i]
        r = self.ja_cache.get(field)
        if r is None:
            r = self.resolve_joint(field, line, self.column_of(start, fields, i), "action")
            self.ja_cache[field] = r
        return r

    def jo(self, fields: list[str], i: int, line: int, start: int) -> Index:
        field = fields[i]
        r = self.jo_cache.get(field)
        if r is None:
            r = self.resolve_joint(field, line, self.column_of(start, fields, i), "observation")
            self.jo_cache[field] = r
        return r

    def state(self, fields: list[str], i: int, line: int, start: int) -> Index:
        field = fields[i]
        r = self.state_cache.get(field)
        if r is None:
            r = self.resolve_state(field, line, self.column_of(start, fields, i))
            self.state_cache[field] = r
        return r

    def value(self, fields: list[str], i: int, line: int, start: int, what: str) -> float:
        field = fields[i]
        token = field.strip()
        v = self.numbers.get(token)
        if v is not None:
            return v
        column = self.column_of(start, fields, i)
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
            column = self.column_of(start, fields, n) - 1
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
            if a is _SKIP or s is _SKIP or y is _SKIP:
                return
            self.T[a, s, y] = p
        elif n == 3 and self.blank(fields[2]):
            a = self.ja(fields, 0, line, start)
            s = self.state(fields, 1, line, start)
            row = self.row(self.S, "a row of T", line, uniform=True)
            if a is not _SKIP and s is not _SKIP:
                self.T[a, s, :] = row
        elif n == 1 or (n == 2 and self.blank(fields[1])):
            a = self.ja(fields, 0, line, start)
            M = self.matrix(self.S, self.S, "the matrix of T", line, ("uniform", "identity"))
            if a is not _SKIP:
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
            if a is _SKIP or y is _SKIP or z is _SKIP:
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
            if a is not _SKIP and y is not _SKIP:
                self.O[a, y, :] = row
        elif n == 1 or (n == 2 and self.blank(fields[1])):
            a = self.ja(fields, 0, line, start)
            M = self.matrix(self.S, self.Z, "the matrix of O", line, ("uniform",))
            if a is not _SKIP:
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
            if a is _SKIP or s is _SKIP or y is _SKIP or z is _SKIP:
                return
            need = 2 if z is not _FULL else (1 if y is not _FULL else 0)
            self.rewards.set(a, s, y, z, r, need, line)
        elif n == 4 and self.blank(fields[3]):
            a = self.ja(fields, 0, line, start)
            s = self.state(fields, 1, line, start)
            y = self.state(fields, 2, line, start)
            row = self.row(self.Z, "a row of rewards (one per joint observation)", line, False)
            if a is _SKIP or s is _SKIP or y is _SKIP:
                return
            if np.all(row == row[0]):  # does not depend on the observation after all
                need = 1 if y is not _FULL else 0
                self.rewards.set(a, s, y, _FULL, float(row[0]), need, line)
            else:
                self.rewards.set(a, s, y, _FULL, row, 2, line)
        elif n == 3 and self.blank(fields[2]):
            a = self.ja(fields, 0, line, start)
            s = self.state(fields, 1, line, start)
            M = self.matrix(self.S, self.Z, "the matrix of rewards (s' by z)", line, ())
            if a is _SKIP or s is _SKIP:
                return
            if np.all(M == M[:, :1]):
                column = M[:, 0]
                if np.all(column == column[0]):
                    self.rewards.set(a, s, _FULL, _FULL, float(column[0]), 0, line)
                else:
                    self.rewards.set(a, s, _FULL, _FULL, column, 1, line)
            else:
                self.rewards.set(a, s, _FULL, _FULL, M, 2, line)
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
