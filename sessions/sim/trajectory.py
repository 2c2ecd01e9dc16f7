"""Walk phase 2, the motion along the corridor: position x(t), step phase φ(t) and forward acceleration ẍ."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from .gait import FORWARD_MODULATION
from .timeline import Timeline

_log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class Trajectory:
    """The walker's motion along the corridor at the sample times.

    Attributes
    ----------
    time_s : ndarray, shape (N,)
        k / rate_hz, s.
    phase : ndarray, shape (N,)
        Step phase φ, linear in time between strikes, integer at each strike.
    position_m : ndarray, shape (N,)
        x(t), metres from the outer edge of cell 1.
    accel_forward : ndarray, shape (N,)
        ẍ, m/s² (the numerical derivative of the speed, so the accelerometer is consistent with x).
    """

    time_s: np.ndarray
    phase: np.ndarray
    position_m: np.ndarray
    accel_forward: np.ndarray


def trajectory(tl: Timeline, rate_hz: float) -> Trajectory:
    """Position, phase and forward acceleration sampled at ``rate_hz`` from the schedule ``tl``.

    The walking speed is a PCHIP curve through the strike speeds (zero at each leg's ends), modulated by
    the step phase; integrated, and each leg rescaled so that it ends exactly at its endpoint.
    """
    dt = 1.0 / rate_hz
    n = int(round(tl.t_end * rate_hz)) + 1
    t = np.arange(n) * dt
    phase = tl.phase(t)
    speed = PchipInterpolator(np.asarray(tl.speed.t), np.asarray(tl.speed.v))(t)
    v = np.maximum(speed, 0.0) * (1.0 + FORWARD_MODULATION * np.cos(2.0 * np.pi * phase))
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
    return Trajectory(time_s=t, phase=phase, position_m=x, accel_forward=np.gradient(v, dt))


__all__ = ["Trajectory", "trajectory"]
