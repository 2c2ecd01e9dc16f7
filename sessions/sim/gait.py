"""The walker's waveform and gait-model constants (their roles: ``docs/simulator.md``, "The walk" and
"The gait model")."""

from __future__ import annotations

LATERAL_ACC = 0.8  # m/s², at stride frequency
FORWARD_MODULATION = 0.10  # v = v_mean (1 + k cos 2πφ)
GAIT_RAMP = 0.7  # speed at the first strike of a leg (and the one before its last), relative to cruise
RAMP_LOST_STEPS = 1.5  # distance (in steps) the two ramps lose against cruising speed
COM_FACTOR = 0.55  # the centre of mass rises this fraction of the pendulum's arc (determinants of gait)
MIN_SHOCK = 0.3  # m/s²: the smallest heel-strike shock above the smooth part of ‖f‖
TURN_PEAK_FRACTION = (0.3, 0.5)  # in-place turning steps rise this fraction of a mean step's rise
TURN_ENVELOPE = 0.3  # vertical oscillation while turning, relative to walking
SHOCK_SIGMA_S = (0.013, 0.022)  # heel-strike shock width (Gaussian sigma; FWHM 30–52 ms)
SHOCK_BACKWARD = 0.25  # the shock direction: up and this much backwards (deceleration at strike)
LEG_HEADING_SD_DEG = 1.5  # body yaw relative to the corridor axis, per leg

__all__ = [
    "COM_FACTOR",
    "FORWARD_MODULATION",
    "GAIT_RAMP",
    "LATERAL_ACC",
    "LEG_HEADING_SD_DEG",
    "MIN_SHOCK",
    "RAMP_LOST_STEPS",
    "SHOCK_BACKWARD",
    "SHOCK_SIGMA_S",
    "TURN_ENVELOPE",
    "TURN_PEAK_FRACTION",
]
