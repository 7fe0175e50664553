"""Errors of test sequences: one line naming the file, line and column."""

from __future__ import annotations

from dataclasses import dataclass

from rig.errors import ConfigError


@dataclass(frozen=True)
class SourcePos:
    """Where in a sequence file (1-based line and column; 0: not known)."""

    file: str
    line: int = 0
    col: int = 0

    def __str__(self) -> str:
        if self.line and self.col:
            return f"{self.file}:{self.line}:{self.col}"
        if self.line:
            return f"{self.file}:{self.line}"
        return self.file

    def shifted(self, col_offset: int) -> SourcePos:
        """The position ``col_offset`` characters further on the same line."""
        return SourcePos(self.file, self.line, self.col + col_offset if self.col else 0)


class SequenceError(ConfigError):
    """A malformed sequence: unknown step or signal, bad expression, wrong type, missing rig."""

    def __init__(self, pos: SourcePos | str, text: str) -> None:
        self.pos = pos
        super().__init__(f"{pos}: {text}")
