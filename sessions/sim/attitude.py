"""Walk phase 4, heading and attitude: C(t) = R_mount · Rz(θ)ᵀ · Rot(r)ᵀ (nav → body), and its body rate."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .person import Person
from .timeline import Timeline

UP_NAV = np.array([0.0, 0.0, 1.0])
"""The up direction, navigation frame (read-only)."""
UP_NAV.setflags(write=False)


@dataclass(frozen=True, eq=False)
class Attitude:
    """The walker's orientation at the sample times.

    Attributes
    ----------
    heading_rad : ndarray, shape (N,)
        θ(t): 0 walking right, π left, plus the per-leg offsets and the turns.
    forward_nav, lateral_nav : ndarray, shape (N, 3)
        d = (cos θ, sin θ, 0) and l = (−sin θ, cos θ, 0), navigation frame.
    stride : ndarray, shape (N,)
        sin(πφ), the stride-frequency waveform.
    body_nav : scipy.spatial.transform.Rotation, length N
        C(t), navigation frame → body frame, sway included.
    """

    heading_rad: np.ndarray
    forward_nav: np.ndarray
    lateral_nav: np.ndarray
    stride: np.ndarray
    body_nav: Rotation


def attitude(
    tl: Timeline,
    time_s: np.ndarray,
    phase: np.ndarray,
    env: np.ndarray,
    person: Person,
    *,
    heading_extra: np.ndarray | None = None,
) -> Attitude:
    """Heading from the schedule's turns, and C(t) with the trunk's sway (roll, pitch, yaw) scaled by E(t).

    ``heading_extra`` (N,), rad: added to the heading (a floor walk's bends along a corridor's polyline).
    """
    n = time_s.shape[0]
    heading = np.full(n, tl.heading0)
    for t0, t1, delta in tl.turns:
        u = np.clip((time_s - t0) / (t1 - t0), 0.0, 1.0)
        heading += delta * 0.5 * (1.0 - np.cos(np.pi * u))
    if heading_extra is not None:
        heading += heading_extra
    fwd = np.stack([np.cos(heading), np.sin(heading), np.zeros(n)], axis=1)
    lat = np.stack([-np.sin(heading), np.cos(heading), np.zeros(n)], axis=1)
    sway = np.radians(person.sway_deg) * env
    stride = np.sin(np.pi * phase)
    r_sway = (
        (sway * stride)[:, None] * fwd
        + (0.7 * sway * np.cos(2.0 * np.pi * phase))[:, None] * lat
        + (0.7 * sway * stride)[:, None] * UP_NAV[None, :]
    )
    body_nav = (
        Rotation.from_matrix(person.R_mount)
        * Rotation.from_rotvec(-heading[:, None] * UP_NAV[None, :])
        * Rotation.from_rotvec(-r_sway)
    )
    return Attitude(heading_rad=heading, forward_nav=fwd, lateral_nav=lat, stride=stride, body_nav=body_nav)


def body_rate(attitude: Rotation, dt: float) -> np.ndarray:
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


__all__ = ["UP_NAV", "Attitude", "attitude", "body_rate"]
