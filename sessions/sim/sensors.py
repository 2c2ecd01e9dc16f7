"""Walk phase 6, the sensors: accelerometer, magnetometer and gyroscope in the body frame, with noise."""

from __future__ import annotations

from typing import Protocol

import numpy as np
from scipy.spatial.transform import Rotation

from .attitude import body_rate


class FieldAlongPath(Protocol):
    """The field along the walker's path (a :class:`~sessions.sim.corridor.CorridorField`, or a floor
    field along a route), nav frame."""

    def field_nav(self, x_m: np.ndarray) -> np.ndarray: ...


def sensor_readings(
    field: FieldAlongPath,
    position_m: np.ndarray,
    body_nav: Rotation,
    f_nav: np.ndarray,
    hard_iron_body: np.ndarray,
    *,
    rate_hz: float,
    acc_noise: float,
    mag_noise_au: float,
    gyr_noise: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(acc, mag, gyr)``, body frame, each (N, 3): m/s², a.u., rad/s.

    acc = C f + noise; mag = C z(x) + h + noise (eq. (1)); gyr = the body rate of C + noise.  The noise
    is drawn from ``rng`` in that order.
    """
    n = position_m.shape[0]
    acc_body = body_nav.apply(f_nav) + rng.normal(0.0, acc_noise, (n, 3))
    mag_body = (
        body_nav.apply(field.field_nav(position_m))
        + hard_iron_body[None, :]
        + rng.normal(0.0, mag_noise_au, (n, 3))
    )
    gyr_body = body_rate(body_nav, 1.0 / rate_hz) + rng.normal(0.0, gyr_noise, (n, 3))
    return acc_body, mag_body, gyr_body


__all__ = ["FieldAlongPath", "sensor_readings"]
