"""The walker's waveform constants (their roles: ``docs/simulator.md``, "The walk")."""

from __future__ import annotations

import numpy as np

from .physics import GRAVITY

VERTICAL_DISPLACEMENT_M = 0.022  # trunk vertical oscillation amplitude; a_v = this · (2π cadence)²
LATERAL_ACC = 0.8  # m/s², at stride frequency
FORWARD_MODULATION = 0.10  # v = v_mean (1 + k cos 2πφ)
PEAK_HEADROOM = 1.0  # m/s²: the smooth part of ‖acc‖ at a strike stays this far below y_a,max,j
GAIT_RAMP = 0.7  # speed at the first strike of a leg (and the one before its last), relative to cruise
RAMP_LOST_STEPS = 1.5  # distance (in steps) the two ramps lose against cruising speed
SHORT_STEP_PEAK = (2.0, 3.0)  # m/s² above gravity: the floor of the peak of a leg's first or last step
MIN_TYPICAL_PEAK = GRAVITY + 3.0  # step_length_m / alpha must reach this
TURN_PEAK_RANGE = (11.0, 13.0)  # m/s², peaks of the short in-place steps while turning
TURN_ENVELOPE = 0.3  # vertical oscillation while turning, relative to walking
SHOCK_SIGMA_S = (0.013, 0.022)  # heel-strike shock width (Gaussian sigma; FWHM 30–52 ms)
SHOCK_BACKWARD = 0.25  # the shock direction: up and this much backwards (deceleration at strike)
CADENCE_JITTER = 0.03  # relative sd of the step period
LEG_HEADING_SD_DEG = 1.5  # body yaw relative to the corridor axis, per leg


def vertical_acc_amplitude(cadence_hz: float) -> float:
    """a_v, m/s²: the amplitude of the vertical trunk acceleration at step frequency ``cadence_hz``."""
    return VERTICAL_DISPLACEMENT_M * (2.0 * np.pi * cadence_hz) ** 2


__all__ = [
    "CADENCE_JITTER",
    "FORWARD_MODULATION",
    "GAIT_RAMP",
    "LATERAL_ACC",
    "LEG_HEADING_SD_DEG",
    "MIN_TYPICAL_PEAK",
    "PEAK_HEADROOM",
    "RAMP_LOST_STEPS",
    "SHOCK_BACKWARD",
    "SHOCK_SIGMA_S",
    "SHORT_STEP_PEAK",
    "TURN_ENVELOPE",
    "TURN_PEAK_RANGE",
    "VERTICAL_DISPLACEMENT_M",
    "vertical_acc_amplitude",
]
