"""The session data model: a surveyed corridor (:class:`Survey`) and a recorded walk (:class:`Walk`).

Frames and conventions (used everywhere in magloc):

* **navigation frame** ``nav``: x along the corridor towards increasing cell numbers ("right"), z up
  (against gravity), y = z × x.  The survey signature is expressed in it.
* **body frame** ``body``: the sensor's own axes.  Walk samples (accelerometer, gyroscope, magnetometer)
  are expressed in it.
* positions along the corridor are metres from the outer edge of cell 1; cell ``m`` (1-based) spans
  ``[(m - 1) G, m G)`` and its centre is at ``(m - 0.5) G``.
* magnetic fields carry their unit: ``"a.u."`` (Xsens arbitrary units, the field normalised to the
  earth-field strength at calibration), ``"uT"`` or ``"nT"``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

MAG_UNITS = ("a.u.", "uT", "nT")


def _as_vectors(name: str, value: object, n: int | None = None) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3 or (n is not None and array.shape[0] != n):
        want = f"({n}, 3)" if n is not None else "(N, 3)"
        raise ValueError(f"Expected `{name}` to have shape {want}, got {array.shape}")
    return array


def check_unit(unit: str) -> str:
    if unit not in MAG_UNITS:
        raise ValueError(f"unknown magnetic unit {unit!r}; expected one of {', '.join(MAG_UNITS)}")
    return unit


PLAUSIBLE_CELL_LENGTH_M = (0.05, 5.0)
"""Cell lengths (m) accepted without a warning; 150 would be centimetres typed as metres."""


def cell_length_warning(cell_length_m: float) -> str | None:
    """Why ``cell_length_m`` (metres) is implausible for a corridor survey, or None."""
    low, high = PLAUSIBLE_CELL_LENGTH_M
    if low <= cell_length_m <= high:
        return None
    hint = " (centimetres typed as metres?)" if cell_length_m > high else ""
    return f"a cell length of {cell_length_m:g} m is outside the plausible {low:g}-{high:g} m{hint}"


@dataclass(frozen=True, eq=False)
class Survey:
    """A corridor's magnetic signature: one 3-axis mean per cell, in the navigation frame.

    Attributes
    ----------
    corridor : str
        Name of the corridor.
    cell_length_m : float
        G, the length of one cell in metres.
    signature_nav : ndarray, shape (N_cell, 3)
        z_sig,m, the mean field at the centre of each cell, navigation frame, in ``unit``.
        A cell that was never surveyed holds NaN and ``count == 0``.
    std_nav : ndarray, shape (N_cell, 3)
        Per-axis standard deviation of the samples averaged into each cell, in ``unit``.
    count : ndarray of int, shape (N_cell,)
        Number of samples averaged into each cell (0 = missing).
    unit : str
        ``"a.u."``, ``"uT"`` or ``"nT"``.
    device, created : str
        The sensor used and the ISO 8601 date of the survey.
    metadata : dict of str to str
        Free-form extra facts (source file, importer options, operator, ...).
    """

    corridor: str
    cell_length_m: float
    signature_nav: np.ndarray
    std_nav: np.ndarray
    count: np.ndarray
    unit: str = "a.u."
    device: str = ""
    created: str = ""
    metadata: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        signature = _as_vectors("signature_nav", self.signature_nav)
        n = signature.shape[0]
        object.__setattr__(self, "signature_nav", signature)
        object.__setattr__(self, "std_nav", _as_vectors("std_nav", self.std_nav, n))
        count = np.asarray(self.count, dtype=np.int64)
        if count.shape != (n,):
            raise ValueError(f"Expected `count` to have shape ({n},), got {count.shape}")
        object.__setattr__(self, "count", count)
        check_unit(self.unit)
        if not (self.cell_length_m > 0):
            raise ValueError(f"cell length must be positive, got {self.cell_length_m}")

    @property
    def n_cells(self) -> int:
        return int(self.signature_nav.shape[0])

    @property
    def length_m(self) -> float:
        return self.n_cells * self.cell_length_m

    @property
    def missing_cells(self) -> list[int]:
        """1-based numbers of the cells with no samples (or a NaN mean)."""
        bad = (self.count <= 0) | ~np.all(np.isfinite(self.signature_nav), axis=1)
        return [int(i) + 1 for i in np.flatnonzero(bad)]

    def without_cells(self, cells: Iterable[int]) -> Survey:
        """A copy with the given 1-based cells unsurveyed (NaN mean, count 0), as if they had been skipped."""
        z = self.signature_nav.copy()
        count = self.count.copy()
        for c in cells:
            z[c - 1] = np.nan
            count[c - 1] = 0
        return dataclasses.replace(self, signature_nav=z, count=count)

    def cell_centres_m(self) -> np.ndarray:
        """Positions of the cell centres along the corridor, metres from the edge of cell 1."""
        return (np.arange(self.n_cells) + 0.5) * self.cell_length_m


_TRUTH_ARRAY_TYPES: dict[str, type] = {
    "step_peak_acc": np.float64,
    "step_residual_m": np.float64,
    "step_is_turn": np.bool_,
    "step_leg": np.int64,
    "heading_rad": np.float64,
    "attitude_quat_xyzw": np.float64,
    "fix_counter": np.float64,
    "fix_latitude_deg": np.float64,
    "fix_longitude_deg": np.float64,
    "fix_floor": np.float64,
    "fix_building": np.float64,
    "fix_is_endpoint": np.bool_,
    "corridor_index": np.int64,
    "floor_xy": np.float64,
}
"""The dtype each of :class:`WalkTruth`'s per-step and per-fix arrays is held in."""


@dataclass(frozen=True, eq=False)
class WalkTruth:
    """What is known of where a walk really went; every field is optional.

    Attributes
    ----------
    time_s : ndarray, shape (K,) or None
        Times (seconds from the walk's first sample) at which ``position_m`` is known.
    position_m : ndarray, shape (K,) or None
        Position along the corridor at ``time_s`` (metres from the edge of cell 1).  For a simulated
        walk this is the full trajectory; for an imported one it may be just the two endpoints.
    kind : str
        ``"trajectory"`` (dense truth, e.g. a simulation), ``"endpoints"`` (start and end known; the
        evaluation interpolates in step count between them) or ``"fixes"`` (landmark fixes).
    alpha : float or None
        The walker's true step-length parameter α (metres per m/s² of peak acceleration norm).
    hard_iron_body : ndarray, shape (3,) or None
        The true hard-iron offset h, body frame, in the walk's magnetometer unit.
    R_body_nav : ndarray, shape (3, 3) or None
        The true rotation C of eq. (1) while walking right (towards increasing cells), excluding sway.
    mounting : str
        Free-form description of how the sensor was worn.
    step_times_s : ndarray, shape (J,) or None
        True heel-strike times, for step-detector tests.
    step_lengths_m : ndarray, shape (J,) or None
        True length of each step, m (0 for an in-place turning step).
    step_peak_acc : ndarray, shape (J,) or None
        y_a,max,j of each step, the peak of the accelerometer norm around its strike without noise, m/s².
    step_residual_m : ndarray, shape (J,) or None
        r_j = L_j − α · y_a,max,j, what eq. (10) misses for each step, m.
    step_is_turn : ndarray of bool, shape (J,) or None
        Whether each step is an in-place step while turning.
    step_leg : ndarray of int, shape (J,) or None
        The 0-based route leg of each step (a turning step belongs to the leg before the turn).
    heading_rad : ndarray, shape (K,) or None
        The walker's heading at ``time_s``, rad (0 = walking right, π = left).
    attitude_quat_xyzw : ndarray, shape (K, 4) or None
        The true C(t) (nav → body, sway included) at ``time_s``, as scipy quaternions (x, y, z, w).
    fix_counter, fix_floor, fix_building : ndarray, shape (K,) or None
        Per fix (``kind == "fixes"``): the logger's landmark counter, floor and building ids (NaN for
        an endpoint added as a fix).
    fix_latitude_deg, fix_longitude_deg : ndarray, shape (K,) or None
        Per fix: the landmark's latitude and longitude, degrees (NaN for an endpoint).
    fix_is_endpoint : ndarray of bool, shape (K,) or None
        Per fix: whether it is one of the walk's two known endpoints rather than a logged landmark.
    corridor_index : ndarray of int, shape (K,) or None
        On a floor (:class:`sessions.floor.Floor`): the 0-based corridor the walker is on at
        ``time_s``; ``position_m`` is then metres along that corridor's polyline.  None for a corridor walk.
    floor_xy : ndarray, shape (K, 2) or None
        On a floor: the walker's position on the floor plan at ``time_s``, metres (floor frame).
    """

    time_s: np.ndarray | None = None
    position_m: np.ndarray | None = None
    kind: str = "trajectory"
    alpha: float | None = None
    hard_iron_body: np.ndarray | None = None
    R_body_nav: np.ndarray | None = None
    mounting: str = ""
    step_times_s: np.ndarray | None = None
    step_lengths_m: np.ndarray | None = None
    step_peak_acc: np.ndarray | None = None
    step_residual_m: np.ndarray | None = None
    step_is_turn: np.ndarray | None = None
    step_leg: np.ndarray | None = None
    heading_rad: np.ndarray | None = None
    attitude_quat_xyzw: np.ndarray | None = None
    fix_counter: np.ndarray | None = None
    fix_latitude_deg: np.ndarray | None = None
    fix_longitude_deg: np.ndarray | None = None
    fix_floor: np.ndarray | None = None
    fix_building: np.ndarray | None = None
    fix_is_endpoint: np.ndarray | None = None
    corridor_index: np.ndarray | None = None
    floor_xy: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name, dtype in _TRUTH_ARRAY_TYPES.items():
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, np.asarray(value, dtype=dtype))

    def position_at(self, t_s: np.ndarray | float) -> np.ndarray:
        """Position along the corridor at the given times, by linear interpolation in time."""
        if self.time_s is None or self.position_m is None:
            raise ValueError("this truth has no positions")
        return np.interp(t_s, self.time_s, self.position_m)


@dataclass(frozen=True, eq=False)
class Walk:
    """A continuous recording of a walker's body-mounted (or hand-held) IMU.

    Attributes
    ----------
    time_s : ndarray, shape (N,)
        Sample times in seconds from the first sample, from the device clock (SampleTimeFine for an
        MTi), strictly increasing.
    acc_body : ndarray, shape (N, 3)
        Accelerometer, body frame, m/s² (specific force: reads +g upwards at rest).
    gyr_body : ndarray, shape (N, 3) or None
        Gyroscope, body frame, rad/s; None when not recorded.
    mag_body : ndarray, shape (N, 3)
        Magnetometer, body frame, in ``mag_unit``.
    mag_unit : str
        ``"a.u."``, ``"uT"`` or ``"nT"``.
    sample_rate_hz : float
        Nominal sample rate.
    gaps : ndarray of int, shape (G, 2)
        Packet-counter gaps: rows of (index of the first sample after the gap, number of packets
        missing).
    labels : dict of str to str
        Free-form labels: ``person``, ``route``, ``source``, ``note``, ...
    device : str
        The sensor used.
    start_time : str
        ISO 8601 wall-clock time of the first sample, when known.
    truth : WalkTruth or None
        Ground truth, for simulated walks or walks with known endpoints.
    """

    time_s: np.ndarray
    acc_body: np.ndarray
    mag_body: np.ndarray
    gyr_body: np.ndarray | None = None
    mag_unit: str = "a.u."
    sample_rate_hz: float = 100.0
    gaps: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    labels: dict[str, str] = field(default_factory=dict)
    device: str = ""
    start_time: str = ""
    truth: WalkTruth | None = None

    def __post_init__(self) -> None:
        time_s = np.asarray(self.time_s, dtype=np.float64)
        if time_s.ndim != 1:
            raise ValueError(f"Expected `time_s` to have shape (N,), got {time_s.shape}")
        n = time_s.shape[0]
        object.__setattr__(self, "time_s", time_s)
        object.__setattr__(self, "acc_body", _as_vectors("acc_body", self.acc_body, n))
        object.__setattr__(self, "mag_body", _as_vectors("mag_body", self.mag_body, n))
        if self.gyr_body is not None:
            object.__setattr__(self, "gyr_body", _as_vectors("gyr_body", self.gyr_body, n))
        gaps = np.asarray(self.gaps, dtype=np.int64).reshape(-1, 2)
        object.__setattr__(self, "gaps", gaps)
        check_unit(self.mag_unit)

    @property
    def n_samples(self) -> int:
        return int(self.time_s.shape[0])

    def between(self, t0_s: float, t1_s: float) -> Walk:
        """The samples with ``t0_s <= time_s <= t1_s``, times (and the truth's) counted from the first kept
        sample; per-sample truth arrays are cut alike, gaps before the span dropped."""
        keep = (self.time_s >= t0_s) & (self.time_s <= t1_s)
        idx = np.flatnonzero(keep)
        if idx.size == 0:
            raise ValueError(f"no sample between {t0_s} s and {t1_s} s")
        first, last = int(idx[0]), int(idx[-1])
        t_first = float(self.time_s[first])
        truth = self.truth
        if truth is not None:
            changes: dict[str, object] = {}
            for name in ("time_s", "step_times_s"):
                value = getattr(truth, name)
                if value is not None:
                    changes[name] = value - t_first
            for name in ("heading_rad", "attitude_quat_xyzw"):
                value = getattr(truth, name)
                if value is not None and len(value) == self.n_samples:
                    changes[name] = value[first : last + 1]
            truth = dataclasses.replace(truth, **changes)  # type: ignore[arg-type]
        gaps = self.gaps[(self.gaps[:, 0] > first) & (self.gaps[:, 0] <= last)] - [first, 0]
        return dataclasses.replace(
            self,
            time_s=self.time_s[first : last + 1] - t_first,
            acc_body=self.acc_body[first : last + 1],
            mag_body=self.mag_body[first : last + 1],
            gyr_body=None if self.gyr_body is None else self.gyr_body[first : last + 1],
            gaps=gaps,
            truth=truth,
        )

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0]) if self.n_samples else 0.0
