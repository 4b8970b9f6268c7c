"""The library's exception types; the CLI turns each into one line on stderr and exit code 2."""

from __future__ import annotations

__all__ = [
    "DecPOMDPError",
    "ModelError",
    "ParseError",
    "ProblemNotFound",
    "ConfigError",
    "SweepCellError",
]


class DecPOMDPError(Exception):
    """Base class of every error the library raises on bad input."""


class ModelError(DecPOMDPError, ValueError):
    """A model's arrays are inconsistent: wrong shape, not finite, or not a distribution."""


class ConfigError(DecPOMDPError, ValueError):
    """A configuration value is out of range or inconsistent; the message names the field."""


class ProblemNotFound(DecPOMDPError, LookupError):
    """A problem name is neither a bundled problem nor an existing file."""


class SweepCellError(DecPOMDPError, RuntimeError):
    """A sweep cell's task failed; the message names the cell. Finished cells are kept."""


class ParseError(DecPOMDPError, ValueError):
    """A model file is malformed.

    Attributes
    ----------
    path : str
        The file (``"<string>"`` for text parsed from memory).
    line, column : int
        1-based position of the offending token (0 where not applicable).
    message : str
        What was found and what was expected.
    """

    def __init__(self, message: str, path: str = "<string>", line: int = 0, column: int = 0):
        self.message, self.path, self.line, self.column = message, str(path), line, column
        super().__init__(str(self))

    def __str__(self) -> str:
        where = self.path
        if self.line:
            where += f":{self.line}"
            if self.column:
                where += f":{self.column}"
        return f"{where}: {self.message}"

    def __reduce__(self):
        return (type(self), (self.message, self.path, self.line, self.column))
