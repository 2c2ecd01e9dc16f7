"""Sizes and small shapes the scene's layers share (numpy only).

Sizes are in the scene's *em* (the text height, :func:`viewer.layout.em_for_length`), so a short and a
long corridor look alike; only the corridor's width is in metres.
"""

from __future__ import annotations

import numpy as np

CORRIDOR_WIDTH_M = 2.0
ARROW_EM_PER_AU = 5.0
"""Arrow length per a.u. of field, em (so the arrows keep their size beside the text)."""
ARROW_BASE_EM = 2.0
"""Height of the arrows' feet above the floor, em."""
ARROW_SHAFT_EM = 0.05
WALKER_EM = 0.5
"""Radius of the walker's ball, em (the truth's is three quarters of it)."""
CELL_LABEL_EM = 0.8
"""The floor's cell numbers, in em."""


def arrow_points(start: np.ndarray, vec: np.ndarray, em_m: float) -> np.ndarray:
    """Arrows (N, 2, 3) from ``start`` (N, 3, metres) along the field ``vec`` (N, 3, a.u.)."""
    return np.stack([start, start + ARROW_EM_PER_AU * em_m * vec], axis=1)


def hidden_segment() -> np.ndarray:
    """A placeholder for a line or arrow node with nothing to show (viser needs one segment)."""
    return np.zeros((1, 2, 3), dtype=np.float64)


def unit_box() -> tuple[np.ndarray, np.ndarray]:
    """Vertices (8, 3) and triangles (12, 3) of the cube [-0.5, 0.5]³ (scaled per instance)."""
    v = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)], np.float32)
    quads = ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3))
    faces = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))], np.uint32)
    return v, faces
