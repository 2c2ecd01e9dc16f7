"""The magnetic field over a floor plan: :class:`FloorField` (simulated) and :class:`GridField` (a real
survey grid interpolated), both evaluated by ``field_floor(xy)`` and rebuilt from the JSON stored in a
floor survey's ``metadata["simulator"]``.

The model and its parameters: ``docs/simulator.md`` ("A floor").  Floor frame: x, y on the plan (m), z up;
the sensor's plane is z = 0.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from ..errors import SessionError
from .corridor import rebuilt_from_metadata
from .field_terms import earth_field_nav
from .seeds import rng_for

FLOOR_GENERATOR = "magloc.synthetic.floor/1"
"""Identifies the simulated floor field (:class:`FloorField`) in a floor survey's metadata."""
GRID_GENERATOR = "magloc.synthetic.floor-grid/1"
"""Identifies a real survey grid interpolated over the plan (:class:`GridField`)."""

TAG_FLOOR = 0x666C6F  # default_rng([seed, TAG_FLOOR]): the floor field's own stream

# Smooth anomaly components, as the corridor's (sessions/sim/corridor.py) but as 2-D isotropic Gaussian
# bumps on a jittered square grid: (spacing m, sigma range m, per-axis std a.u. at anomaly_scale 1).
# The short component's spacing is 0.5 m instead of the corridor's 0.3 m (a 2-D grid at 0.3 m would need
# 2.8x as many bumps); the per-point variance and the autocorrelation E_σ[exp(−lag²/(4σ²))] are the same.
SMOOTH_COMPONENTS = (
    (0.50, (0.5, 1.3), (0.040, 0.040, 0.045)),
    (2.00, (4.0, 6.0), (0.012, 0.012, 0.015)),
)
BUMP_REACH_SIGMAS = 3.0
"""Each bump is ``exp(−r²/2σ²) − exp(−reach²/2)`` (rescaled) inside r < 3σ and 0 outside: continuous."""
SHARP_PER_M = 1.0 / 15.0
"""Sharp anomalies per metre of corridor line (the corridor simulator's density)."""
EXTINGUISHER_PROBABILITY = 0.6
DOOR_EDGE_M = 0.08  # the door plateau's edge along the corridor (as the corridor's doors)
DOOR_HALF_WIDTH_M = 1.0  # a door's plateau across the corridor, each side of the line
DOOR_SIDE_EDGE_M = 0.25
CHECK_POINTS = 5


class FieldOnFloor(Protocol):
    """Anything that gives the field at floor positions (:class:`FloorField`, :class:`GridField`)."""

    @property
    def unit(self) -> str: ...

    def field_floor(self, xy: np.ndarray) -> np.ndarray: ...

    def to_json(self) -> str: ...


def check_xy(xy: np.ndarray | Sequence[float]) -> np.ndarray:
    """``xy`` as float64 (N, 2) (a single (2,) point becomes (1, 2)); ValueError otherwise."""
    p = np.asarray(xy, dtype=np.float64)
    if p.ndim == 1 and p.shape == (2,):
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"Expected `xy` to have shape (N, 2), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("`xy` holds NaN or infinite positions")
    return p


# ------------------------------------------------------------------------------------------------- bumps


@dataclass(frozen=True, eq=False)
class _BumpGrid:
    """One smooth component: a bump per node of a square grid (jittered), looked up by grid index."""

    origin: np.ndarray  # (2,) the node (0, 0) before jitter
    spacing: float
    centres: np.ndarray  # (ny, nx, 2)
    sigmas: np.ndarray  # (ny, nx)
    amplitudes: np.ndarray  # (ny, nx, 3)

    def evaluate(self, xy: np.ndarray, tile_m: float = 2.0) -> np.ndarray:
        """Σ bumps at ``xy`` (N, 2) → (N, 3): the points grouped in square tiles, each tile against the
        bumps that can reach it (dense, one matrix product per tile)."""
        ny, nx = self.sigmas.shape
        out = np.zeros((xy.shape[0], 3))
        if self.sigmas.size == 0 or xy.shape[0] == 0:
            return out
        reach = BUMP_REACH_SIGMAS * float(self.sigmas.max())
        floor_value = np.exp(-0.5 * BUMP_REACH_SIGMAS**2)
        for rows, corner in tiles(xy - self.origin[None, :], tile_m):
            lo = corner - reach
            hi = corner + tile_m + reach
            ix0, iy0 = np.maximum(np.floor(lo / self.spacing).astype(np.int64) - 1, 0)
            ix1, iy1 = np.ceil(hi / self.spacing).astype(np.int64) + 2
            ix1, iy1 = min(int(ix1), nx), min(int(iy1), ny)
            if ix0 >= ix1 or iy0 >= iy1:
                continue
            c = self.centres[iy0:iy1, ix0:ix1].reshape(-1, 2)
            sig = self.sigmas[iy0:iy1, ix0:ix1].ravel()
            amp = self.amplitudes[iy0:iy1, ix0:ix1].reshape(-1, 3)
            inv_var = -0.5 / (sig * sig)
            amp = amp / (1.0 - floor_value)
            for start in range(0, rows.size, 256):  # small blocks stay in cache
                r = rows[start : start + 256]
                dx = xy[r, 0:1] - c[None, :, 0]
                dy = xy[r, 1:2] - c[None, :, 1]
                e = dx * dx
                e += dy * dy
                e *= inv_var[None, :]
                np.exp(e, out=e)
                e -= floor_value
                np.maximum(e, 0.0, out=e)  # r >= 3 sigma: exp(-r²/2σ²) <= floor_value
                out[r] = e @ amp
        return out


def tiles(xy: np.ndarray, size_m: float):  # type: ignore[no-untyped-def]
    """Group points (N, 2) in square tiles of ``size_m``: yields (row indices, the tile's lower corner)."""
    tile = np.floor(xy / size_m).astype(np.int64)
    keys, inverse = np.unique(tile, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    order = np.argsort(inverse, kind="stable")
    bounds = np.searchsorted(inverse[order], np.arange(keys.shape[0] + 1))
    for t in range(keys.shape[0]):
        yield order[bounds[t] : bounds[t + 1]], keys[t] * size_m


def _draw_bumps(
    bounds: np.ndarray,
    spacing: float,
    sigma_range: tuple[float, float],
    std: Sequence[float],
    scale: float,
    rng: np.random.Generator,
) -> _BumpGrid:
    margin = BUMP_REACH_SIGMAS * sigma_range[1] + spacing
    origin = bounds[:2] - margin
    n = np.ceil((bounds[2:] - bounds[:2] + 2.0 * margin) / spacing).astype(np.int64) + 1
    nx, ny = int(n[0]), int(n[1])
    gy, gx = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    nodes = origin[None, None, :] + spacing * np.stack([gx, gy], axis=-1)
    centres = nodes + rng.uniform(-0.5, 0.5, (ny, nx, 2)) * spacing
    sigmas = rng.uniform(sigma_range[0], sigma_range[1], (ny, nx))
    # Equal expected variance per bump: Var = (1/spacing²) · E[a² π σ²] = std².
    a_std = np.asarray(std)[None, None, :] * spacing / (sigmas[..., None] * np.sqrt(np.pi))
    amps = rng.normal(size=(ny, nx, 3)) * a_std * scale
    return _BumpGrid(origin=origin, spacing=spacing, centres=centres, sigmas=sigmas, amplitudes=amps)


# ------------------------------------------------------------------------------------------ sharp terms


DIPOLE_TAPER_M = (6.0, 8.0)
"""A dipole's field is tapered to zero between 6 and 8 m (½(1 + cos) in distance; about 1e-5 a.u. at 6 m),
so each point only sees the dipoles within 8 m and the field stays continuous."""
SHARP_TILE_M = 8.0


def _dipoles_dense(p: np.ndarray, position: np.ndarray, moment: np.ndarray) -> np.ndarray:
    r = np.concatenate([p, np.zeros((p.shape[0], 1))], axis=1)[:, None, :] - position[None, :, :]
    dist = np.linalg.norm(r, axis=2)
    rhat = r / dist[..., None]
    along = np.einsum("nsj,sj->ns", rhat, moment)
    t0, t1 = DIPOLE_TAPER_M
    taper = np.where(
        dist <= t0, 1.0, np.where(dist >= t1, 0.0, 0.5 * (1.0 + np.cos(np.pi * (dist - t0) / (t1 - t0))))
    )
    return np.einsum("nsj,ns->nj", 3.0 * along[..., None] * rhat - moment[None, :, :], taper * dist**-3)


def dipoles_at(xy: np.ndarray, position: np.ndarray, moment: np.ndarray, chunk: int = 2048) -> np.ndarray:
    """Σ_i taper(|r|) (3 (m_i·r̂) r̂ − m_i)/|r|³ at (x, y, 0) for dipoles at ``position`` (S, 3) with
    moments (S, 3); each tile of points against the dipoles within reach of it."""
    out = np.zeros((xy.shape[0], 3))
    if position.shape[0] == 0 or xy.shape[0] == 0:
        return out
    reach = DIPOLE_TAPER_M[1]
    for rows, corner in tiles(xy, SHARP_TILE_M):
        near = np.all(
            (position[:, :2] >= corner - reach) & (position[:, :2] <= corner + SHARP_TILE_M + reach), axis=1
        )
        if not np.any(near):
            continue
        for start in range(0, rows.size, chunk):
            r = rows[start : start + chunk]
            out[r] = _dipoles_dense(xy[r], position[near], moment[near])
    return out


def _doors_dense(
    xy: np.ndarray, centre: np.ndarray, heading: np.ndarray, width: np.ndarray, vector: np.ndarray
) -> np.ndarray:
    d = xy[:, None, :] - centre[None, :, :]  # (N, R, 2)
    ch, sh = np.cos(heading)[None, :], np.sin(heading)[None, :]
    u = d[..., 0] * ch + d[..., 1] * sh
    s = -d[..., 0] * sh + d[..., 1] * ch
    half = 0.5 * width[None, :]
    along = 0.5 * (np.tanh((u + half) / DOOR_EDGE_M) - np.tanh((u - half) / DOOR_EDGE_M))
    across = 0.5 * (
        np.tanh((s + DOOR_HALF_WIDTH_M) / DOOR_SIDE_EDGE_M)
        - np.tanh((s - DOOR_HALF_WIDTH_M) / DOOR_SIDE_EDGE_M)
    )
    return (along * across) @ vector


def doors_at(
    xy: np.ndarray, centre: np.ndarray, heading: np.ndarray, width: np.ndarray, vector: np.ndarray
) -> np.ndarray:
    """Σ_i Δ_i · P(along) · P(across): a plateau of width w along the corridor and ±1 m across it.

    Each tile of points against the doors within 10 m of it: farther, the point is more than 7 m from the
    door along or across its corridor, where both tanh edges are exactly 1.0 in float64 (tanh x == 1
    for x > 19.1) and the plateau exactly 0, so this is the sum over all doors."""
    out = np.zeros((xy.shape[0], 3))
    if centre.shape[0] == 0 or xy.shape[0] == 0:
        return out
    reach = 10.0
    for rows, corner in tiles(xy, SHARP_TILE_M):
        near = np.all((centre >= corner - reach) & (centre <= corner + SHARP_TILE_M + reach), axis=1)
        if np.any(near):
            for start in range(0, rows.size, 2048):
                r = rows[start : start + 2048]
                out[r] = _doors_dense(xy[r], centre[near], heading[near], width[near], vector[near])
    return out


# ---------------------------------------------------------------------------------------- the floor field


def _lines_array(lines: Sequence[np.ndarray | Sequence[Sequence[float]]]) -> list[np.ndarray]:
    out = []
    for k, line in enumerate(lines):
        a = np.asarray(line, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != 2 or a.shape[0] < 2 or not np.all(np.isfinite(a)):
            raise ValueError(f"line {k}: expected finite vertices of shape (K >= 2, 2), got {a.shape}")
        out.append(a)
    if not out:
        raise ValueError("a floor field needs at least one corridor line")
    return out


def _knots(line: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))])


def _point_heading(line: np.ndarray, s: float) -> tuple[np.ndarray, float]:
    k = _knots(line)
    i = int(np.clip(np.searchsorted(k, s, side="right") - 1, 0, len(line) - 2))
    d = line[i + 1] - line[i]
    t = (s - k[i]) / (k[i + 1] - k[i])
    return line[i] + t * d, float(np.arctan2(d[1], d[0]))


@dataclass(frozen=True, eq=False)
class FloorField:
    """A simulated field over a floor plan, floor frame, a.u. (``docs/simulator.md``, "A floor").

    ``z(x, y) = e + s₁(x, y) + s₂(x, y) + Σ dipoles + Σ doors``, continuous everywhere: at a junction it
    is one value whichever corridor the walker is on.  The construction inputs (``lines``, ``seed`` …
    ``sharp_per_m``) rebuild it exactly (:meth:`to_json`, :func:`floor_field_from_json`).

    Attributes
    ----------
    lines : tuple of ndarray (K, 2)
        The corridors' centre lines (m); they set the region the smooth anomalies cover and where the
        sharp anomalies sit (beside and across the lines).
    seed, earth_magnitude, inclination_deg, azimuth_deg, anomaly_scale : see :func:`make_floor_field`.
    sharp_per_m : float
        Sharp anomalies per metre of line.
    earth_floor : ndarray, shape (3,)
        The earth field; ``azimuth_deg`` is floor +x's azimuth clockwise from magnetic north.
    dipole_position : ndarray (D, 3)
        Dipoles (fire extinguishers, pipes) 0.3–0.6 m from a line, m (z = height above the sensor's plane).
    dipole_moment : ndarray (D, 3)
        a.u. · m³, scaled so each peaks at 0.1–0.3 a.u. along its line.
    door_centre, door_heading_rad, door_width_m, door_vector : ndarray (R, 2), (R,), (R,), (R, 3)
        Steel doors: a plateau of the field change ``door_vector`` (a.u.) ``door_width_m`` long along the
        corridor whose heading is ``door_heading_rad``, ±1 m across it.
    unit : str
        "a.u."
    """

    lines: tuple[np.ndarray, ...]
    seed: int
    earth_magnitude: float
    inclination_deg: float
    azimuth_deg: float
    anomaly_scale: float
    sharp_per_m: float
    earth_floor: np.ndarray = field(repr=False)
    bumps: tuple[_BumpGrid, ...] = field(repr=False)
    dipole_position: np.ndarray = field(repr=False)
    dipole_moment: np.ndarray = field(repr=False)
    door_centre: np.ndarray = field(repr=False)
    door_heading_rad: np.ndarray = field(repr=False)
    door_width_m: np.ndarray = field(repr=False)
    door_vector: np.ndarray = field(repr=False)
    unit: str = "a.u."

    @property
    def n_sharp(self) -> int:
        return int(self.dipole_position.shape[0] + self.door_centre.shape[0])

    def field_floor(self, xy: np.ndarray) -> np.ndarray:
        """The field at floor positions.

        Parameters
        ----------
        xy : array_like, shape (N, 2)
            Positions on the plan, m (the sensor's height, z = 0).

        Returns
        -------
        ndarray, shape (N, 3)
            Field, floor frame (x, y on the plan, z up), a.u.
        """
        p = check_xy(xy)
        return self.earth_floor[None, :] + self.anomaly_floor(p)

    def anomaly_floor(self, xy: np.ndarray) -> np.ndarray:
        """The building's contribution (field minus earth field), (N, 3), a.u."""
        p = check_xy(xy)
        out = np.zeros((p.shape[0], 3))
        for grid in self.bumps:
            out += grid.evaluate(p)
        out += dipoles_at(p, self.dipole_position, self.dipole_moment)
        out += doors_at(p, self.door_centre, self.door_heading_rad, self.door_width_m, self.door_vector)
        return out

    def params(self) -> dict[str, Any]:
        return {
            "seed": self.seed,
            "earth_magnitude": self.earth_magnitude,
            "inclination_deg": self.inclination_deg,
            "azimuth_deg": self.azimuth_deg,
            "anomaly_scale": self.anomaly_scale,
            "sharp_per_m": self.sharp_per_m,
        }

    def check_xy(self) -> np.ndarray:
        """Where :meth:`to_json` records check values: points spread along the lines, (5, 2)."""
        pts = np.concatenate(self.lines)
        idx = np.linspace(0, pts.shape[0] - 1, CHECK_POINTS).round().astype(int)
        return pts[idx] + 0.37  # off the vertices, where a junction's sharp anomaly may sit

    def to_json(self) -> str:
        """JSON of the generator, the parameters, the lines, the sharp anomalies (for reading) and checks."""
        xy = self.check_xy()
        return json.dumps(
            {
                "generator": FLOOR_GENERATOR,
                "params": self.params(),
                "lines": [line.tolist() for line in self.lines],
                "sharp": {
                    "dipoles_xyz_m": np.round(self.dipole_position, 3).tolist(),
                    "doors_xy_m": np.round(self.door_centre, 3).tolist(),
                },
                "check": {"xy_m": xy.tolist(), "field_floor": self.field_floor(xy).tolist()},
            }
        )


def make_floor_field(
    lines: Sequence[np.ndarray | Sequence[Sequence[float]]],
    *,
    seed: int,
    earth_magnitude: float = 0.65,
    inclination_deg: float = 50.0,
    azimuth_deg: float = 30.0,
    anomaly_scale: float = 1.0,
    sharp_per_m: float = SHARP_PER_M,
) -> FloorField:
    """Draw a floor field round the corridor ``lines``.

    Parameters
    ----------
    lines : sequence of array_like (K, 2)
        Corridor centre lines, m (e.g. ``[c.polyline_xy for c in floor.corridors]``).
    seed : int
        Everything is drawn from ``default_rng([seed, TAG_FLOOR])``.
    earth_magnitude, inclination_deg, azimuth_deg : float
        As :func:`sessions.sim.corridor.make_corridor`; ``azimuth_deg`` is floor +x's azimuth.
    anomaly_scale : float
        Multiplies every anomaly (0 = the earth field alone).
    sharp_per_m : float
        Sharp anomalies per metre of line (placed uniformly over the lines' total length).

    Returns
    -------
    FloorField
    """
    arrays = _lines_array(lines)
    if not (earth_magnitude > 0):
        raise ValueError(f"earth magnitude must be positive, got {earth_magnitude}")
    if not (anomaly_scale >= 0):
        raise ValueError(f"anomaly scale must be >= 0, got {anomaly_scale}")
    if not (sharp_per_m >= 0):
        raise ValueError(f"sharp_per_m must be >= 0, got {sharp_per_m}")
    rng = rng_for(seed, TAG_FLOOR)
    pts = np.concatenate(arrays)
    bounds = np.concatenate([pts.min(axis=0), pts.max(axis=0)])
    bumps = tuple(
        _draw_bumps(bounds, spacing, sig, std, anomaly_scale, rng) for spacing, sig, std in SMOOTH_COMPONENTS
    )
    lengths = np.array([_knots(a)[-1] for a in arrays])
    total = float(lengths.sum())
    n_sharp = int(round(total * sharp_per_m))
    dip_pos, dip_mom, door_c, door_h, door_w, door_v = [], [], [], [], [], []
    for _ in range(n_sharp):
        along_total = rng.uniform(0.0, total)
        k = min(int(np.searchsorted(np.cumsum(lengths), along_total, side="right")), len(arrays) - 1)
        s = along_total - float(np.sum(lengths[:k]))
        point, heading = _point_heading(arrays[k], s)
        if rng.uniform() < EXTINGUISHER_PROBABILITY:
            rho = rng.uniform(0.3, 0.6)
            ang = rng.uniform(0.0, 2.0 * np.pi)
            lateral = np.array([-np.sin(heading), np.cos(heading)])
            pos = np.array([*(point + rho * np.cos(ang) * lateral), rho * np.sin(ang)])
            m = rng.normal(size=3)
            m /= np.linalg.norm(m)
            tangent = np.array([np.cos(heading), np.sin(heading)])
            probe = point[None, :] + np.linspace(-4 * rho, 4 * rho, 401)[:, None] * tangent[None, :]
            peak = np.linalg.norm(dipoles_at(probe, pos[None, :], m[None, :]), axis=1).max()
            dip_pos.append(pos)
            dip_mom.append(m * rng.uniform(0.1, 0.3) * anomaly_scale / peak)
        else:
            d = rng.normal(size=3)
            door_c.append(point)
            door_h.append(heading)
            door_w.append(rng.uniform(0.8, 1.2))
            door_v.append(d / np.linalg.norm(d) * rng.uniform(0.05, 0.15) * anomaly_scale)
    return FloorField(
        lines=tuple(arrays),
        seed=int(seed),
        earth_magnitude=float(earth_magnitude),
        inclination_deg=float(inclination_deg),
        azimuth_deg=float(azimuth_deg),
        anomaly_scale=float(anomaly_scale),
        sharp_per_m=float(sharp_per_m),
        earth_floor=earth_field_nav(earth_magnitude, inclination_deg, azimuth_deg),
        bumps=bumps,
        dipole_position=np.array(dip_pos).reshape(-1, 3),
        dipole_moment=np.array(dip_mom).reshape(-1, 3),
        door_centre=np.array(door_c).reshape(-1, 2),
        door_heading_rad=np.array(door_h),
        door_width_m=np.array(door_w),
        door_vector=np.array(door_v).reshape(-1, 3),
    )


# ----------------------------------------------------------------------------------------- a real grid


@dataclass(frozen=True, eq=False)
class GridField:
    """A surveyed 2-D grid of 3-axis readings interpolated over the plan (e.g. the KAIST N1 7F grid).

    Linear on the Delaunay triangulation of the grid points (continuous; exact at each point), the
    nearest point outside their hull.  The readings' axes are taken as the floor frame (x, y on the plan,
    z up), in the grid's own unit.

    Attributes
    ----------
    points_xy : ndarray (P, 2)
        Grid positions, m.
    values_floor : ndarray (P, 3)
        Field at each, floor frame, ``unit``.
    unit : str
    source : str
        Where the grid was read from (informative), with ``sha256`` of the file.
    """

    points_xy: np.ndarray
    values_floor: np.ndarray
    unit: str
    source: str = ""
    sha256: str = ""
    _interp: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        from scipy.spatial import Delaunay, cKDTree

        p = check_xy(self.points_xy)
        v = np.asarray(self.values_floor, dtype=np.float64)
        if v.shape != (p.shape[0], 3) or p.shape[0] < 3:
            raise ValueError(f"a grid needs >= 3 points with 3 values each, got {p.shape} and {v.shape}")
        object.__setattr__(self, "points_xy", p)
        object.__setattr__(self, "values_floor", v)
        tri = Delaunay(p)
        centroids = p[tri.simplices].mean(axis=1)
        object.__setattr__(self, "_interp", (tri, cKDTree(centroids), cKDTree(p)))

    def _weights(self, q: np.ndarray, corners: np.ndarray) -> np.ndarray:
        """Barycentric weights (..., 3) of points ``q`` (..., 2) in triangles ``corners`` (..., 3)."""
        a, b, c = (self.points_xy[corners[..., m]] for m in range(3))

        def cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
            return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

        area = cross(b - a, c - a)
        area = np.where(np.abs(area) > 1e-12, area, np.nan)
        wb, wc = cross(q - a, c - a) / area, cross(b - a, q - a) / area
        return np.stack([1.0 - wb - wc, wb, wc], axis=-1)

    def field_floor(self, xy: np.ndarray) -> np.ndarray:
        """The interpolated field at floor positions (N, 2) → (N, 3), floor frame, ``unit``.

        Barycentric on the Delaunay triangle holding each point (looked for first among the 12 whose
        centroids are nearest, then by scipy's search); the nearest grid point outside the hull."""
        p = check_xy(xy)
        tri, centroid_tree, point_tree = self._interp
        n = p.shape[0]
        k = min(12, tri.simplices.shape[0])
        near = centroid_tree.query(p, k=k)[1].reshape(n, k)
        w = self._weights(p[:, None, :], tri.simplices[near])  # (N, k, 3)
        holds = np.all(w >= -1e-9, axis=2)
        first = np.argmax(holds, axis=1)
        rows = np.arange(n)
        simplex = np.where(holds.any(axis=1), near[rows, first], -1)
        weights = w[rows, first]
        missing = np.flatnonzero(simplex < 0)
        if missing.size:  # a large triangle (across a courtyard) or outside the hull
            simplex[missing] = tri.find_simplex(p[missing])
            weights[missing] = self._weights(p[missing], tri.simplices[simplex[missing]])
        out = np.empty((n, 3))
        found = simplex >= 0
        out[found] = np.einsum("nk,nkj->nj", weights[found], self.values_floor[tri.simplices[simplex[found]]])
        if not np.all(found):
            out[~found] = self.values_floor[point_tree.query(p[~found])[1]]
        return out

    def to_json(self) -> str:
        """JSON with the grid itself (so a survey file rebuilds the field without the CSV) and checks."""
        xy = self.points_xy[np.linspace(0, self.points_xy.shape[0] - 1, CHECK_POINTS).astype(int)]
        return json.dumps(
            {
                "generator": GRID_GENERATOR,
                "params": {"unit": self.unit, "source": self.source, "sha256": self.sha256},
                "points_xy": self.points_xy.tolist(),
                "values_floor": self.values_floor.tolist(),
                "check": {"xy_m": xy.tolist(), "field_floor": self.field_floor(xy).tolist()},
            }
        )


def grid_field_from_csv(path: str, *, unit: str | None = None) -> GridField:
    """Read a grid CSV (x, y and three field columns, as ``magloc import survey`` reads them).

    Raises
    ------
    SessionError
        The file cannot be read, or has no usable rows.
    """
    from pathlib import Path

    from ..import_report import ImportReport
    from ..import_tables import SURVEY_COLUMNS, resolve_unit
    from ..table_reading import find_columns, numeric_rows, read_table

    source = Path(path)
    report = ImportReport(str(source))
    table = read_table(source, report, what="survey grid")
    indices, named_unit = find_columns(table, SURVEY_COLUMNS, ["x", "y", "mag_x", "mag_y", "mag_z"])
    unit = resolve_unit(source, unit, named_unit)
    values, _ = numeric_rows(table, indices, report)
    if values.shape[0] < 3:
        raise SessionError(source, f"a grid field needs at least 3 rows, got {values.shape[0]}")
    digest = hashlib.sha256(source.read_bytes()).hexdigest()
    try:
        return GridField(values[:, :2], values[:, 2:5], unit, source=source.name, sha256=digest)
    except ValueError as exc:  # e.g. all points on one line: no triangulation
        raise SessionError(source, f"cannot interpolate the grid: {exc}") from None


# ----------------------------------------------------------------------------------------- round trip


def _check(field_: FieldOnFloor, data: dict[str, Any]) -> None:
    check = data.get("check")
    if check is None:
        return
    want = np.asarray(check["field_floor"], dtype=np.float64)
    got = field_.field_floor(np.asarray(check["xy_m"], dtype=np.float64))
    if want.shape != got.shape or not np.allclose(want, got, rtol=0.0, atol=1e-9):
        raise ValueError(
            "the rebuilt floor field differs from the one stored (generator or numpy random streams "
            f"changed); max difference {np.max(np.abs(want - got)):.3g}"
        )


def floor_field_from_json(text: str) -> FloorField | GridField:
    """Rebuild a floor field from its ``to_json``; ValueError if it cannot be reproduced."""
    try:
        data = json.loads(text)
        generator = data.get("generator")
        params = dict(data["params"])
    except (ValueError, TypeError, KeyError, AttributeError) as exc:
        raise ValueError(f"simulator metadata is not valid JSON of floor-field parameters: {exc}") from None
    try:
        if generator == FLOOR_GENERATOR:
            built: FloorField | GridField = make_floor_field(
                data["lines"],
                seed=int(params["seed"]),
                earth_magnitude=float(params["earth_magnitude"]),
                inclination_deg=float(params["inclination_deg"]),
                azimuth_deg=float(params["azimuth_deg"]),
                anomaly_scale=float(params["anomaly_scale"]),
                sharp_per_m=float(params["sharp_per_m"]),
            )
        elif generator == GRID_GENERATOR:
            built = GridField(
                np.asarray(data["points_xy"], dtype=np.float64),
                np.asarray(data["values_floor"], dtype=np.float64),
                str(params["unit"]),
                source=str(params.get("source", "")),
                sha256=str(params.get("sha256", "")),
            )
        else:
            raise ValueError(
                f"simulator metadata comes from generator {generator!r}; a floor field is "
                f"{FLOOR_GENERATOR!r} or {GRID_GENERATOR!r}"
            )
    except (KeyError, TypeError) as exc:
        raise ValueError(f"simulator metadata lacks floor-field parameter {exc}") from None
    _check(built, data)
    return built


def floor_field_from_survey(floor: Any, *, source: str | None = None) -> FloorField | GridField:
    """The field a simulated floor survey was made from (its ``metadata["simulator"]``).

    Parameters
    ----------
    floor : sessions.floor.Floor
        Made by ``magloc simulate survey --floor`` (:func:`sessions.sim.floor_layouts.simulate_floor_survey`).
    source : str, optional
        Where it came from (a path), for the error message.

    Raises
    ------
    SessionError
        The floor was not simulated, or its field cannot be rebuilt.
    """
    where = source if source is not None else f"floor {floor.name!r}"
    built = rebuilt_from_metadata(floor.metadata, where, floor_field_from_json)
    if built.unit != floor.unit:
        raise SessionError(where, f"its field is in {built.unit} but the survey in {floor.unit}")
    return built


__all__ = [
    "FLOOR_GENERATOR",
    "GRID_GENERATOR",
    "FieldOnFloor",
    "FloorField",
    "GridField",
    "check_xy",
    "floor_field_from_json",
    "floor_field_from_survey",
    "grid_field_from_csv",
    "make_floor_field",
]
