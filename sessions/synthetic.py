"""The synthetic world: a simulated corridor field, its survey, and a belt-worn walker.

The models, their parameters and equations are documented in ``docs/simulator.md``.  Everything is
reproducible from integer seeds; each random stream is ``numpy.random.default_rng([seed, TAG])`` with a
tag per purpose (corridor, survey, person, walk), so one seed can serve all of them independently.
Magnetic values are in a.u. (Xsens arbitrary units), accelerations in m/s², rates in rad/s.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.spatial.transform import Rotation

from .errors import SessionError
from .model import Survey, Walk, WalkTruth

_log = logging.getLogger(__name__)

GRAVITY = 9.81
"""Gravity magnitude used by the simulator, m/s²."""

GENERATOR = "magloc.synthetic.corridor/1"
"""Identifies the corridor generator; stored with a simulated survey so a walk can rebuild the field."""

# Seed-stream tags: default_rng([seed, TAG]) keeps the purposes independent for the same seed.
_TAG_CORRIDOR = 0x636F72
_TAG_SURVEY = 0x737572
_TAG_PERSON = 0x706572
_TAG_WALK = 0x77616C

# Smooth anomaly components: (bump spacing m, width range m (Gaussian sigma), per-axis std a.u. at
# anomaly_scale 1).  The short one gives the 1–3 m cell-to-cell variation, the long one a building-scale
# drift of the field along the corridor.
_SMOOTH_COMPONENTS = (
    (0.30, (0.5, 1.3), (0.040, 0.040, 0.045)),
    (2.00, (4.0, 6.0), (0.012, 0.012, 0.015)),
)
_BUMP_REACH_SIGMAS = 6.0  # a Gaussian bump is evaluated within ±6 sigma (exp(-18) ≈ 1.5e-8 beyond)
_SHARP_PER_M = 1.0 / 15.0  # default density of sharp anomalies
_SHARP_KINDS = ("extinguisher", "door")
_EXTINGUISHER_PROBABILITY = 0.6

# Walker waveform constants (documented in docs/simulator.md).
_VERTICAL_DISPLACEMENT_M = 0.022  # trunk vertical oscillation amplitude; a_v = this · (2π cadence)²
_LATERAL_ACC = 0.8  # m/s², at stride frequency
_FORWARD_MODULATION = 0.10  # v = v_mean (1 + k cos 2πφ)
_PEAK_HEADROOM = 1.0  # m/s²: the smooth part of ‖acc‖ at a strike stays this far below y_a,max,j
_GAIT_RAMP = 0.7  # speed at the first strike of a leg (and the one before its last), relative to cruise
_RAMP_LOST_STEPS = 1.5  # distance (in steps) the two ramps lose against cruising speed
_SHORT_STEP_PEAK = (2.0, 3.0)  # m/s² above gravity: the floor of the peak of a leg's first or last step
_MIN_TYPICAL_PEAK = GRAVITY + 3.0  # step_length_m / alpha must reach this
_TURN_PEAK_RANGE = (11.0, 13.0)  # m/s², peaks of the short in-place steps while turning
_TURN_ENVELOPE = 0.3  # vertical oscillation while turning, relative to walking
_SHOCK_SIGMA_S = (0.013, 0.022)  # heel-strike shock width (Gaussian sigma; FWHM 30–52 ms)
_SHOCK_BACKWARD = 0.25  # the shock direction: up and this much backwards (deceleration at strike)
_CADENCE_JITTER = 0.03  # relative sd of the step period
_LEG_HEADING_SD_DEG = 1.5  # body yaw relative to the corridor axis, per leg
_MIN_RATE_HZ = 20.0
_BAR_ACC_NOISE = 0.02  # m/s², the bar's accelerometer noise (sd per axis)
_BAR_GYR_NOISE = 0.003  # rad/s, the bar's gyroscope noise


def _rng(seed_or_rng: int | np.random.Generator, tag: int) -> np.random.Generator:
    if isinstance(seed_or_rng, np.random.Generator):
        return seed_or_rng
    return np.random.default_rng([int(seed_or_rng), tag])


def _rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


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


# ------------------------------------------------------------------------------------------- corridor


@dataclass(frozen=True, eq=False)
class CorridorField:
    """The magnetic field along a straight corridor, navigation frame, a.u.

    Built by :func:`make_corridor`; the construction parameters (``seed`` ... ``n_sharp``) are enough to
    rebuild it (:meth:`to_json`, :func:`corridor_from_json`).  The arrays are the drawn anomalies.

    Attributes
    ----------
    length_m : float
        Corridor length, m.  The field is defined (and statistically uniform) on [0, length_m]; it can be
        evaluated anywhere, and decays to the earth field a few metres beyond the ends.
    seed, earth_magnitude, inclination_deg, azimuth_deg, anomaly_scale : see :func:`make_corridor`.
    n_sharp : int
        Number of sharp anomalies (fire extinguishers and steel doors).
    earth_nav : ndarray, shape (3,)
        The uniform earth field, a.u.
    bump_centres_m, bump_widths_m : ndarray, shape (K,)
        Centres (sorted) and Gaussian sigmas of the smooth-anomaly bumps, m.
    bump_amplitudes : ndarray, shape (K, 3)
        Vector amplitude of each bump, a.u.
    bump_component : ndarray of int, shape (K,)
        Which smooth component (0 = short, 1 = long correlation) each bump belongs to.
    sharp_kind : tuple of str, length S
        ``"extinguisher"`` (a magnetic dipole beside the path) or ``"door"`` (a plateau).
    sharp_position_m : ndarray, shape (S,)
        Where each sharp anomaly sits along the corridor, m.
    sharp_size_m : ndarray, shape (S,)
        Dipole distance from the sensor path (≈ the bump's width), or door width, m.
    sharp_vector : ndarray, shape (S, 3)
        Dipole moment (a.u. · m³) or the door's field change (a.u.).
    sharp_offset_dir : ndarray, shape (S, 3)
        Unit vector from the sensor path to the dipole (perpendicular to x); zero for doors.
    """

    length_m: float
    seed: int
    earth_magnitude: float
    inclination_deg: float
    azimuth_deg: float
    anomaly_scale: float
    n_sharp: int
    earth_nav: np.ndarray = field(repr=False)
    bump_centres_m: np.ndarray = field(repr=False)
    bump_widths_m: np.ndarray = field(repr=False)
    bump_amplitudes: np.ndarray = field(repr=False)
    bump_component: np.ndarray = field(repr=False)
    sharp_kind: tuple[str, ...] = field(repr=False, default=())
    sharp_position_m: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    sharp_size_m: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    sharp_vector: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 3)))
    sharp_offset_dir: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 3)))

    def field_nav(self, x_m: np.ndarray | float) -> np.ndarray:
        """The field at positions along the corridor.

        Parameters
        ----------
        x_m : array_like, shape (N,) (or a scalar)
            Positions, metres from the outer edge of cell 1.

        Returns
        -------
        ndarray, shape (N, 3) (or (3,) for a scalar)
            Field, navigation frame, a.u.
        """
        x = _check_positions(x_m)
        out = self.earth_nav[None, :] + self.anomaly_nav(x)
        return out[0] if np.ndim(x_m) == 0 else out

    def field_nav_each(self, x_m: np.ndarray) -> np.ndarray:
        """The field at each position exactly as ``field_nav`` gives it for that position alone, (N, 3).

        Vectorised over the positions, and equal bit for bit to ``field_nav([x])[0]`` for each x: BLAS
        rounds a dipole's 3-term dot product differently for one position (a dot) than for many (a
        matrix-vector product), and the survey has always evaluated its cells one at a time.
        """
        x = np.atleast_1d(_check_positions(x_m))
        return self.earth_nav[None, :] + self._anomaly(x, one_at_a_time=True)

    def anomaly_nav(self, x_m: np.ndarray) -> np.ndarray:
        """The building's contribution (field minus earth field), shape (N, 3), a.u."""
        return self._anomaly(np.atleast_1d(np.asarray(x_m, dtype=np.float64)), one_at_a_time=False)

    def _anomaly(self, x: np.ndarray, *, one_at_a_time: bool) -> np.ndarray:
        out = np.zeros((x.shape[0], 3))
        for component in np.unique(self.bump_component):
            sel = self.bump_component == component
            out += _sum_bumps(x, self.bump_centres_m[sel], self.bump_widths_m[sel], self.bump_amplitudes[sel])
        for i, kind in enumerate(self.sharp_kind):
            if kind == "extinguisher":
                out += _dipole_field(
                    x,
                    self.sharp_position_m[i],
                    self.sharp_size_m[i],
                    self.sharp_offset_dir[i],
                    self.sharp_vector[i],
                    one_at_a_time=one_at_a_time,
                )
            else:
                out += (
                    _door_profile(x, self.sharp_position_m[i], self.sharp_size_m[i])[:, None]
                    * self.sharp_vector[i][None, :]
                )
        return out

    def params(self) -> dict[str, Any]:
        """The construction parameters, enough for :func:`make_corridor` to rebuild this field."""
        return {
            "length_m": self.length_m,
            "seed": self.seed,
            "earth_magnitude": self.earth_magnitude,
            "inclination_deg": self.inclination_deg,
            "azimuth_deg": self.azimuth_deg,
            "anomaly_scale": self.anomaly_scale,
            "n_sharp": self.n_sharp,
        }

    def to_json(self) -> str:
        """JSON of the generator name, the parameters, the sharp anomalies (for reading) and check values."""
        xs = np.linspace(0.0, self.length_m, 5)
        return json.dumps(
            {
                "generator": GENERATOR,
                "params": self.params(),
                "sharp": [
                    {"kind": k, "position_m": round(float(p), 3), "size_m": round(float(s), 3)}
                    for k, p, s in zip(self.sharp_kind, self.sharp_position_m, self.sharp_size_m, strict=True)
                ],
                "check": {"x_m": xs.tolist(), "field_nav": self.field_nav(xs).tolist()},
            }
        )


def _check_positions(x_m: np.ndarray | float) -> np.ndarray:
    """``x_m`` as float64, shape (N,) or (); ValueError for other shapes and for NaN or inf."""
    x = np.asarray(x_m, dtype=np.float64)
    if np.atleast_1d(x).ndim != 1:
        raise ValueError(f"Expected `x_m` to have shape (N,), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("`x_m` holds NaN or infinite positions")
    return x


def _sum_bumps(
    x: np.ndarray, centres: np.ndarray, widths: np.ndarray, amps: np.ndarray, chunk: int = 20000
) -> np.ndarray:
    """Σ_k a_k exp(−(x − c_k)² / (2 σ_k²)), each bump evaluated only within ±6 σ_k; (N, 3)."""
    out = np.zeros((x.shape[0], 3))
    if centres.size == 0 or x.size == 0:
        return out
    reach = _BUMP_REACH_SIGMAS * float(widths.max())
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
        w = np.where(valid & (np.abs(d) <= _BUMP_REACH_SIGMAS), np.exp(-0.5 * d * d), 0.0)
        out[sl] = np.einsum("nw,nwk->nk", w, amps[idx])
    return out


def _dipole_field(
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


def _door_profile(x: np.ndarray, position_m: float, width_m: float, edge_m: float = 0.08) -> np.ndarray:
    """A plateau of height 1 and width ``width_m`` centred at ``position_m`` with tanh edges; (N,)."""
    half = 0.5 * width_m
    return 0.5 * (np.tanh((x - position_m + half) / edge_m) - np.tanh((x - position_m - half) / edge_m))


def make_corridor(
    length_m: float,
    *,
    seed: int,
    earth_magnitude: float = 0.65,
    inclination_deg: float = 50.0,
    azimuth_deg: float = 30.0,
    anomaly_scale: float = 1.0,
    n_sharp: int | None = None,
) -> CorridorField:
    """Draw a corridor field: earth field + smooth random anomalies + sharp ones.

    Parameters
    ----------
    length_m : float
        Corridor length, m (e.g. 60 cells · 1.495 m = 89.7 m).
    seed : int
        Everything is drawn from ``default_rng([seed, corridor tag])``.
    earth_magnitude : float
        |earth field|, a.u.  0.65 mimics the paper's Fig. 8 (|z_sig| ≈ 0.55–0.75).
    inclination_deg, azimuth_deg : float
        Dip of the earth field and azimuth of the corridor axis from magnetic north, degrees.
    anomaly_scale : float
        Multiplies every anomaly (0 = the earth field alone).
    n_sharp : int or None
        Number of sharp anomalies; None = round(length_m / 15).

    Returns
    -------
    CorridorField
    """
    if not (np.isfinite(length_m) and length_m > 0):
        raise ValueError(f"corridor length must be positive, got {length_m}")
    if not (earth_magnitude > 0):
        raise ValueError(f"earth magnitude must be positive, got {earth_magnitude}")
    if not (anomaly_scale >= 0):
        raise ValueError(f"anomaly scale must be >= 0, got {anomaly_scale}")
    if n_sharp is None:
        n_sharp = int(round(length_m * _SHARP_PER_M))
    if n_sharp < 0:
        raise ValueError(f"n_sharp must be >= 0, got {n_sharp}")
    rng = _rng(seed, _TAG_CORRIDOR)
    centres, widths, amps, components = [], [], [], []
    for component, (spacing, (w_lo, w_hi), stds) in enumerate(_SMOOTH_COMPONENTS):
        margin = _BUMP_REACH_SIGMAS * w_hi
        grid = np.arange(-margin, length_m + margin + spacing, spacing)
        c = grid + rng.uniform(-0.5, 0.5, grid.shape) * spacing
        w = rng.uniform(w_lo, w_hi, grid.shape)
        # Equal expected variance per bump: Var = (1/spacing) · E[s² σ √π] = std².
        s = np.asarray(stds)[None, :] / np.sqrt(w[:, None] * np.sqrt(np.pi) / spacing)
        centres.append(c)
        widths.append(w)
        components.append(np.full(grid.shape, component, dtype=np.int64))
        amps.append(rng.normal(size=(grid.shape[0], 3)) * s * anomaly_scale)
    c_all = np.concatenate(centres)
    order = np.argsort(c_all)
    kinds: list[str] = []
    pos = rng.uniform(0.0, length_m, n_sharp)
    sizes = np.zeros(n_sharp)
    vectors = np.zeros((n_sharp, 3))
    offsets = np.zeros((n_sharp, 3))
    for i in range(n_sharp):
        if rng.uniform() < _EXTINGUISHER_PROBABILITY:
            kinds.append("extinguisher")
            sizes[i] = rng.uniform(0.3, 0.6)
            ang = rng.uniform(0.0, 2.0 * np.pi)
            offsets[i] = [0.0, np.cos(ang), np.sin(ang)]
            m = rng.normal(size=3)
            m /= np.linalg.norm(m)
            probe = np.linspace(pos[i] - 4 * sizes[i], pos[i] + 4 * sizes[i], 401)
            peak = np.linalg.norm(_dipole_field(probe, pos[i], sizes[i], offsets[i], m), axis=1).max()
            vectors[i] = m * rng.uniform(0.1, 0.3) * anomaly_scale / peak
        else:
            kinds.append("door")
            sizes[i] = rng.uniform(0.8, 1.2)
            d = rng.normal(size=3)
            vectors[i] = d / np.linalg.norm(d) * rng.uniform(0.05, 0.15) * anomaly_scale
    return CorridorField(
        length_m=float(length_m),
        seed=int(seed),
        earth_magnitude=float(earth_magnitude),
        inclination_deg=float(inclination_deg),
        azimuth_deg=float(azimuth_deg),
        anomaly_scale=float(anomaly_scale),
        n_sharp=int(n_sharp),
        earth_nav=earth_field_nav(earth_magnitude, inclination_deg, azimuth_deg),
        bump_centres_m=c_all[order],
        bump_widths_m=np.concatenate(widths)[order],
        bump_amplitudes=np.concatenate(amps)[order],
        bump_component=np.concatenate(components)[order],
        sharp_kind=tuple(kinds),
        sharp_position_m=pos,
        sharp_size_m=sizes,
        sharp_vector=vectors,
        sharp_offset_dir=offsets,
    )


def corridor_from_json(text: str) -> CorridorField:
    """Rebuild a field from :meth:`CorridorField.to_json`; ValueError if it cannot be reproduced."""
    try:
        data = json.loads(text)
        generator = data.get("generator")
        params = dict(data["params"])
    except (ValueError, TypeError, KeyError, AttributeError) as exc:
        raise ValueError(f"simulator metadata is not valid JSON of corridor parameters: {exc}") from None
    if generator != GENERATOR:
        raise ValueError(
            f"simulator metadata comes from generator {generator!r}; this magloc has {GENERATOR!r}"
        )
    try:
        corridor = make_corridor(
            float(params["length_m"]),
            seed=int(params["seed"]),
            earth_magnitude=float(params["earth_magnitude"]),
            inclination_deg=float(params["inclination_deg"]),
            azimuth_deg=float(params["azimuth_deg"]),
            anomaly_scale=float(params["anomaly_scale"]),
            n_sharp=int(params["n_sharp"]),
        )
    except (KeyError, TypeError) as exc:
        raise ValueError(f"simulator metadata lacks corridor parameter {exc}") from None
    check = data.get("check")
    if check is not None:
        want = np.asarray(check["field_nav"], dtype=np.float64)
        got = corridor.field_nav(np.asarray(check["x_m"], dtype=np.float64))
        if want.shape != got.shape or not np.allclose(want, got, rtol=0.0, atol=1e-9):
            raise ValueError(
                "the rebuilt corridor field differs from the one stored (generator or numpy "
                f"random streams changed); max difference {np.max(np.abs(want - got)):.3g} a.u."
            )
    return corridor


def corridor_from_survey(survey: Survey, *, source: str | None = None) -> CorridorField:
    """The corridor field a simulated survey was made from.

    Parameters
    ----------
    survey : Survey
        Made by :func:`simulate_survey` (its ``metadata["simulator"]`` holds the field parameters).
    source : str, optional
        Where the survey came from (a path), for the error message.

    Raises
    ------
    SessionError
        The survey was not simulated, or its field cannot be rebuilt.
    """
    where = source if source is not None else f"survey {survey.corridor!r}"
    text = survey.metadata.get("simulator")
    if text is None:
        raise SessionError(
            where,
            "was not made by the simulator (no 'simulator' metadata); "
            "a walk can only be simulated over a simulated survey",
        )
    try:
        corridor = corridor_from_json(text)
    except ValueError as exc:
        raise SessionError(where, str(exc)) from None
    if survey.length_m > corridor.length_m + 1e-6:
        raise SessionError(
            where,
            f"its {survey.n_cells} cells of {survey.cell_length_m} m ({survey.length_m:.3f} m) "
            f"exceed the simulated corridor of {corridor.length_m:.3f} m",
        )
    return corridor


# --------------------------------------------------------------------------------------------- survey


def bar_samples(
    field: CorridorField,
    x_m: float,
    n: int,
    *,
    rate_hz: float,
    noise_au: float,
    rng: np.random.Generator,
    drift_au: float = 0.0005,
    acc_noise: float = _BAR_ACC_NOISE,
    gyr_noise: float = _BAR_GYR_NOISE,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the sensor on the plastic bar reads standing at ``x_m`` (axes = navigation frame).

    Parameters
    ----------
    field : CorridorField
    x_m : float
        Position along the corridor, m.
    n : int
        Number of samples.
    rate_hz : float
        Sample rate (sets the drift's time base).
    noise_au : float
        White magnetometer noise, sd per axis, a.u.
    rng : numpy.random.Generator
    drift_au : float
        Sd per axis of a slow linear drift's end-to-end change over the record (zero-mean over it).
    acc_noise, gyr_noise : float
        White accelerometer (m/s²) and gyroscope (rad/s) noise, sd per axis.

    Returns
    -------
    acc : ndarray, shape (n, 3)
        (0, 0, g) + noise, m/s².
    gyr : ndarray, shape (n, 3)
        Noise, rad/s.
    mag : ndarray, shape (n, 3)
        field_nav(x) + drift + noise, a.u.
    """
    if n < 1:
        raise ValueError(f"need at least one sample, got n={n}")
    if not (rate_hz > 0):
        raise ValueError(f"rate must be positive, got {rate_hz}")
    z = field.field_nav(np.array([float(x_m)]))[0]
    return _bar_readings(
        z, n, noise_au=noise_au, rng=rng, drift_au=drift_au, acc_noise=acc_noise, gyr_noise=gyr_noise
    )


def _bar_readings(
    z_nav: np.ndarray,
    n: int,
    *,
    noise_au: float,
    rng: np.random.Generator,
    drift_au: float,
    acc_noise: float,
    gyr_noise: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`bar_samples` for a known field value ``z_nav`` (3,), a.u.: (acc, gyr, mag), each (n, 3)."""
    ramp = (np.arange(n) - 0.5 * (n - 1)) / max(n - 1, 1)  # −0.5 … 0.5, mean zero
    drift = ramp[:, None] * rng.normal(0.0, drift_au, 3)[None, :]
    mag = z_nav[None, :] + drift + rng.normal(0.0, noise_au, (n, 3))
    acc = np.array([0.0, 0.0, GRAVITY])[None, :] + rng.normal(0.0, acc_noise, (n, 3))
    gyr = rng.normal(0.0, gyr_noise, (n, 3))
    return acc, gyr, mag


def simulate_survey(
    field: CorridorField,
    *,
    n_cells: int,
    cell_length_m: float,
    samples: int = 1000,
    noise_au: float = 0.004,
    rate_hz: float = 100.0,
    seed: int,
    corridor: str = "simulated",
    drift_au: float = 0.0005,
) -> Survey:
    """Survey the simulated corridor: ``samples`` bar readings at each cell centre, averaged.

    Parameters
    ----------
    field : CorridorField
        Must be at least ``n_cells · cell_length_m`` long.
    n_cells : int
    cell_length_m : float
        G, m.
    samples : int
        Readings per cell (1000 = 10 s at 100 Hz, as in the paper).
    noise_au, rate_hz, drift_au : float
        See :func:`bar_samples`.
    seed : int
        The noise stream (independent of the corridor's, even for the same number).
    corridor : str
        Name stored in the survey.

    Returns
    -------
    Survey
        signature = per-cell mean, std = per-axis sample std (ddof=1), count = samples; metadata
        ``simulator`` = :meth:`CorridorField.to_json`, ``simulator_survey`` = these options as JSON.
    """
    if n_cells < 1:
        raise ValueError(f"need at least one cell, got {n_cells}")
    if not (cell_length_m > 0):
        raise ValueError(f"cell length must be positive, got {cell_length_m}")
    if samples < 2:
        raise ValueError(f"need at least 2 samples per cell, got {samples}")
    if n_cells * cell_length_m > field.length_m + 1e-6:
        raise ValueError(
            f"{n_cells} cells of {cell_length_m} m ({n_cells * cell_length_m:.3f} m) exceed the "
            f"corridor field's {field.length_m:.3f} m"
        )
    rng = _rng(seed, _TAG_SURVEY)
    if not (rate_hz > 0):
        raise ValueError(f"rate must be positive, got {rate_hz}")
    centres = (np.arange(n_cells) + 0.5) * cell_length_m
    # The field at all centres in one pass (the same numbers as cell by cell), then the readings of
    # each cell in order from the one random stream.
    z_cells = field.field_nav_each(centres)
    mean = np.empty((n_cells, 3))
    std = np.empty((n_cells, 3))
    for i in range(n_cells):
        _, _, mag = _bar_readings(
            z_cells[i],
            samples,
            noise_au=noise_au,
            rng=rng,
            drift_au=drift_au,
            acc_noise=_BAR_ACC_NOISE,
            gyr_noise=_BAR_GYR_NOISE,
        )
        mean[i] = mag.mean(axis=0)
        std[i] = mag.std(axis=0, ddof=1)
    options = {
        "seed": int(seed),
        "samples": int(samples),
        "noise_au": float(noise_au),
        "rate_hz": float(rate_hz),
        "drift_au": float(drift_au),
    }
    return Survey(
        corridor=corridor,
        cell_length_m=float(cell_length_m),
        signature_nav=mean,
        std_nav=std,
        count=np.full(n_cells, samples, dtype=np.int64),
        unit="a.u.",
        device="simulated MTi",
        metadata={
            "simulator": field.to_json(),
            "simulator_survey": json.dumps(options),
            "source": "simulator",
        },
    )


# --------------------------------------------------------------------------------------------- person


def mount_rotation(yaw_deg: float, tilt_deg: float = 0.0, tilt_azimuth_deg: float = 0.0) -> np.ndarray:
    """R_mount for a belt sensor whose x axis points up, walking right (towards increasing cells).

    ``R_mount = T · B0 · Rz(yaw)ᵀ`` (nav → body): Rz(yaw)ᵀ turns nav into a belt frame whose x axis is
    horizontal at ``yaw`` counter-clockwise from the walking direction; B0 maps belt (x, y, z) to sensor
    axes x = belt z (up), y = −belt y, z = belt x (out of the belt); T tilts the sensor by ``tilt_deg``
    about the body axis (0, cos a, sin a), a = ``tilt_azimuth_deg``.

    Returns
    -------
    ndarray, shape (3, 3)
        A rotation; ``R_mount @ (0, 0, 1)`` = b_z, the up direction in body (≈ body x).
    """
    b0 = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
    a = np.radians(tilt_azimuth_deg)
    axis = np.array([0.0, np.cos(a), np.sin(a)])
    tilt = Rotation.from_rotvec(np.radians(tilt_deg) * axis).as_matrix()
    return tilt @ b0 @ _rot_z(np.radians(yaw_deg)).T


@dataclass(frozen=True, eq=False)
class Person:
    """A walker wearing the sensor on the belt.

    Attributes
    ----------
    label : str
    alpha : float
        α of eq. (10): step length = α · y_a,max, metres per m/s² (0.035–0.047 for a belt).
    hard_iron_body : ndarray, shape (3,)
        h of eq. (1), body frame, a.u.
    R_mount : ndarray, shape (3, 3)
        C of eq. (1) (nav → body) while walking right, without sway; see :func:`mount_rotation`.
    step_length_m, step_length_sd_m : float
        Mean and sd of the true step length, m.
    cadence_hz : float
        Steps per second.
    step_residual_m : float
        Sd of the zero-mean length the α-model misses per step, m: y_a,max,j = (L_j − r_j) / α.
    sway_deg : float
        Trunk roll amplitude at stride frequency, degrees (pitch and yaw sway are 0.7 of it).
    mounting : str
        Free-form description (stored in the walk's truth).
    """

    label: str
    alpha: float
    hard_iron_body: np.ndarray
    R_mount: np.ndarray
    step_length_m: float = 0.7
    step_length_sd_m: float = 0.04
    cadence_hz: float = 1.9
    step_residual_m: float = 0.03
    sway_deg: float = 3.0
    mounting: str = "belt, sensor x axis up"

    def __post_init__(self) -> None:
        h = np.asarray(self.hard_iron_body, dtype=np.float64)
        if h.shape != (3,):
            raise ValueError(f"Expected `hard_iron_body` to have shape (3,), got {h.shape}")
        r = np.asarray(self.R_mount, dtype=np.float64)
        if r.shape != (3, 3):
            raise ValueError(f"Expected `R_mount` to have shape (3, 3), got {r.shape}")
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or np.linalg.det(r) <= 0:
            raise ValueError(f"`R_mount` is not a rotation matrix (det {np.linalg.det(r):.4f})")
        object.__setattr__(self, "hard_iron_body", h)
        object.__setattr__(self, "R_mount", r)
        checks = {"alpha": self.alpha, "step_length_m": self.step_length_m, "cadence_hz": self.cadence_hz}
        for name, value in checks.items():
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"`{name}` must be positive, got {value}")
        for name, value in {
            "step_length_sd_m": self.step_length_sd_m,
            "step_residual_m": self.step_residual_m,
            "sway_deg": self.sway_deg,
        }.items():
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"`{name}` must be >= 0, got {value}")

    @property
    def b_z_body(self) -> np.ndarray:
        """The up direction in body coordinates, R_mount · (0, 0, 1) (the paper's b_z, eq. (5))."""
        return self.R_mount[:, 2].copy()


def random_person(rng: np.random.Generator | int, label: str = "P") -> Person:
    """A plausible belt-wearing walker (parameter ranges in docs/simulator.md)."""
    rng = _rng(rng, _TAG_PERSON)
    alpha = rng.uniform(0.035, 0.047)
    step = float(np.clip(alpha * rng.uniform(15.0, 19.0), 0.58, 0.82))
    direction = rng.normal(size=3)
    h = direction / np.linalg.norm(direction) * rng.uniform(0.1, 0.8)
    yaw, tilt, tilt_az = rng.uniform(-180.0, 180.0), rng.uniform(1.0, 5.0), rng.uniform(0.0, 360.0)
    return Person(
        label=label,
        alpha=float(alpha),
        hard_iron_body=h,
        R_mount=mount_rotation(yaw, tilt, tilt_az),
        step_length_m=step,
        step_length_sd_m=float(rng.uniform(0.03, 0.05)),
        cadence_hz=float(rng.uniform(1.7, 2.1)),
        step_residual_m=float(rng.uniform(0.02, 0.04)),
        sway_deg=float(rng.uniform(2.0, 4.0)),
        mounting=f"belt, sensor x axis up, yaw offset {yaw:.1f} deg, tilt {tilt:.1f} deg",
    )


# The paper's Table 1 (height, cm) and Table 3 (α̂, ĥ) for persons A–I; B–H wore the same belt.
_PAPER_PERSONS = (
    ("A", 179, 0.042, (0.12, -0.14, 0.06), False),
    ("B", 169, 0.042, (-0.37, 0.47, -0.33), True),
    ("C", 181, 0.047, (-0.30, 0.48, -0.38), True),
    ("D", 163, 0.042, (-0.34, 0.44, -0.39), True),
    ("E", 176, 0.047, (-0.28, 0.50, -0.44), True),
    ("F", 169, 0.046, (-0.26, 0.59, -0.38), True),
    ("G", 158, 0.040, (-0.26, 0.45, -0.72), True),
    ("H", 172, 0.035, (-0.21, 0.49, -0.67), True),
    ("I", 155, 0.042, (0.20, -0.12, 0.09), False),
)


def paper_persons(seed: int) -> list[Person]:
    """Nine walkers like the paper's persons A–I: its Table 3 α̂ and ĥ taken as the true α and h.

    Step length = 0.415 · height (Table 1); B–H share one belt mounting (yaw within ±5° of a common
    one), A and I wear the sensor inside the trousers (their own yaw).  Cadence, sd, residual, sway and
    tilt are drawn from ``seed``.
    """
    rng = _rng(seed, _TAG_PERSON)
    belt_yaw = rng.uniform(-180.0, 180.0)
    persons = []
    for label, height_cm, alpha, h, same_belt in _PAPER_PERSONS:
        yaw = belt_yaw + rng.normal(0.0, 2.5) if same_belt else rng.uniform(-180.0, 180.0)
        tilt, tilt_az = rng.uniform(1.0, 5.0), rng.uniform(0.0, 360.0)
        where = "military belt" if same_belt else "inside the trousers at the belt"
        persons.append(
            Person(
                label=label,
                alpha=alpha,
                hard_iron_body=np.array(h),
                R_mount=mount_rotation(yaw, tilt, tilt_az),
                step_length_m=0.415 * height_cm / 100.0,
                step_length_sd_m=float(rng.uniform(0.03, 0.05)),
                cadence_hz=float(rng.uniform(1.7, 2.1)),
                step_residual_m=float(rng.uniform(0.02, 0.04)),
                sway_deg=float(rng.uniform(2.0, 4.0)),
                mounting=f"{where}, sensor x axis up, yaw offset {yaw:.1f} deg, tilt {tilt:.1f} deg",
            )
        )
    return persons


# ---------------------------------------------------------------------------------------------- route


def parse_route(text: str) -> list[tuple[int, int]]:
    """``"1-60,60-1"`` → ``[(1, 60), (60, 1)]``; ValueError naming the bad leg."""
    legs: list[tuple[int, int]] = []
    if not text.strip():
        raise ValueError("empty route; expected legs like '1-60,60-1'")
    for part in text.split(","):
        bits = part.strip().split("-")
        try:
            if len(bits) != 2:
                raise ValueError
            a, b = int(bits[0]), int(bits[1])
        except ValueError:
            raise ValueError(
                f"route leg {part.strip()!r} is not FROM-TO with cell numbers, e.g. '1-60'"
            ) from None
        if a < 1 or b < 1:
            raise ValueError(f"route leg {part.strip()!r}: cell numbers start at 1")
        if a == b:
            raise ValueError(f"route leg {part.strip()!r} goes nowhere (from and to are the same cell)")
        legs.append((a, b))
    return legs


def format_route(route: list[tuple[int, int]]) -> str:
    """``[(1, 60), (60, 1)]`` → ``"1-60,60-1"``."""
    return ",".join(f"{a}-{b}" for a, b in route)


def leg_endpoints_m(leg: tuple[int, int], cell_length_m: float) -> tuple[float, float]:
    """Start and end position of a leg: a→b walks from the outer edge of cell a to the outer edge of cell b.

    Rightwards (a < b): (a − 1) G → b G; leftwards (a > b): a G → (b − 1) G.
    """
    a, b = leg
    if a < b:
        return (a - 1) * cell_length_m, b * cell_length_m
    return a * cell_length_m, (b - 1) * cell_length_m


def check_route(route: list[tuple[int, int]], n_cells: int, cell_length_m: float) -> None:
    """ValueError unless every cell is in 1..n_cells and each leg starts where the previous one ended."""
    if not route:
        raise ValueError("the route has no legs")
    for a, b in route:
        for cell in (a, b):
            if not 1 <= cell <= n_cells:
                raise ValueError(
                    f"route leg {a}-{b}: cell {cell} is outside the corridor's cells 1..{n_cells}"
                )
        if a == b:
            raise ValueError(f"route leg {a}-{b} goes nowhere")
    for prev, leg in zip(route[:-1], route[1:], strict=True):
        end = leg_endpoints_m(prev, cell_length_m)[1]
        start = leg_endpoints_m(leg, cell_length_m)[0]
        if abs(end - start) > 1e-9:
            raise ValueError(
                f"route leg {leg[0]}-{leg[1]} starts at {start:.3f} m but leg {prev[0]}-{prev[1]} "
                f"ended at {end:.3f} m; legs must connect (e.g. 1-60,60-1)"
            )


# ----------------------------------------------------------------------------------------------- walk


class _Knots:
    """Piecewise-linear knots (time, value) with strictly increasing times."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.v: list[float] = []

    def add(self, t: float, v: float) -> int:
        """Append a knot (or overwrite the last one's value if ``t`` is not later); returns its index."""
        if self.t and t <= self.t[-1] + 1e-9:
            self.v[-1] = v
        else:
            self.t.append(t)
            self.v.append(v)
        return len(self.t) - 1

    def __call__(self, t: np.ndarray) -> np.ndarray:
        return np.interp(t, np.asarray(self.t), np.asarray(self.v))


@dataclass
class _Timeline:
    """The walk's schedule, built before any sample is made."""

    speed: _Knots = field(default_factory=_Knots)  # walking speed knots, m/s (PCHIP)
    phase: _Knots = field(default_factory=_Knots)  # step phase φ: integer at each strike
    env: _Knots = field(default_factory=_Knots)  # vertical-oscillation envelope (1 = walking)
    strike_k: list[int] = field(default_factory=list)  # sample index of each heel strike
    strike_turn: list[bool] = field(default_factory=list)
    strike_ramp: list[bool] = field(default_factory=list)  # the first or last step of a leg
    strike_leg: list[int] = field(default_factory=list)
    strike_env_knot: list[int] = field(default_factory=list)  # index of each strike's knot in ``env``
    leg_k: list[tuple[int, int]] = field(default_factory=list)  # (start sample, last-strike sample)
    leg_x: list[tuple[float, float]] = field(default_factory=list)
    turns: list[tuple[float, float, float]] = field(default_factory=list)  # (start s, end s, Δheading)
    heading0: float = 0.0
    t_end: float = 0.0


def simulate_walk(
    field: CorridorField,
    person: Person,
    *,
    route: list[tuple[int, int]],
    cell_length_m: float,
    rate_hz: float = 100.0,
    mag_noise_au: float = 0.005,
    acc_noise: float = 0.15,
    gyr_noise: float = 0.01,
    stand_s: float = 1.5,
    seed: int,
    end_stand_s: float = 1.0,
) -> Walk:
    """Simulate ``person`` walking ``route`` along the corridor with the sensor on the belt.

    Parameters
    ----------
    field : CorridorField
    person : Person
    route : list of (int, int)
        Legs in 1-based cell numbers; see :func:`leg_endpoints_m`.  Legs must connect; a reversal of
        direction between legs is a 180° turn in place.
    cell_length_m : float
        G, m.
    rate_hz : float
        Sample rate (>= 20 Hz).
    mag_noise_au, acc_noise, gyr_noise : float
        White noise sd per axis: a.u., m/s², rad/s.
    stand_s, end_stand_s : float
        Standing still before the first step and after the last, s.
    seed : int
        The walk's random stream (steps, sway, turns, noise).

    Returns
    -------
    Walk
        Samples in body frame at exactly k / rate_hz; ``truth`` holds the trajectory, α, h, R_mount,
        heel-strike times and true step lengths, and in ``fixes_extra``: ``step_peak_acc`` (y_a,max,j,
        m/s²), ``step_residual_m``, ``step_is_turn`` (0/1), ``step_leg`` (0-based), ``heading_rad`` and
        ``attitude_quat_xyzw`` (C(t), nav → body, scipy order) per sample.
    """
    if not (rate_hz >= _MIN_RATE_HZ):
        raise ValueError(f"rate must be at least {_MIN_RATE_HZ} Hz, got {rate_hz}")
    if stand_s < 0 or end_stand_s < 0:
        raise ValueError(f"standing times must be >= 0, got {stand_s} and {end_stand_s}")
    n_cells = int(np.floor(field.length_m / cell_length_m + 1e-9))
    check_route(route, n_cells, cell_length_m)
    typical_peak = person.step_length_m / person.alpha
    if typical_peak < _MIN_TYPICAL_PEAK:
        raise ValueError(
            f"alpha {person.alpha:.4g} with a mean step of {person.step_length_m:.3f} m implies "
            f"acceleration peaks of {typical_peak:.1f} m/s^2, too close to gravity (need >= "
            f"{_MIN_TYPICAL_PEAK:.1f}); use alpha <= {person.step_length_m / _MIN_TYPICAL_PEAK:.4f} "
            "or longer steps"
        )
    rng = _rng(seed, _TAG_WALK)
    dt = 1.0 / rate_hz
    a_v = _VERTICAL_DISPLACEMENT_M * (2.0 * np.pi * person.cadence_hz) ** 2

    tl = _build_timeline(person, route, cell_length_m, rate_hz, stand_s, end_stand_s, rng)
    n = int(round(tl.t_end * rate_hz)) + 1
    t = np.arange(n) * dt

    # Velocity: PCHIP through the strike speeds (zero at each leg's ends), modulated by the step phase;
    # integrated, and each leg rescaled so that it ends exactly at its endpoint.
    phase = tl.phase(t)
    speed = PchipInterpolator(np.asarray(tl.speed.t), np.asarray(tl.speed.v))(t)
    v = np.maximum(speed, 0.0) * (1.0 + _FORWARD_MODULATION * np.cos(2.0 * np.pi * phase))
    x = np.empty(n)
    x[:] = tl.leg_x[0][0]
    for (ka, kb), (xa, xb) in zip(tl.leg_k, tl.leg_x, strict=True):
        seg = np.concatenate([[0.0], np.cumsum(0.5 * (v[ka:kb] + v[ka + 1 : kb + 1]) * dt)])
        scale = (xb - xa) / seg[-1]
        _log.debug("leg %.3f -> %.3f m: speed scaled by %.4f", xa, xb, abs(scale))
        x[ka : kb + 1] = xa + seg * scale
        v[ka : kb + 1] *= scale
        x[kb + 1 :] = xb
    v[: tl.leg_k[0][0]] = 0.0
    acc_fwd = np.gradient(v, dt)

    # Heel strikes: true lengths from the trajectory, the peaks y_a,max,j = (L_j − r_j) / α (eq. (10)),
    # and the vertical-oscillation envelope at each strike kept _PEAK_HEADROOM below its peak.
    strike_k = np.asarray(tl.strike_k, dtype=np.int64)
    is_turn = np.asarray(tl.strike_turn, dtype=bool)
    step_leg = np.asarray(tl.strike_leg, dtype=np.int64)
    lengths = np.zeros(strike_k.shape[0])
    for j in np.flatnonzero(~is_turn):
        first = j == 0 or is_turn[j - 1] or step_leg[j - 1] != step_leg[j]
        start_k = tl.leg_k[step_leg[j]][0] if first else strike_k[j - 1]
        lengths[j] = abs(x[strike_k[j]] - x[start_k])
    residual = np.where(is_turn, 0.0, rng.normal(0.0, person.step_residual_m, strike_k.shape[0]))
    turn_peaks = rng.uniform(_TURN_PEAK_RANGE[0], _TURN_PEAK_RANGE[1], size=strike_k.shape[0])
    peaks = np.where(is_turn, turn_peaks, (lengths - residual) / person.alpha)  # eq. (10)
    # A step too short for eq. (10) (from or to rest) cannot peak below gravity: floor it, and record
    # the residual the α-model then really makes.  Cruising steps are floored (rarely) closer to gravity.
    ramp = np.asarray(tl.strike_ramp, dtype=bool)
    lift = rng.uniform(_SHORT_STEP_PEAK[0], _SHORT_STEP_PEAK[1], size=strike_k.shape[0])
    floor = GRAVITY + np.where(ramp, lift, lift - 0.5 * _SHORT_STEP_PEAK[1])
    short = ~is_turn & (peaks < floor)
    peaks = np.where(short, floor, peaks)
    residual = np.where(short, lengths - person.alpha * peaks, residual)
    cap = np.where(is_turn, _TURN_ENVELOPE, 1.0)
    headroom = np.where(is_turn, 0.5, _PEAK_HEADROOM)
    env_strike = np.clip((peaks - GRAVITY - headroom) / a_v, 0.0, cap)
    for slot, value in zip(tl.strike_env_knot, env_strike, strict=True):
        tl.env.v[slot] = float(value)
    env = tl.env(t)

    # Heading and attitude C(t) = R_mount · Rz(θ)ᵀ · S(t)ᵀ.
    heading = np.full(n, tl.heading0)
    for t0, t1, delta in tl.turns:
        u = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
        heading += delta * 0.5 * (1.0 - np.cos(np.pi * u))
    fwd = np.stack([np.cos(heading), np.sin(heading), np.zeros(n)], axis=1)
    lat = np.stack([-np.sin(heading), np.cos(heading), np.zeros(n)], axis=1)
    up = np.array([0.0, 0.0, 1.0])
    sway = np.radians(person.sway_deg) * env
    stride = np.sin(np.pi * phase)
    r_sway = (
        (sway * stride)[:, None] * fwd
        + (0.7 * sway * np.cos(2.0 * np.pi * phase))[:, None] * lat
        + (0.7 * sway * stride)[:, None] * up[None, :]
    )
    attitude = (
        Rotation.from_matrix(person.R_mount)
        * Rotation.from_rotvec(-heading[:, None] * up[None, :])
        * Rotation.from_rotvec(-r_sway)
    )

    # Specific force in nav: forward ẍ, lateral sway, gravity + vertical oscillation, then heel strikes.
    f_nav = np.zeros((n, 3))
    f_nav[:, 0] = acc_fwd
    f_nav += (_LATERAL_ACC * env * stride)[:, None] * lat
    f_nav[:, 2] += GRAVITY + a_v * env * np.cos(2.0 * np.pi * phase)
    shock_dir = up[None, :] - _SHOCK_BACKWARD * fwd[strike_k]
    shock_dir /= np.linalg.norm(shock_dir, axis=1, keepdims=True)
    base = f_nav[strike_k]
    bu = np.einsum("ij,ij->i", base, shock_dir)
    disc = bu**2 - np.einsum("ij,ij->i", base, base) + peaks**2
    amp = -bu + np.sqrt(np.maximum(disc, 0.0))
    bad = np.flatnonzero((disc < 0) | (amp <= 0.0))
    if bad.size:
        jb = int(bad[0])
        raise ValueError(
            f"step {jb + 1}: alpha {person.alpha} and step length {lengths[jb]:.3f} m imply a peak "
            f"acceleration norm of {peaks[jb]:.2f} m/s^2, below the {np.linalg.norm(base[jb]):.2f} "
            "m/s^2 of gravity and body motion; use a smaller alpha or longer steps"
        )
    sigma = np.asarray(rng.uniform(_SHOCK_SIGMA_S[0], _SHOCK_SIGMA_S[1], size=strike_k.shape[0]))
    half = int(np.ceil(5.0 * _SHOCK_SIGMA_S[1] * rate_hz))
    offs = np.arange(-half, half + 1)
    idx = strike_k[:, None] + offs[None, :]
    ok = (idx >= 0) & (idx < n)
    shape = np.exp(-0.5 * (offs[None, :] * dt / sigma[:, None]) ** 2) * ok
    contrib = (amp[:, None] * shape)[:, :, None] * shock_dir[:, None, :]
    np.add.at(f_nav, np.clip(idx, 0, n - 1).ravel(), contrib.reshape(-1, 3))

    # Sensors.
    acc_body = attitude.apply(f_nav) + rng.normal(0.0, acc_noise, (n, 3))
    mag_body = (
        attitude.apply(field.field_nav(x))
        + person.hard_iron_body[None, :]
        + rng.normal(0.0, mag_noise_au, (n, 3))
    )
    gyr_body = _body_rate(attitude, dt) + rng.normal(0.0, gyr_noise, (n, 3))

    truth = WalkTruth(
        time_s=t.copy(),
        position_m=x,
        kind="trajectory",
        alpha=float(person.alpha),
        hard_iron_body=person.hard_iron_body.copy(),
        R_body_nav=person.R_mount.copy(),
        mounting=person.mounting,
        step_times_s=strike_k * dt,
        step_lengths_m=lengths,
        fixes_extra={
            "step_peak_acc": peaks,
            "step_residual_m": residual,
            "step_is_turn": is_turn.astype(np.int64),
            "step_leg": step_leg,
            "heading_rad": heading,
            "attitude_quat_xyzw": attitude.as_quat(),
        },
    )
    return Walk(
        time_s=t,
        acc_body=acc_body,
        mag_body=mag_body,
        gyr_body=gyr_body,
        mag_unit="a.u.",
        sample_rate_hz=float(rate_hz),
        labels={
            "person": person.label,
            "route": format_route(route),
            "source": "simulator",
            "seed": str(seed),
        },
        device="simulated MTi",
        truth=truth,
    )


def _build_timeline(
    person: Person,
    route: list[tuple[int, int]],
    cell_length_m: float,
    rate_hz: float,
    stand_s: float,
    end_stand_s: float,
    rng: np.random.Generator,
) -> _Timeline:
    tl = _Timeline()

    def snap(time_s: float) -> int:
        return int(round(time_s * rate_hz))

    x0, _ = leg_endpoints_m(route[0], cell_length_m)
    direction = 1.0 if route[0][1] > route[0][0] else -1.0
    heading = (0.0 if direction > 0 else np.pi) + np.radians(rng.normal(0.0, _LEG_HEADING_SD_DEG))
    tl.heading0 = heading
    t = snap(stand_s) / rate_hz
    count = 0
    for t_knot in (0.0, t):
        tl.speed.add(t_knot, 0.0)
        tl.phase.add(t_knot, 0.0)
        tl.env.add(t_knot, 0.0)
    for i, leg in enumerate(route):
        xa, xb = leg_endpoints_m(leg, cell_length_m)
        dist = abs(xb - xa)
        # The speed ramps from and to rest lose about _RAMP_LOST_STEPS steps of distance: add them.
        m = max(3, int(round(dist / person.step_length_m + _RAMP_LOST_STEPS)))
        lengths = np.clip(
            rng.normal(person.step_length_m, person.step_length_sd_m, m),
            0.5 * person.step_length_m,
            1.5 * person.step_length_m,
        )
        lengths *= dist / lengths.sum() * m / (m - _RAMP_LOST_STEPS)
        periods = np.clip(1.0 + _CADENCE_JITTER * rng.normal(size=m), 0.8, 1.2) / person.cadence_hz
        sign = 1.0 if xb > xa else -1.0
        ka = snap(t)
        tl.speed.add(ka / rate_hz, 0.0)
        tl.phase.add(ka / rate_hz, float(count))
        tl.env.add(ka / rate_hz, 0.0)
        k = ka
        step_speed = lengths / periods
        for j in range(m):
            k = max(k + 2, snap(k / rate_hz + periods[j]))
            # Speed at a strike: the mean of the two steps around it; zero at the leg's last strike.
            # Speed at a strike: the mean of the two steps around it; reached over two steps from rest
            # and lost over two steps to rest (zero at the leg's last strike).
            ramp = _GAIT_RAMP if (j == 0 or j == m - 2) else 1.0
            tl.speed.add(k / rate_hz, ramp * 0.5 * (step_speed[j] + step_speed[j + 1]) if j + 1 < m else 0.0)
            count += 1
            tl.phase.add(k / rate_hz, float(count))
            tl.strike_env_knot.append(tl.env.add(k / rate_hz, 1.0))  # set from the peak later
            tl.strike_k.append(k)
            tl.strike_turn.append(False)
            tl.strike_ramp.append(j == 0 or j == m - 1)
            tl.strike_leg.append(i)
        tl.leg_k.append((ka, k))
        tl.leg_x.append((xa, xb))
        t = k / rate_hz
        tl.env.add(t + 0.2, 0.0)
        if i + 1 == len(route):
            break
        nxt = route[i + 1]
        next_dir = 1.0 if nxt[1] > nxt[0] else -1.0
        if next_dir == sign:
            t += rng.uniform(0.3, 0.6)
            continue
        # Turn in place: 3–5 short steps while the heading turns ~180° with a smooth profile.
        t_turn0 = t + rng.uniform(0.25, 0.45)
        duration = rng.uniform(1.0, 2.0)
        n_turn = int(np.clip(round(duration / 0.4), 3, 5))
        new_heading = (0.0 if next_dir > 0 else np.pi) + np.radians(rng.normal(0.0, _LEG_HEADING_SD_DEG))
        delta = (new_heading - heading) % (2.0 * np.pi)
        if rng.uniform() < 0.5:
            delta -= 2.0 * np.pi
        tl.turns.append((t_turn0, t_turn0 + duration, float(delta)))
        heading += delta
        tl.env.add(t_turn0, 0.0)
        tl.phase.add(t_turn0, float(count))
        for q in range(1, n_turn + 1):
            kq = snap(t_turn0 + q * duration / n_turn)
            count += 1
            tl.phase.add(kq / rate_hz, float(count))
            tl.strike_env_knot.append(tl.env.add(kq / rate_hz, _TURN_ENVELOPE))
            tl.strike_k.append(kq)
            tl.strike_turn.append(True)
            tl.strike_ramp.append(False)
            tl.strike_leg.append(i)
        t = tl.strike_k[-1] / rate_hz
        tl.env.add(t + 0.15, 0.0)
        t += rng.uniform(0.2, 0.4)
    tl.t_end = t + end_stand_s
    tl.speed.add(tl.t_end + 1.0, 0.0)
    tl.phase.add(tl.t_end + 1.0, float(count))
    tl.env.add(tl.t_end + 1.0, 0.0)
    return tl


def _body_rate(attitude: Rotation, dt: float) -> np.ndarray:
    """Body angular rate ω of C(t) (nav → body), rad/s, by central differences: Ċ = −[ω×] C."""
    n = len(attitude)
    out = np.zeros((n, 3))
    if n < 2:
        return out
    if n >= 3:
        out[1:-1] = -(attitude[2:] * attitude[:-2].inv()).as_rotvec() / (2.0 * dt)
    out[0] = -(attitude[1] * attitude[0].inv()).as_rotvec() / dt
    out[-1] = -(attitude[n - 1] * attitude[n - 2].inv()).as_rotvec() / dt
    return out
