"""The simulated corridor: :class:`CorridorField`, drawn by :func:`make_corridor`, rebuilt from JSON.

The model and its parameters: ``docs/simulator.md`` ("The corridor field").
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np

from ..errors import SessionError
from ..model import Survey
from .field_terms import BUMP_REACH_SIGMAS, dipole_field, door_profile, earth_field_nav, sum_bumps
from .seeds import TAG_CORRIDOR, rng_for

T = TypeVar("T")

GENERATOR = "magloc.synthetic.corridor/1"
"""Identifies the corridor generator; stored with a simulated survey so a walk can rebuild the field."""

# Smooth anomaly components: (bump spacing m, width range m (Gaussian sigma), per-axis std a.u. at
# anomaly_scale 1).  The short one gives the 1–3 m cell-to-cell variation, the long one a building-scale
# drift of the field along the corridor.
_SMOOTH_COMPONENTS = (
    (0.30, (0.5, 1.3), (0.040, 0.040, 0.045)),
    (2.00, (4.0, 6.0), (0.012, 0.012, 0.015)),
)
_SHARP_PER_M = 1.0 / 15.0  # default density of sharp anomalies
_SHARP_KINDS = ("extinguisher", "door")
_EXTINGUISHER_PROBABILITY = 0.6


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
        x = check_positions(x_m)
        out = self.earth_nav[None, :] + self.anomaly_nav(x)
        return out[0] if np.ndim(x_m) == 0 else out

    def field_nav_each(self, x_m: np.ndarray) -> np.ndarray:
        """The field at each position exactly as ``field_nav`` gives it for that position alone, (N, 3).

        Vectorised over the positions, and equal bit for bit to ``field_nav([x])[0]`` for each x: BLAS
        rounds a dipole's 3-term dot product differently for one position (a dot) than for many (a
        matrix-vector product), and the survey has always evaluated its cells one at a time.
        """
        x = np.atleast_1d(check_positions(x_m))
        return self.earth_nav[None, :] + self._anomaly(x, one_at_a_time=True)

    def anomaly_nav(self, x_m: np.ndarray) -> np.ndarray:
        """The building's contribution (field minus earth field), shape (N, 3), a.u."""
        return self._anomaly(np.atleast_1d(np.asarray(x_m, dtype=np.float64)), one_at_a_time=False)

    def _anomaly(self, x: np.ndarray, *, one_at_a_time: bool) -> np.ndarray:
        out = np.zeros((x.shape[0], 3))
        for component in np.unique(self.bump_component):
            sel = self.bump_component == component
            out += sum_bumps(x, self.bump_centres_m[sel], self.bump_widths_m[sel], self.bump_amplitudes[sel])
        for i, kind in enumerate(self.sharp_kind):
            if kind == "extinguisher":
                out += dipole_field(
                    x,
                    self.sharp_position_m[i],
                    self.sharp_size_m[i],
                    self.sharp_offset_dir[i],
                    self.sharp_vector[i],
                    one_at_a_time=one_at_a_time,
                )
            else:
                out += (
                    door_profile(x, self.sharp_position_m[i], self.sharp_size_m[i])[:, None]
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


def check_positions(x_m: np.ndarray | float) -> np.ndarray:
    """``x_m`` as float64, shape (N,) or (); ValueError for other shapes and for NaN or inf."""
    x = np.asarray(x_m, dtype=np.float64)
    if np.atleast_1d(x).ndim != 1:
        raise ValueError(f"Expected `x_m` to have shape (N,), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("`x_m` holds NaN or infinite positions")
    return x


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
    rng = rng_for(seed, TAG_CORRIDOR)
    centres, widths, amps, components = [], [], [], []
    for component, (spacing, (w_lo, w_hi), stds) in enumerate(_SMOOTH_COMPONENTS):
        margin = BUMP_REACH_SIGMAS * w_hi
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
            peak = np.linalg.norm(dipole_field(probe, pos[i], sizes[i], offsets[i], m), axis=1).max()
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


def rebuilt_from_metadata(metadata: dict[str, str], where: str, parse: Callable[[str], T]) -> T:
    """The simulated field a survey's ``metadata["simulator"]`` describes, rebuilt by ``parse`` (the
    corridor's or the floor's ``…_from_json``); :class:`SessionError` naming ``where`` if the survey was
    not simulated or its field cannot be rebuilt."""
    text = metadata.get("simulator")
    if text is None:
        raise SessionError(
            where,
            "was not made by the simulator (no 'simulator' metadata); "
            "a walk can only be simulated over a simulated survey",
        )
    try:
        return parse(text)
    except ValueError as exc:
        raise SessionError(where, str(exc)) from None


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
    corridor = rebuilt_from_metadata(survey.metadata, where, corridor_from_json)
    if survey.length_m > corridor.length_m + 1e-6:
        raise SessionError(
            where,
            f"its {survey.n_cells} cells of {survey.cell_length_m} m ({survey.length_m:.3f} m) "
            f"exceed the simulated corridor of {corridor.length_m:.3f} m",
        )
    return corridor


__all__ = ["GENERATOR", "CorridorField", "corridor_from_json", "corridor_from_survey", "make_corridor"]
