"""The exception root shared by every magloc package.

Each package derives its own root from :class:`MaglocError` (``SessionError`` here, ``LocalizerError``,
``XbusError``, ``ViewerError`` elsewhere); the ``magloc`` command turns any of them into one line on
stderr and a non-zero exit code.
"""

from __future__ import annotations


class MaglocError(Exception):
    """Base of every error the ``magloc`` command reports as one clear line."""


class SessionError(MaglocError):
    """A session file (survey or walk) is missing, unreadable, of the wrong kind or version, or invalid."""

    def __init__(self, path: object, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}" if self.path else problem)
