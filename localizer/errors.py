"""The localizer's exception root."""

from __future__ import annotations

from sessions.errors import MaglocError


class LocalizerError(MaglocError):
    """Bad settings or inputs the localizer cannot work with (mismatched units, an empty survey, ...)."""


class WalkError(LocalizerError):
    """A problem of the walk itself (no steps, timestamps out of order, ...): the CLI names the walk's
    file in front of it."""
