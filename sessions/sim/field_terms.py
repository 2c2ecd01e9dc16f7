"""The terms of the corridor field along the sensor path: earth field, Gaussian bumps, dipoles, doors.

Pure functions of the position x (metres along the corridor), vectorised over x; a.u. (navigation frame).
"""

from __future__ import annotations

import numpy as np

BUMP_REACH_SIGMAS = 6.0  # a Gaussian bump is evaluated within ±6 sigma (exp(-18) ≈ 1.5e-8 beyond)


def earth_field_nav(magnitude: float, inclination_deg: float, azimuth_deg: float) -> np.ndarray:
    """The earth's field in the navigation frame.

    Parameters
    ----------
    magnitude : float
        Field strength, a.u.
    inclination_deg : float
        Dip below the horizontal, degrees (positive = pointing down, northern hemisphere).
    azimuth_deg : float
        Azimuth of the corridor axis (nav x) measured clockwise from magnetic north, degrees.

    Returns
    -------
    ndarray, shape (3,)
        ``F · (cos I cos A, cos I sin A, −sin I)``: magnetic north lies at A counter-clockwise from nav x.
    """
    inc, az = np.radians(inclination_deg), np.radians(azimuth_deg)
    return magnitude * np.array([np.cos(inc) * np.cos(az), np.cos(inc) * np.sin(az), -np.sin(inc)])


def sum_bumps(
    x: np.ndarray, centres: np.ndarray, widths: np.ndarray, amps: np.ndarray, chunk: int = 20000
) -> np.ndarray:
    """Σ_k a_k exp(−(x − c_k)² / (2 σ_k²)), each bump evaluated only within ±6 σ_k; (N, 3)."""
    out = np.zeros((x.shape[0], 3))
    if centres.size == 0 or x.size == 0:
        return out
    reach = BUMP_REACH_SIGMAS * float(widths.max())
    lo_all = np.searchsorted(centres, x - reach, side="left")
    hi_all = np.searchsorted(centres, x + reach, side="right")
    last = centres.shape[0] - 1
    for start in range(0, x.shape[0], chunk):
        sl = slice(start, start + chunk)
        lo, hi, xc = lo_all[sl], hi_all[sl], x[sl]
        width = int((hi - lo).max()) if xc.size else 0
        if width == 0:
            continue
        idx = lo[:, None] + np.arange(width)[None, :]
        valid = idx < hi[:, None]
        idx = np.minimum(idx, last)
        d = (xc[:, None] - centres[idx]) / widths[idx]
        w = np.where(valid & (np.abs(d) <= BUMP_REACH_SIGMAS), np.exp(-0.5 * d * d), 0.0)
        out[sl] = np.einsum("nw,nwk->nk", w, amps[idx])
    return out


def dipole_field(
    x: np.ndarray,
    position_m: float,
    distance_m: float,
    offset_dir: np.ndarray,
    moment: np.ndarray,
    *,
    one_at_a_time: bool = False,
) -> np.ndarray:
    """Field of a point dipole at (position, 0, 0) + distance · offset_dir, along the line y = z = 0.

    ``one_at_a_time``: the dot products m·r̂ as for each position alone (a stack of (1, 3) @ (3,)
    products), which BLAS rounds differently from the (N, 3) @ (3,) product.
    """
    source = np.array([position_m, 0.0, 0.0]) + distance_m * offset_dir
    r = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1) - source[None, :]
    dist = np.linalg.norm(r, axis=1)
    rhat = r / dist[:, None]
    along = (rhat[:, None, :] @ moment)[:, 0] if one_at_a_time else rhat @ moment
    return (3.0 * along[:, None] * rhat - moment[None, :]) / dist[:, None] ** 3


def door_profile(x: np.ndarray, position_m: float, width_m: float, edge_m: float = 0.08) -> np.ndarray:
    """A plateau of height 1 and width ``width_m`` centred at ``position_m`` with tanh edges; (N,)."""
    half = 0.5 * width_m
    return 0.5 * (np.tanh((x - position_m + half) / edge_m) - np.tanh((x - position_m - half) / edge_m))


__all__ = ["BUMP_REACH_SIGMAS", "dipole_field", "door_profile", "earth_field_nav", "sum_bumps"]
