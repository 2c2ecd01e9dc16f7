"""The gait model's mechanics (docs/simulator.md, "The gait model"): the inverted pendulum's vertical
oscillation and heel-strike speed, the shock it makes, a mean step's peak, and the heel gain that gives a
person their nominal α.  Pure functions of numbers; :mod:`.steps` applies them step by step."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .gait import COM_FACTOR, SHOCK_SIGMA_S
from .physics import GRAVITY

if TYPE_CHECKING:
    from .person import Person

SIGMA_MEAN_S = 0.5 * (SHOCK_SIGMA_S[0] + SHOCK_SIGMA_S[1])
"""The mean shock width, s: the heel gain is calibrated at it."""


def pendulum(length_m: np.ndarray | float, period_s: np.ndarray | float, leg_m: float) -> tuple:
    """(a, w): the vertical oscillation amplitude a (m/s²) and the downward speed w at heel strike (m/s)
    of steps of ``length_m`` taken in ``period_s`` on a pendulum of ``leg_m``."""
    length = np.asarray(length_m, dtype=np.float64)
    period = np.asarray(period_s, dtype=np.float64)
    sin_t = np.clip(length / (2.0 * leg_m), 0.0, 0.95)
    lift = COM_FACTOR * leg_m * (1.0 - np.sqrt(1.0 - sin_t**2))
    a = 0.5 * lift * (2.0 * np.pi / period) ** 2
    w = length / period * sin_t
    return a, w


def shock_amplitude(w: np.ndarray | float, gain: float, sigma_s: np.ndarray | float) -> np.ndarray:
    """A = κ w / (σ √(2π)), m/s²: the peak of a Gaussian impulse that takes κ·w of speed in width σ."""
    return np.asarray(gain * np.asarray(w) / (np.asarray(sigma_s) * np.sqrt(2.0 * np.pi)))


def mean_peak(step_m: float, cadence_hz: float, leg_m: float, gain: float) -> float:
    """y_a,max of a mean step (s_j = 1, mean σ), m/s²."""
    a, w = pendulum(step_m, 1.0 / cadence_hz, leg_m)
    return float(GRAVITY + a + shock_amplitude(w, gain, SIGMA_MEAN_S))


def heel_gain(person: Person) -> float:
    """κ that makes the person's mean step peak at ``step_length_m / alpha`` (their nominal α); ≤ 0 when
    that peak is below gravity plus the step's own vertical oscillation (no heel strike can reach it)."""
    a, w = pendulum(person.step_length_m, 1.0 / person.cadence_hz, person.leg_m)
    need = person.step_length_m / person.alpha - GRAVITY - float(a)
    return float(need * SIGMA_MEAN_S * np.sqrt(2.0 * np.pi) / float(w))


def heel_gain_alpha(step_m: float, cadence_hz: float, leg_m: float, gain: float) -> float:
    """The nominal α of a person whose heel gain is ``gain`` (the inverse of :func:`heel_gain`)."""
    return step_m / mean_peak(step_m, cadence_hz, leg_m, gain)
