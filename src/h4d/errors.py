"""Errors that h4d reports to users: each names the file (or input) and the problem."""

from __future__ import annotations

from pathlib import Path


class H4DError(Exception):
    """Base class for user-facing errors (the CLI prints them without a traceback)."""


class InputError(H4DError, ValueError):
    """Bad input: wrong shape, NaN, empty frames, missing keys, malformed or truncated files."""

    def __init__(self, message: str, path: str | Path | None = None, line: int | None = None):
        where = ""
        if path is not None:
            where = f"{path}"
            if line is not None:
                where += f":{line}"
            where += ": "
        super().__init__(where + message)
        self.path = None if path is None else Path(path)
        self.line = line


class CheckpointError(H4DError):
    """A checkpoint that is corrupt or does not match the body model / config."""
