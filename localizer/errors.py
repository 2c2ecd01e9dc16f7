"""The localizer's exception root."""

from __future__ import annotations

from sessions.errors import MaglocError


class LocalizerError(MaglocError):
    """Bad settings or inputs the localizer cannot work with (mismatched units, an empty survey, ...)."""
