"""A route from landmark fixes: where each fix lies along the route, from the landmarks' latitude and
longitude (GetSensorData ``POSI`` lines).

The route is the polyline through the landmarks in the order they are first reached; a landmark met again
(the way back of an out-and-back walk, the turn-round's second fix) has the position it had the first
time.  Positions are metres along the polyline from the first landmark, on a local equirectangular
projection (metres east and north of the first landmark; good to millimetres over a building).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

EARTH_RADIUS_M = 6_371_008.8
"""The mean Earth radius (IUGG), m."""

SAME_LANDMARK_M = 0.5
"""Two fixes closer than this are the same landmark."""


@dataclass(frozen=True, eq=False)
class Route:
    """Landmarks in the order first reached, and each fix's place on the polyline through them.

    Attributes
    ----------
    landmarks_xy_m : ndarray, shape (L, 2)
        East, north of each landmark from the first, metres.
    landmark_position_m : ndarray, shape (L,)
        Distance along the route of each landmark.
    fix_landmark : ndarray of int, shape (F,)
        Which landmark each fix is.
    fix_position_m : ndarray, shape (F,)
        Distance along the route of each fix.
    """

    landmarks_xy_m: np.ndarray
    landmark_position_m: np.ndarray
    fix_landmark: np.ndarray
    fix_position_m: np.ndarray

    @property
    def length_m(self) -> float:
        return float(self.landmark_position_m[-1]) if self.landmark_position_m.size else 0.0


def local_xy_m(latitude_deg: np.ndarray, longitude_deg: np.ndarray) -> np.ndarray:
    """Metres east and north of the first point (equirectangular about it)."""
    lat = np.radians(np.asarray(latitude_deg, dtype=np.float64))
    lon = np.radians(np.asarray(longitude_deg, dtype=np.float64))
    east = (lon - lon[0]) * np.cos(lat[0]) * EARTH_RADIUS_M
    north = (lat - lat[0]) * EARTH_RADIUS_M
    return np.column_stack([east, north])


def route_from_fixes(latitude_deg: np.ndarray, longitude_deg: np.ndarray) -> Route:
    """The route through the fixes' landmarks (see the module docstring)."""
    xy = local_xy_m(latitude_deg, longitude_deg)
    landmarks: list[np.ndarray] = []
    which = np.zeros(len(xy), dtype=np.int64)
    for i, p in enumerate(xy):
        near = [k for k, q in enumerate(landmarks) if np.hypot(*(p - q)) < SAME_LANDMARK_M]
        if near:
            which[i] = near[0]
        else:
            which[i] = len(landmarks)
            landmarks.append(p)
    pts = np.asarray(landmarks, dtype=np.float64).reshape(-1, 2)
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))]) if len(pts) else np.zeros(0)
    return Route(pts, along, which, along[which] if len(pts) else np.zeros(0))


__all__ = ["Route", "local_xy_m", "route_from_fixes"]
