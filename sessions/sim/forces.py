"""Walk phase 5, the specific force in the navigation frame: forward ẍ, sway, gravity with the vertical
oscillation, and a heel-strike shock per step that makes ‖f‖ peak at exactly y_a,max,j (the gait
model's peak)."""

from __future__ import annotations

import numpy as np

from .attitude import UP_NAV, Attitude
from .gait import LATERAL_ACC, SHOCK_BACKWARD, SHOCK_SIGMA_S
from .physics import GRAVITY
from .steps import Strikes
from .trajectory import Trajectory


def specific_force_nav(
    motion: Trajectory,
    pose: Attitude,
    env: np.ndarray,
    strikes: Strikes,
    *,
    vertical_acc: float,
    rate_hz: float,
    forward_path_nav: np.ndarray | None = None,
) -> np.ndarray:
    """f(t), navigation frame, m/s², shape (N, 3).

    Parameters
    ----------
    motion, pose, env, strikes
        The earlier phases: x(t) and φ(t), the attitude, the envelope E(t), the strikes and their peaks.
    vertical_acc : float
        a_v, the mean step's vertical oscillation amplitude, m/s² (E(t) is relative to it).
    rate_hz : float
        Sample rate.
    forward_path_nav : ndarray, shape (N, 3), optional
        The path's unit tangent, along which ẍ acts (a floor walk); None = nav x (the corridor).

    Raises
    ------
    ValueError
        A peak below the norm of gravity and body motion at its strike: no shock can reach it.
    """
    dt = 1.0 / rate_hz
    phase, fwd, lat, stride = motion.phase, pose.forward_nav, pose.lateral_nav, pose.stride
    n = phase.shape[0]
    strike_k, peaks = strikes.sample, strikes.peak_acc
    f_nav = np.zeros((n, 3))
    if forward_path_nav is None:
        f_nav[:, 0] = motion.accel_forward
    else:
        f_nav += motion.accel_forward[:, None] * forward_path_nav
    f_nav += (LATERAL_ACC * env * stride)[:, None] * lat
    f_nav[:, 2] += GRAVITY + vertical_acc * env * np.cos(2.0 * np.pi * phase)
    # The shock amplitude A_j solves |f_smooth(s_j) + A_j u_j| = y_a,max,j (the positive root).
    shock_dir = UP_NAV[None, :] - SHOCK_BACKWARD * fwd[strike_k]
    shock_dir /= np.linalg.norm(shock_dir, axis=1, keepdims=True)
    base = f_nav[strike_k]
    bu = np.einsum("ij,ij->i", base, shock_dir)
    disc = bu**2 - np.einsum("ij,ij->i", base, base) + peaks**2
    amp = -bu + np.sqrt(np.maximum(disc, 0.0))
    bad = np.flatnonzero((disc < 0) | (amp <= 0.0))
    if bad.size:
        jb = int(bad[0])
        raise ValueError(
            f"step {jb + 1} (length {strikes.length_m[jb]:.3f} m): its heel strike peaks at "
            f"{peaks[jb]:.2f} m/s^2, below the {np.linalg.norm(base[jb]):.2f} m/s^2 of gravity and body "
            "motion; use a smaller alpha or longer steps"
        )
    sigma = strikes.sigma_s
    half = int(np.ceil(5.0 * SHOCK_SIGMA_S[1] * rate_hz))
    offs = np.arange(-half, half + 1)
    idx = strike_k[:, None] + offs[None, :]
    ok = (idx >= 0) & (idx < n)
    shape = np.exp(-0.5 * (offs[None, :] * dt / sigma[:, None]) ** 2) * ok
    contrib = (amp[:, None] * shape)[:, :, None] * shock_dir[:, None, :]
    np.add.at(f_nav, np.clip(idx, 0, n - 1).ravel(), contrib.reshape(-1, 3))
    return f_nav


__all__ = ["specific_force_nav"]
