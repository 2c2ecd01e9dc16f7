"""Segment generation, Section 4: cutting the walk at direction changes (12) and lengths (13), and
resampling each segment every G metres (Fig. 6)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from .settings import LocalizerSettings, TurnDetection
from .steps import Steps


class Cut(StrEnum):
    """Why a segment ends, i.e. why the next one starts (the value is its display text)."""

    DIRECTION = "direction (12)"
    """Two step-mean magnetometer vectors differ by γ2 or more (eq. (12))."""
    LENGTH = "length (13)"
    """Σ y_a,max reached γ3 (eq. (13)): the walk goes on straight."""
    TURN = "turn (gyro)"
    """The gyroscope's heading changed by more than ``turn_threshold_deg``."""
    PAUSE = "pause"
    """A pause between two walking bouts (without gyro turn detection, or longer than ``pause_cut_s``)."""
    END = "end"
    """The walk's last step."""

    @property
    def is_turn(self) -> bool:
        """The walker (may have) turned here."""
        return self in (Cut.DIRECTION, Cut.TURN)


@dataclass(frozen=True, eq=False)
class Segment:
    """A run of steps walked (almost) straight.

    Attributes
    ----------
    index : int
        1-based segment number k.
    first_step, stop_step : int
        Steps ``first_step .. stop_step - 1`` (indices into :class:`~localizer.steps.Steps`).
    t_start_s, t_end_s : float
        Start of the first step and heel strike of the last one (seconds from the walk's first sample).
    peak_sum : float
        Σ y_a,max,j over the segment's steps, m/s²; the segment is α · peak_sum metres long (eq. (10)).
    cut_reason : Cut
        Why the *next* segment starts.
    """

    index: int
    first_step: int
    stop_step: int
    t_start_s: float
    t_end_s: float
    peak_sum: float
    cut_reason: Cut

    @property
    def n_steps(self) -> int:
        return self.stop_step - self.first_step

    def length_m(self, alpha: float) -> float:
        return float(alpha * self.peak_sum)


def step_mean_field(time_s: np.ndarray, mag: np.ndarray, steps: Steps) -> np.ndarray:
    """y_m,j: the mean magnetometer vector over each step (start to heel strike), shape (J, 3)."""
    csum = np.vstack([np.zeros((1, 3)), np.cumsum(np.nan_to_num(mag), axis=0)])
    lo = np.searchsorted(time_s, steps.start_time_s, side="left")
    hi = np.searchsorted(time_s, steps.peak_time_s, side="right")
    hi = np.maximum(hi, lo + 1)
    hi = np.minimum(hi, len(time_s))
    lo = np.minimum(lo, hi - 1)
    return (csum[hi] - csum[lo]) / (hi - lo)[:, None]


def heading_at(time_s: np.ndarray, gyr_body: np.ndarray, bz: np.ndarray, at_s: np.ndarray) -> np.ndarray:
    """Heading (rad) about the up axis b_z, integrated from the gyroscope, at the given times."""
    rate = np.nan_to_num(gyr_body) @ bz
    dt = np.diff(time_s, prepend=time_s[0])
    psi = np.cumsum(rate * dt)
    return np.interp(at_s, time_s, psi)


def cut_segments(
    time_s: np.ndarray,
    mag: np.ndarray,
    steps: Steps,
    settings: LocalizerSettings,
    *,
    gyr_body: np.ndarray | None = None,
    bz: np.ndarray | None = None,
) -> list[Segment]:
    """Cut the walk's steps into segments by the rules of Section 4.

    A new segment starts at step j when (12) fails — ‖y_m,i − y_m,j‖ ≥ γ2 for some step i of the
    current segment — or (13) fails — Σ y_a,max ≥ γ3 including step j — or (gyro turn detection) the
    heading has changed by more than ``turn_threshold_deg`` since the segment's first step, or (without
    gyro turn detection, which would see a turn on the spot) a pause separates two walking bouts.
    """
    if steps.count == 0:
        return []
    use_mag = settings.segmentation.turn_detection != TurnDetection.GYRO or gyr_body is None
    use_gyro = settings.segmentation.turn_detection != TurnDetection.MAGNETOMETER and gyr_body is not None
    y_m = step_mean_field(time_s, mag, steps)
    gamma2 = settings.segmentation.gamma2
    pause_cut_s = settings.segmentation.pause_cut_s
    gamma3 = np.inf if settings.segmentation.balance_length else settings.resolved_gamma3()
    heading = None
    if use_gyro:
        assert gyr_body is not None
        heading = heading_at(
            time_s, gyr_body, bz if bz is not None else np.array([0.0, 0.0, 1.0]), steps.peak_time_s
        )
    turn = np.deg2rad(settings.segmentation.turn_threshold_deg)

    segments: list[Segment] = []
    first = 0
    total = steps.peak_norm[0]

    def close(stop: int, reason: Cut) -> None:
        segments.append(_segment(steps, len(segments) + 1, first, stop, reason))

    for j in range(1, steps.count):
        reason: Cut | None = None
        pause = (
            steps.start_time_s[j] - steps.peak_time_s[j - 1] if steps.bout[j] != steps.bout[j - 1] else 0.0
        )
        long_pause = pause_cut_s is not None and pause > pause_cut_s
        if steps.bout[j] != steps.bout[j - 1] and (not use_gyro or long_pause):
            reason = Cut.PAUSE  # the gyro tells if a short pause hides a turn; a long one cuts anyway
        elif use_mag and np.max(np.linalg.norm(y_m[first:j] - y_m[j], axis=1)) >= gamma2:  # eq. (12)
            reason = Cut.DIRECTION
        elif heading is not None and abs(heading[j] - heading[first]) > turn:
            reason = Cut.TURN
        elif total + steps.peak_norm[j] >= gamma3:  # eq. (13)
            reason = Cut.LENGTH
        if reason is not None:
            close(j, reason)
            first = j
            total = 0.0
        total += steps.peak_norm[j]
    close(steps.count, Cut.END)
    if settings.segmentation.balance_length:
        segments = _balanced(segments, steps, settings.resolved_gamma3())
    return segments


def _balanced(segments: list[Segment], steps: Steps, gamma3: float) -> list[Segment]:
    """Rule (13) for a replay: each straight run longer than γ3 is cut into the fewest pieces of at most
    γ3 and of about equal Σ y_a,max, instead of γ3-long pieces and a short left-over at its end."""
    out: list[Segment] = []
    for seg in segments:
        k = int(np.ceil(seg.peak_sum / gamma3 - 1e-9)) if seg.peak_sum > 0 else 1
        cum = np.cumsum(steps.peak_norm[seg.first_step : seg.stop_step])
        cuts = [seg.first_step]
        for i in range(1, k):
            cuts.append(seg.first_step + int(np.searchsorted(cum, i * cum[-1] / k)) + 1)
        cuts.append(seg.stop_step)
        cuts = sorted(set(cuts))
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            out.append(
                _segment(steps, len(out) + 1, a, b, Cut.LENGTH if b < seg.stop_step else seg.cut_reason)
            )
    return out


def span(steps: Steps, first: Segment, last: Segment) -> Segment:
    """One segment of the steps from ``first``'s first step to ``last``'s last (consecutive segments
    joined: its index is ``first``'s, its cut reason ``last``'s)."""
    return _segment(steps, first.index, first.first_step, last.stop_step, last.cut_reason)


def whole_walk(steps: Steps) -> Segment:
    """All of the walk's steps as one segment (for its distance knots, :func:`distance_knots`)."""
    return _segment(steps, 1, 0, steps.count, Cut.END)


def _segment(steps: Steps, index: int, first: int, stop: int, reason: Cut) -> Segment:
    """The segment of steps ``first .. stop - 1``."""
    return Segment(
        index=index,
        first_step=first,
        stop_step=stop,
        t_start_s=float(steps.start_time_s[first]),
        t_end_s=float(steps.peak_time_s[stop - 1]),
        peak_sum=float(np.sum(steps.peak_norm[first:stop])),
        cut_reason=reason,
    )


def distance_knots(segment: Segment, steps: Steps) -> tuple[np.ndarray, np.ndarray]:
    """Times and cumulative Σ y_a,max at the start and the heel strike of each step (Fig. 6, steps 1–3).

    Distance walked at those times is α times the second array.  A step starting after a pause (its
    start later than the previous strike) adds a knot there, so the walker stands still in between.
    """
    sl = slice(segment.first_step, segment.stop_step)
    start, peak = steps.start_time_s[sl], steps.peak_time_s[sl]
    cum = np.concatenate([[0.0], np.cumsum(steps.peak_norm[sl])])
    after_pause = np.concatenate([[True], start[1:] > peak[:-1]])
    t = np.empty(2 * len(peak))
    d = np.empty(2 * len(peak))
    t[0::2], t[1::2] = start, peak
    d[0::2], d[1::2] = cum[:-1], cum[1:]
    keep = np.ones(len(t), dtype=bool)
    keep[0::2] = after_pause
    return t[keep], d[keep]


def resample_times(segment: Segment, steps: Steps, alpha: float, cell_length_m: float) -> np.ndarray:
    """Times at which the walker had covered 0, G, 2G, … of the segment (Fig. 6, steps 4–7).

    N_seg = ⌊α Σ y_a,max / G⌋ + 1 points; the time of each is interpolated linearly between the heel
    strikes, with the distance growing linearly within each step.
    """
    t, d = distance_knots(segment, steps)
    length = alpha * d[-1]
    n = int(np.floor(length / cell_length_m + 1e-9)) + 1
    s = np.arange(n) * cell_length_m / alpha
    return np.interp(s, d, t)


def sample_field(time_s: np.ndarray, mag: np.ndarray, at_s: np.ndarray) -> np.ndarray:
    """Magnetometer vectors at the given times, linearly interpolated per axis, shape (len(at_s), 3)."""
    cols = np.ascontiguousarray(mag.T)
    return np.stack([np.interp(at_s, time_s, cols[i]) for i in range(3)], axis=1)
