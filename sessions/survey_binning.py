"""Survey points onto the corridor: projection onto a polyline and averaging into cells."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .errors import SessionError
from .import_tables import EPS


def project_onto_polyline(
    points_xy: np.ndarray,
    vertices_xy: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Project points onto a polyline.

    Parameters
    ----------
    points_xy : ndarray, shape (N, 2)
        Points, metres.
    vertices_xy : ndarray, shape (V, 2), V >= 2
        The polyline's vertices, metres.

    Returns
    -------
    along_m : ndarray, shape (N,)
        Distance along the polyline from its first vertex to the nearest point on it.
    offset_m : ndarray, shape (N,)
        Distance from each point to the polyline.
    beyond : ndarray of bool, shape (N,)
        True where the nearest point is an end of the polyline and the point lies past it.
    """
    a = vertices_xy[:-1]  # (S, 2)
    d = vertices_xy[1:] - a
    seg_len = np.linalg.norm(d, axis=1)  # (S,)
    start = np.concatenate([[0.0], np.cumsum(seg_len)[:-1]])
    rel = points_xy[:, None, :] - a[None, :, :]  # (N, S, 2)
    t_raw = np.einsum("nsk,sk->ns", rel, d) / seg_len**2
    t = np.clip(t_raw, 0.0, 1.0)
    nearest = a[None] + t[..., None] * d[None]
    dist = np.linalg.norm(points_xy[:, None, :] - nearest, axis=2)  # (N, S)
    k = np.argmin(dist, axis=1)
    rows = np.arange(points_xy.shape[0])
    along = start[k] + t[rows, k] * seg_len[k]
    tk = t_raw[rows, k]
    beyond = ((k == 0) & (tk < -EPS)) | ((k == len(seg_len) - 1) & (tk > 1 + EPS))
    return along, dist[rows, k], beyond


def parse_path(path_xy: Sequence[float] | np.ndarray, source: Path) -> np.ndarray:
    flat = np.asarray(path_xy, dtype=np.float64).ravel()
    if flat.size < 4 or flat.size % 2:
        raise SessionError(
            source, f"--path needs X0,Y0,X1,Y1[,X2,Y2...] (an even count >= 4), got {flat.size} numbers"
        )
    vertices = flat.reshape(-1, 2)
    seg = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
    if np.any(seg <= 0) or not np.all(np.isfinite(vertices)):
        raise SessionError(source, f"--path has a zero-length or non-finite segment: {flat.tolist()}")
    return vertices


def bin_cells(
    along_m: np.ndarray,
    field_values: np.ndarray,
    n_cells: int,
    cell_length_m: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-cell mean, std (ddof 0) and count; NaN for empty cells.  ``along_m`` must lie in [0, n G]."""
    index = np.minimum(np.floor(along_m / cell_length_m + EPS).astype(np.int64), n_cells - 1)
    count = np.bincount(index, minlength=n_cells)
    total = np.zeros((n_cells, 3))
    total_sq = np.zeros((n_cells, 3))
    np.add.at(total, index, field_values)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = total / count[:, None]
        centred = field_values - mean[index]
        np.add.at(total_sq, index, centred**2)
        std = np.sqrt(total_sq / count[:, None])
    mean[count == 0] = np.nan
    std[count == 0] = np.nan
    return mean, std, count


__all__ = ["bin_cells", "parse_path", "project_onto_polyline"]
