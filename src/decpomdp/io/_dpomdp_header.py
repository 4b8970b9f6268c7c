"""The ``.dpomdp`` reader's header: agents, discount, values, states, start, actions, observations.

The header comes first, each key once and in this order (example.dpomdp, rule
2): the agents, the discount, whether the values are rewards or costs, the
states (a count or names), the start distribution, and every agent's actions
and observations (one line per agent). :class:`HeaderReader` reads it into the sizes, names and
name indices that the entries (:mod:`decpomdp.io._dpomdp_parse`) resolve
against.
"""

from __future__ import annotations

import math

import numpy as np

from decpomdp.io._dpomdp_lines import KEY, LineReader, Skip
from decpomdp.io._source import is_index, is_name, token_columns

__all__ = ["HEADER", "ORDER", "HeaderReader", "list_names"]

HEADER = ("agents", "discount", "values", "states", "start", "actions", "observations")
ORDER = (
    "the header is agents, discount, values, states, start, actions, observations: "
    "each once, in this order"
)


def list_names(names: tuple[str, ...] | None, count: int, what: str) -> str:
    """What an unknown-name error lists: the first names, or the index range if unnamed."""
    if names is None:
        return f"{what} are unnamed: use indices 0..{count - 1}"
    shown = ", ".join(names[:8])
    return f"{what}: {shown}" + (f", ... ({len(names)} in all)" if len(names) > 8 else "")


class HeaderReader(LineReader):
    """The header of a file, read into its sizes, names and the start distribution.

    Args:
        text, path, validate: as :class:`~decpomdp.io._dpomdp_lines.LineReader`.
        max_entries: the largest table the reader may allocate.
    """

    def __init__(self, text: str, path: str, validate: bool, max_entries: int):
        super().__init__(text, path, validate)
        self.max_entries = max_entries
        self.seen: dict[str, int] = {}  # header key -> its line

    def parse_header(self) -> None:
        for expected in HEADER:
            got = self.next_line()
            if got is None:
                raise self.error(
                    f"missing '{expected}:' (the file ends before it); {ORDER}", self.eof_line
                )
            line, text = got
            m = KEY.match(text)
            if m is None or m.group(1) not in HEADER:
                found = text.split()[0]
                if m is not None:
                    found = m.group(1) + ":"
                raise self.error(
                    f"expected '{expected}:', found '{found}'; {ORDER}",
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
                    f"expected '{expected}:' here, found '{key}:'; {ORDER}", line, m.start(1) + 1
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
                if not isinstance(s, Skip):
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
                if not isinstance(s, Skip):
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
                m = KEY.match(row)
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

    def state_token(self, token: str, line: int, column: int) -> int | Skip:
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
            f"unknown state '{token}' ({list_names(self.state_names, self.S, 'states')})",
            line,
            column,
        )
