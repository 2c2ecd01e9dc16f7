"""Step detection and step length, eqs. (10)–(11), and the gravity reference b_z, eqs. (4)–(5)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks

from .settings import LocalizerSettings


@dataclass(frozen=True, eq=False)
class Steps:
    """Detected walking steps.

    Attributes
    ----------
    peak_index : ndarray of int, shape (J,)
        Sample index of each step's maximum of ‖acc‖ (the heel strike).
    peak_time_s : ndarray, shape (J,)
    peak_norm : ndarray, shape (J,)
        y_a,max,j, the maximum accelerometer norm of step j, m/s² (eq. (10)).
    start_time_s : ndarray, shape (J,)
        When step j began: the previous heel strike, or for the first step of a bout one median step
        interval before its strike.  The walker covers step j's length between start and peak.
    bout : ndarray of int, shape (J,)
        Walking bout of each step; a pause longer than ``step_max_interval_s`` starts a new bout.
    turning : ndarray of bool, shape (J,) or None
        Steps taken while turning on the spot (heading change within the step above
        ``turn_step_deg``); their length counts as zero (``peak_norm`` holds 0 for them and
        ``raw_peak_norm`` the measured peak).
    """

    peak_index: np.ndarray
    peak_time_s: np.ndarray
    peak_norm: np.ndarray
    start_time_s: np.ndarray
    bout: np.ndarray
    turning: np.ndarray | None = None
    raw_peak_norm: np.ndarray | None = None

    @property
    def count(self) -> int:
        return int(self.peak_index.shape[0])

    def lengths_m(self, alpha: float | np.ndarray) -> np.ndarray:
        """Step lengths l_j = α · y_a,max,j, eq. (10)."""
        return np.asarray(alpha) * self.peak_norm  # eq. (10)


def acc_norm(acc_body: np.ndarray) -> np.ndarray:
    """‖y_a‖ per sample (the quantity of the paper's Fig. 5)."""
    return np.sqrt(np.einsum("ni,ni->n", acc_body, acc_body))


def detect_steps(time_s: np.ndarray, acc_body: np.ndarray, settings: LocalizerSettings) -> Steps:
    """Find one peak of ‖acc‖ per step (heel strike) and take its value as y_a,max,j.

    A step is a local maximum of the norm above ``step_min_peak`` with at least
    ``step_min_prominence`` of prominence, at least ``step_min_interval_s`` after the previous one.
    NaN samples are ignored (treated as gravity).
    """
    norm = acc_norm(np.asarray(acc_body, dtype=np.float64))
    norm = np.where(np.isfinite(norm), norm, 9.81)
    n = norm.shape[0]
    if n < 3:
        empty = np.zeros(0)
        return Steps(np.zeros(0, dtype=np.int64), empty, empty, empty, np.zeros(0, dtype=np.int64))
    dt = float(np.median(np.diff(time_s))) if n > 1 else 0.01
    distance = max(1, int(round(settings.steps.step_min_interval_s / dt)))
    peaks, _ = find_peaks(
        norm,
        height=settings.steps.step_min_peak,
        distance=distance,
        prominence=settings.steps.step_min_prominence,
    )
    peak_time = time_s[peaks]
    intervals = np.diff(peak_time)
    new_bout = np.concatenate([[True], intervals > settings.steps.step_max_interval_s])
    bout = np.cumsum(new_bout) - 1
    typical = (
        float(np.median(intervals[intervals <= settings.steps.step_max_interval_s]))
        if intervals.size
        else 0.55
    )
    if not np.isfinite(typical):
        typical = 0.55
    start = np.empty_like(peak_time)
    if peaks.size:
        start[1:] = peak_time[:-1]
        start[0] = peak_time[0] - typical
        start[new_bout] = peak_time[new_bout] - typical
        start = np.maximum(start, time_s[0])
    return Steps(peaks.astype(np.int64), peak_time, norm[peaks], start, bout.astype(np.int64))


def gravity_direction(acc_body: np.ndarray) -> np.ndarray:
    """b_z = y_a / ‖y_a‖ from accelerometer samples at rest, eqs. (4)–(5) (body frame, up)."""
    mean = np.nanmean(np.asarray(acc_body, dtype=np.float64), axis=0)  # eq. (4): y_a,init ≈ C [0 0 g]ᵀ
    norm = float(np.linalg.norm(mean))
    if not np.isfinite(norm) or norm == 0:
        return np.array([0.0, 0.0, 1.0])
    return mean / norm  # eq. (5)


def standstill_bz(
    time_s: np.ndarray, acc_body: np.ndarray, steps: Steps, settings: LocalizerSettings
) -> np.ndarray | None:
    """b_z from the still period before the first step (eqs. (4)–(5)), or None if there is none.

    Uses the ``standstill_s`` seconds ending 0.15 s before the first step begins (the walk's last
    ``standstill_s`` when it has no step), if at least 5 samples spanning half of that time are there and
    the accelerometer is still: its norm varies by at most 1.5 m/s² (peak to peak) and its mean is within
    1 m/s² of 9.81 m/s².
    """
    if steps.count == 0:
        end_t = time_s[-1]
    else:
        end_t = steps.start_time_s[0] - 0.15
    mask = (time_s <= end_t) & (time_s >= end_t - settings.steps.standstill_s)
    if mask.sum() < 5 or (time_s[mask][-1] - time_s[mask][0]) < 0.5 * settings.steps.standstill_s:
        return None
    window = acc_body[mask]
    norm = acc_norm(window)
    if not np.all(np.isfinite(norm)) or np.ptp(norm) > 1.5 or abs(np.mean(norm) - 9.81) > 1.0:
        return None
    return gravity_direction(window)
