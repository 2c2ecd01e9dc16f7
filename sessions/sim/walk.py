"""The simulated walk: :func:`simulate_walk` runs the phases in order and returns the :class:`Walk`.

1. :mod:`~sessions.sim.timeline` — the schedule (strikes, legs, turns);
2. :mod:`~sessions.sim.trajectory` — x(t), φ(t), ẍ;
3. :mod:`~sessions.sim.steps` — true step lengths, peaks y_a,max,j (the gait model), the envelope E(t);
4. :mod:`~sessions.sim.attitude` — heading and C(t);
5. :mod:`~sessions.sim.forces` — the specific force with the heel-strike shocks;
6. :mod:`~sessions.sim.sensors` — accelerometer, magnetometer, gyroscope.

Every phase that draws takes the walk's one random stream, in this order, so a seed gives one walk.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..model import Walk, WalkTruth
from .attitude import Attitude, attitude
from .corridor import CorridorField
from .forces import specific_force_nav
from .gait import MIN_SHOCK
from .person import Person
from .physics import GRAVITY
from .route import check_route, format_route
from .seeds import TAG_WALK, rng_for
from .sensors import FieldAlongPath, sensor_readings
from .steps import Strikes, envelope, heel_gain, pendulum, strike_truth
from .timeline import Timeline, build_timeline
from .trajectory import Trajectory, trajectory

MIN_RATE_HZ = 20.0
"""The lowest sample rate :func:`simulate_walk` accepts, Hz."""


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
        Legs in 1-based cell numbers; see :func:`sessions.sim.route.leg_endpoints_m`.  Legs must
        connect; a reversal of direction between legs is a 180° turn in place.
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
        Samples in body frame at exactly k / rate_hz; ``truth`` holds the trajectory, α (measured from
        the simulated gait: Σ L_j / Σ y_a,max,j over the walking steps), h, R_mount,
        and per heel strike (walking and turning) its time, true length, ``step_peak_acc`` (y_a,max,j,
        m/s²), ``step_residual_m``, ``step_is_turn``, ``step_leg`` (0-based), and per sample
        ``heading_rad`` and ``attitude_quat_xyzw`` (C(t), nav → body, scipy order).
    """
    _check_walk_options(field, person, route, cell_length_m, rate_hz, stand_s, end_stand_s)
    rng = rng_for(seed, TAG_WALK)
    tl, motion, strikes, pose, (acc_body, mag_body, gyr_body) = run_walk_phases(
        field,
        person,
        route,
        cell_length_m,
        rate_hz=rate_hz,
        acc_noise=acc_noise,
        mag_noise_au=mag_noise_au,
        gyr_noise=gyr_noise,
        stand_s=stand_s,
        end_stand_s=end_stand_s,
        rng=rng,
        hard_iron_body=person.hard_iron_body,
    )
    truth = WalkTruth(
        time_s=motion.time_s.copy(),
        position_m=motion.position_m,
        kind="trajectory",
        alpha=strikes.alpha,
        hard_iron_body=person.hard_iron_body.copy(),
        R_body_nav=person.R_mount.copy(),
        mounting=person.mounting,
        step_times_s=strikes.sample * (1.0 / rate_hz),
        step_lengths_m=strikes.length_m,
        step_peak_acc=strikes.peak_acc,
        step_residual_m=strikes.residual_m,
        step_is_turn=strikes.is_turn,
        step_leg=strikes.leg,
        heading_rad=pose.heading_rad,
        attitude_quat_xyzw=pose.body_nav.as_quat(),
    )
    return Walk(
        time_s=motion.time_s,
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


class WalkPath(Protocol):
    """A 2-D path for :func:`run_walk_phases` (a floor walk, :mod:`sessions.sim.floor_walk`)."""

    leg_x_m: list[tuple[float, float]]  # each leg's (start, end) along the path, m, increasing
    leg_heading_rad: list[tuple[float, float]]  # the path's heading at each leg's start and end

    def bends_and_tangent(self, tl: Timeline, position_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per sample: the heading turned along bends so far (rad, (N,)), and the path's unit tangent
        (floor frame, (N, 3))."""
        ...


def run_walk_phases(
    field: FieldAlongPath,
    person: Person,
    route: list[tuple[int, int]],
    cell_length_m: float,
    *,
    rate_hz: float,
    acc_noise: float,
    mag_noise_au: float,
    gyr_noise: float,
    stand_s: float,
    end_stand_s: float,
    rng: np.random.Generator,
    hard_iron_body: np.ndarray,
    path: WalkPath | None = None,
) -> tuple[Timeline, Trajectory, Strikes, Attitude, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The phases 1–6 in order from the one stream ``rng``: (timeline, trajectory, strikes, attitude,
    (acc, mag, gyr)).  ``path`` None: along the corridor (x = position in metres, nav x); otherwise
    along a 2-D path whose arc length is the position and whose frame is nav (``route`` then only
    counts the legs)."""
    a_v = float(pendulum(person.step_length_m, 1.0 / person.cadence_hz, person.leg_m)[0])
    tl = build_timeline(
        person,
        route,
        cell_length_m,
        rate_hz,
        stand_s,
        end_stand_s,
        rng,
        leg_x_m=None if path is None else path.leg_x_m,
        leg_heading_rad=None if path is None else path.leg_heading_rad,
    )
    motion = trajectory(tl, rate_hz)
    strikes = strike_truth(tl, motion.position_m, person, rng)
    env = envelope(tl, strikes, a_v, motion.time_s)
    bends, tangent = (None, None) if path is None else path.bends_and_tangent(tl, motion.position_m)
    pose = attitude(tl, motion.time_s, motion.phase, env, person, heading_extra=bends)
    f_nav = specific_force_nav(
        motion, pose, env, strikes, vertical_acc=a_v, rate_hz=rate_hz, forward_path_nav=tangent
    )
    readings = sensor_readings(
        field,
        motion.position_m,
        pose.body_nav,
        f_nav,
        hard_iron_body,
        rate_hz=rate_hz,
        acc_noise=acc_noise,
        mag_noise_au=mag_noise_au,
        gyr_noise=gyr_noise,
        rng=rng,
    )
    return tl, motion, strikes, pose, readings


def _check_walk_options(
    field: CorridorField,
    person: Person,
    route: list[tuple[int, int]],
    cell_length_m: float,
    rate_hz: float,
    stand_s: float,
    end_stand_s: float,
) -> None:
    """ValueError for a rate below 20 Hz, negative standing times, a route off the corridor, or a person
    whose mean step peaks too close to gravity for eq. (10)."""
    if not (rate_hz >= MIN_RATE_HZ):
        raise ValueError(f"rate must be at least {MIN_RATE_HZ} Hz, got {rate_hz}")
    if stand_s < 0 or end_stand_s < 0:
        raise ValueError(f"standing times must be >= 0, got {stand_s} and {end_stand_s}")
    n_cells = int(np.floor(field.length_m / cell_length_m + 1e-9))
    check_route(route, n_cells, cell_length_m)
    check_person(person)


def check_person(person: Person) -> None:
    """ValueError for a person whose mean step peaks too close to gravity for eq. (10)."""
    a_mean = float(pendulum(person.step_length_m, 1.0 / person.cadence_hz, person.leg_m)[0])
    need = GRAVITY + a_mean + MIN_SHOCK
    typical_peak = person.step_length_m / person.alpha
    if heel_gain(person) <= 0 or typical_peak < need:
        raise ValueError(
            f"alpha {person.alpha:.4g} with a mean step of {person.step_length_m:.3f} m implies "
            f"acceleration peaks of {typical_peak:.1f} m/s^2, too close to gravity (need >= "
            f"{need:.1f}); use alpha <= {person.step_length_m / need:.4f} or longer steps"
        )


__all__ = ["MIN_RATE_HZ", "WalkPath", "check_person", "run_walk_phases", "simulate_walk"]
