"""Physical constants of the simulated world."""

from __future__ import annotations

GRAVITY = 9.81
"""Gravity magnitude used by the simulator, m/s²."""

__all__ = ["GRAVITY"]
