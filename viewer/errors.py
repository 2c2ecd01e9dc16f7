"""The viewer's exceptions: one root, derived from :class:`sessions.errors.MaglocError`."""

from __future__ import annotations

from sessions.errors import MaglocError


class ViewerError(MaglocError):
    """Any error the viewer or the demo reports to the user."""
