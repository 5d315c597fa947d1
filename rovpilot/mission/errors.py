"""Mission file problems: one ``MissionIssue`` per finding, ``MissionError`` for a file that fails.

A file that fails is never half used: the loader collects every issue it finds and raises
one ``MissionError`` listing them all.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from rovpilot.exceptions import ConfigError


@dataclass(frozen=True)
class MissionIssue:
    """One problem (or warning) in a mission file.

    ``file``: the file name (or ``<string>``); ``field``: dotted path such as
    ``segment[2].speed`` (segment indexes are 0-based, as in ``Mission.segments``);
    ``line``: 1-based line in the file where known, else ``None``; ``reason``: what is wrong.
    """

    file: str
    field: str
    line: int | None
    reason: str

    def __str__(self) -> str:
        where = f"{self.file}:{self.line}" if self.line is not None else self.file
        return f"{where}: {self.field}: {self.reason}"


class MissionError(ConfigError):
    """A mission file is invalid; ``issues`` lists every problem found (at least one)."""

    def __init__(self, issues: Iterable[MissionIssue]) -> None:
        self.issues: tuple[MissionIssue, ...] = tuple(issues)
        if not self.issues:
            raise ValueError("MissionError needs at least one issue")
        first = self.issues[0]
        super().__init__(first.file, first.field, first.reason, first.line)
        self.args = ("\n".join(str(issue) for issue in self.issues),)

    def __str__(self) -> str:
        return str(self.args[0])
