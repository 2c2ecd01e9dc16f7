"""Comma-separated option values of the ``magloc`` commands (``--path 8.4,21.1,...``, ``--columns X,Y``)."""

from __future__ import annotations

from .errors import SessionError


def parse_floats(text: str, what: str, source: object = "") -> list[float]:
    """``"8.4,21.1,71.4,21.1"`` → ``[8.4, 21.1, 71.4, 21.1]``; raises :class:`SessionError` on junk."""
    try:
        return [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise SessionError(source, f"{what} must be comma-separated numbers, got {text!r}") from None


def split_names(text: str) -> list[str]:
    """``"x, y,,z"`` → ``["x", "y", "z"]``: the non-empty names, stripped."""
    return [part.strip() for part in text.split(",") if part.strip()]


__all__ = ["parse_floats", "split_names"]
