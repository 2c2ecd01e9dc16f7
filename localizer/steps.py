"""Step detection and step length, eqs. (10)–(11), and the gravity reference b_z, eqs. (4)–(5)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import percentile_filter, uniform_filter1d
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
    soft_peak_index, soft_peak_time_s : ndarray, shape (K,) or None
        The soft steps at the bouts' ends (``step_bout_end_motion``): a walker's first step from a stand
        and last step into one.  They are steps of the count (:attr:`total_count`,
        :attr:`every_peak_time_s`) but not of the dead reckoning: none of the J steps above, they carry
        the walker nowhere and no segment holds them (docs/algorithm.md "Steps").
    """

    peak_index: np.ndarray
    peak_time_s: np.ndarray
    peak_norm: np.ndarray
    start_time_s: np.ndarray
    bout: np.ndarray
    turning: np.ndarray | None = None
    raw_peak_norm: np.ndarray | None = None
    soft_peak_index: np.ndarray | None = None
    soft_peak_time_s: np.ndarray | None = None

    @property
    def count(self) -> int:
        """J, the steps of the dead reckoning."""
        return int(self.peak_index.shape[0])

    @property
    def total_count(self) -> int:
        """Every step found: the dead reckoning's J and the soft steps at the bouts' ends."""
        return self.count + (0 if self.soft_peak_index is None else int(self.soft_peak_index.shape[0]))

    @property
    def every_peak_time_s(self) -> np.ndarray:
        """The heel strikes of every step found (:attr:`total_count`), sorted."""
        if self.soft_peak_time_s is None or self.soft_peak_time_s.size == 0:
            return self.peak_time_s
        return np.sort(np.concatenate([self.peak_time_s, self.soft_peak_time_s]))

    def describe(self) -> str:
        """'J steps', with the soft ones at the bouts' ends when there are any (reports, the viewer)."""
        soft = self.total_count - self.count
        return f"{self.count} steps" + (f" (+{soft} soft at bouts' ends, no length)" if soft else "")

    def lengths_m(self, alpha: float | np.ndarray) -> np.ndarray:
        """Step lengths l_j = α · y_a,max,j, eq. (10)."""
        return np.asarray(alpha) * self.peak_norm  # eq. (10)


def acc_norm(acc_body: np.ndarray) -> np.ndarray:
    """‖y_a‖ per sample (the quantity of the paper's Fig. 5)."""
    return np.sqrt(np.einsum("ni,ni->n", acc_body, acc_body))


def _window_sum(x: np.ndarray, half: int) -> np.ndarray:
    """Σ x over [i − half, i + half] (clipped at the ends), for every i; x is (N,) or (N, k)."""
    c = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)])
    n = x.shape[0]
    i = np.arange(n)
    return c[np.minimum(i + half + 1, n)] - c[np.maximum(i - half, 0)]


def _periodicity(x: np.ndarray, half: int, lags: range, at: np.ndarray, min_fill: float = 0.0) -> np.ndarray:
    """At each sample index in ``at``, the largest normalised autocorrelation of ``x`` over the window of
    ±``half`` samples around it, at any lag in ``lags`` (x is zero-mean locally); −1 where no lag fits
    or the window, cut by the walk's ends, holds fewer than ``min_fill`` of its pairs.

    The pairs (i, i + lag) are centred at i + lag / 2; their windowed sums come from one cumulative sum per
    lag, read only where asked (a walk's candidates, not every sample)."""
    n = x.shape[0]
    best = np.full(at.shape[0], -1.0)
    for lag in lags:
        if lag >= n:
            break
        m = n - lag
        j = at - lag // 2  # the pair index centred on each asked sample
        ok = (j >= 0) & (j < m)
        if not ok.any():
            continue
        jj = j[ok]
        hi, lo = np.minimum(jj + half + 1, m), np.maximum(jj - half, 0)
        a, b = x[:-lag], x[lag:]
        sums = []
        for prod in (a * b, a * a, b * b):
            c = np.concatenate([[0.0], np.cumsum(prod)])
            sums.append(c[hi] - c[lo])
        r = sums[0] / np.sqrt(np.maximum(sums[1] * sums[2], 1e-300))
        if min_fill > 0:
            r = np.where(hi - lo >= min_fill * (2 * half + 1), r, -1.0)
        best[ok] = np.maximum(best[ok], r)
    return best


def motion_ratio(acc: np.ndarray, dt: float) -> np.ndarray:
    """Per sample, how much the sensor moves beyond its noise: the RMS over ±0.5 s of the acceleration
    vector low-passed over 0.2 s less its mean over ±1 s (gravity and slow attitude changes), divided by
    the RMS that white noise of the walk's own level would leave after that low-pass (per-axis noise from
    the robust sd of sample-to-sample differences).  About 1 while standing still, 4-30 while walking: the
    trunk sways, rises and falls at step and stride frequency even when the heel strikes are soft."""
    lp_w = max(1, int(round(0.2 / dt)))
    low = uniform_filter1d(acc, lp_w, axis=0, mode="nearest")
    base = uniform_filter1d(acc, 2 * int(round(1.0 / dt)) + 1, axis=0, mode="nearest")
    power = uniform_filter1d(np.sum((low - base) ** 2, axis=1), 2 * int(round(0.5 / dt)) + 1, mode="nearest")
    per_axis = 1.4826 * np.median(np.abs(np.diff(acc, axis=0)), axis=0) / np.sqrt(2.0)
    white = float(np.sqrt(np.sum(per_axis**2) / lp_w))
    return np.sqrt(np.maximum(power, 0.0)) / max(white, 1e-9)


def _track(
    time_s: np.ndarray,
    steps: np.ndarray,
    weak: np.ndarray,
    moving: np.ndarray,
    smooth: np.ndarray,
    cap_s: float,
    window: float,
) -> np.ndarray:
    """The steps the thresholds missed, found by the walk's own cadence (``docs/algorithm.md``, "Steps").

    Only inside a gap between two found steps with the sensor moving all the way (``moving``): there the
    walker walks on.  From each end of a gap longer than 1.5 local periods P, one period on (or back) the
    highest ``weak`` candidate within ±``window`` · P of the predicted time is a step, and so on from it,
    until the other end is reached or no candidate is there.  Never past a bout's first or last step
    towards a pause or the walk's ends: there the candidates are a stand's shuffles and the phone's
    handling as often as soft steps (the IPIN 2023 walks' far landmark; docs/algorithm.md "Steps").
    P is the 35th percentile of the step intervals (up to ``cap_s``) within six intervals either side: a
    low percentile, so that intervals with a missed step do not lengthen it.  Returns the sample indices
    of the steps added (sorted, none within P / 2 of a found step or of each other)."""
    n = steps.size
    if n < 3 or weak.size == 0:
        return np.zeros(0, dtype=np.int64)
    st = time_s[steps]
    iv = np.diff(st)
    capped = np.where(iv <= cap_s, iv, np.nan)
    if np.all(np.isnan(capped)):
        return np.zeros(0, dtype=np.int64)
    fill = float(np.nanmedian(capped))
    period_iv = percentile_filter(np.where(np.isnan(capped), fill, capped), 35, size=13, mode="nearest")
    period = np.empty(n)  # at each step: the period of the intervals on either side
    period[0], period[-1] = period_iv[0], period_iv[-1]
    period[1:-1] = np.minimum(period_iv[:-1], period_iv[1:])
    still = np.concatenate([[0], np.cumsum(~moving)])
    lt = time_s[weak]
    added: list[int] = []
    for q in range(n):
        p = float(period[q])
        for sign in (1, -1):
            nb = q + sign
            if not 0 <= nb < n:
                continue  # the walk's first or last step: no gap to fill
            limit = st[nb]
            if abs(limit - st[q]) <= 1.5 * p:
                continue
            if still[max(steps[q], steps[nb]) + 1] != still[min(steps[q], steps[nb])]:
                continue  # the sensor stood still in the gap: a pause, not missed steps
            t0 = st[q]
            while True:
                expect = t0 + sign * p
                if sign * (limit - expect) < 0.5 * p:
                    break
                a, b = np.searchsorted(lt, [expect - window * p, expect + window * p])
                if b <= a:
                    break
                best = int(weak[a + int(np.argmax(smooth[weak[a:b]]))])
                if sign * (time_s[best] - t0) < 0.5 * p:
                    break
                added.append(best)
                t0 = float(time_s[best])
    if not added:
        return np.zeros(0, dtype=np.int64)
    # keep P / 2 from the found steps and from each other (forward and backward tracks of one gap meet)
    out = np.unique(np.array(added, dtype=np.int64))
    at = np.clip(np.searchsorted(st, time_s[out]), 0, n - 1)
    p_at = period[at]
    gap = np.minimum(np.abs(time_s[out] - st[np.maximum(at - 1, 0)]), np.abs(st[at] - time_s[out]))
    out, p_at = out[gap >= 0.5 * p_at], p_at[gap >= 0.5 * p_at]
    keep: list[int] = []
    for k, idx in enumerate(out):
        if keep and time_s[idx] - time_s[keep[-1]] < 0.5 * p_at[k]:
            if smooth[idx] > smooth[keep[-1]]:
                keep[-1] = int(idx)
            continue
        keep.append(int(idx))
    return np.array(keep, dtype=np.int64)


def _bout_ends(
    time_s: np.ndarray,
    steps: np.ndarray,
    weak: np.ndarray,
    smooth: np.ndarray,
    max_interval_s: float,
    window: float,
) -> np.ndarray:
    """The soft first and last steps of the walking bouts (``docs/algorithm.md``, "Steps").

    For each bout of at least three ``steps`` (sample indices; a pause over ``max_interval_s`` ends a
    bout), one period P before its first step and one after its last (P the median of its first or
    last six intervals), the highest ``weak`` candidate within ±``window`` · P of that time and at least
    P / 2 from the bout's step.  At most one at each end: a stand follows, where the cadence says nothing.
    Returns their sample indices, sorted."""
    if steps.size < 3 or weak.size == 0:
        return np.zeros(0, dtype=np.int64)
    st = time_s[steps]
    first = np.flatnonzero(np.concatenate([[True], np.diff(st) > max_interval_s]))
    last = np.concatenate([first[1:], [steps.size]]) - 1
    lt = time_s[weak]
    out: list[int] = []
    for a, b in zip(first, last, strict=True):
        if b - a < 2:
            continue
        ends = ((a, -1, st[a : min(b, a + 6) + 1]), (b, 1, st[max(a, b - 6) : b + 1]))
        for q, sign, near in ends:
            p = float(np.median(np.diff(near)))
            expect = st[q] + sign * p
            lo, hi = np.searchsorted(lt, [expect - window * p, expect + window * p])
            if hi <= lo:
                continue
            best = int(weak[lo + int(np.argmax(smooth[weak[lo:hi]]))])
            if abs(time_s[best] - st[q]) >= 0.5 * p:
                out.append(best)
    return np.unique(np.array(out, dtype=np.int64))


def detect_steps(time_s: np.ndarray, acc_body: np.ndarray, settings: LocalizerSettings) -> Steps:
    """Find one peak of ‖acc‖ per step (heel strike) and take its value as y_a,max,j.

    No fixed height: the rules adapt to the walk itself (``docs/algorithm.md``, "Steps").  ‖acc‖ is
    smoothed over ``step_smooth_s`` and gravity (its median over the walk) removed.  A candidate is a
    local maximum at least ``step_min_interval_s`` from a higher one whose rise and prominence exceed
    ``step_noise_k`` sd of the smoothed norm's noise (and the floors ``step_min_peak``,
    ``step_min_prominence``).  It is a step if, within ``step_context_s`` of it, the signal repeats itself
    (autocorrelation ≥ ``step_min_periodicity`` at a step-like lag), the sensor keeps gravity's direction
    (``step_min_steadiness``), and it rises at least ``step_rel_height`` of the median rise of the
    steps around it.  Optional (off by default): the sensor must move (``step_min_motion``,
    :func:`motion_ratio`), weak peaks where the walk's own cadence says a step is due are steps too
    (``step_track_k``, :func:`_track`), and one soft step at each end of a bout is counted but not
    walked (``step_bout_end_motion``, :func:`_bout_ends`; ``Steps.soft_peak_time_s``).  The step's index
    and y_a,max,j are the unsmoothed maximum near the smoothed peak.
    NaN samples are ignored (treated as gravity).
    """
    cfg = settings.steps
    acc = np.asarray(acc_body, dtype=np.float64)
    norm = acc_norm(acc)
    finite = np.isfinite(norm)
    gravity = float(np.median(norm[finite])) if finite.any() else 9.81
    norm = np.where(finite, norm, gravity)
    n = norm.shape[0]
    empty = np.zeros(0)
    none = Steps(np.zeros(0, dtype=np.int64), empty, empty, empty, np.zeros(0, dtype=np.int64))
    if n < 3:
        return none
    dt = float(np.median(np.diff(time_s)))
    width = max(1, int(round(cfg.step_smooth_s / dt)))
    smooth = uniform_filter1d(norm, width, mode="nearest")
    # the smoothed norm's noise: robust sd of its sample-to-sample differences, corrected for the
    # correlation the moving average makes between neighbours
    raw_sd = 1.4826 * float(np.median(np.abs(np.diff(norm)))) / np.sqrt(2.0)
    noise = raw_sd / np.sqrt(width)
    threshold = max(cfg.step_noise_k * noise, cfg.step_min_prominence)
    distance = max(1, int(round(cfg.step_min_interval_s / dt)))
    cand, _ = find_peaks(
        smooth,
        height=max(gravity + threshold, cfg.step_min_peak),
        distance=distance,
        prominence=threshold,
    )
    if cand.size == 0:
        return none
    # periodicity of the gravity-removed norm, locally zero-mean
    half = max(1, int(round(cfg.step_context_s / dt)))
    x = smooth - uniform_filter1d(smooth, 2 * half + 1, mode="nearest")
    lags = range(max(1, distance), max(distance + 1, int(round(cfg.step_max_period_s / dt)) + 1))
    periodic = _periodicity(x, half, lags, cand, cfg.step_min_window_fill) >= cfg.step_min_periodicity
    # steadiness: gravity keeps its direction in the sensor frame
    acc_f = np.where(finite[:, None], acc, 0.0)
    one_s = max(1, int(round(1.0 / dt)))
    mean_vec = _window_sum(acc_f, one_s)
    mean_norm = _window_sum(np.where(finite, acc_norm(acc_f), gravity), one_s)
    steady_all = np.linalg.norm(mean_vec, axis=1) / np.maximum(mean_norm, 1e-9) >= cfg.step_min_steadiness
    steady = steady_all[cand]
    # motion: the trunk moves beyond the sensor's noise (no step while standing, however a noise peak
    # happens to fall)
    use_ratio = cfg.step_min_motion > 0 or cfg.step_bout_end_motion is not None
    ratio = motion_ratio(acc_f, dt) if use_ratio else None
    moving = np.ones(n, bool) if ratio is None or cfg.step_min_motion <= 0 else ratio >= cfg.step_min_motion
    keep = periodic & steady & moving[cand]
    # relative height among the kept steps nearby
    rise = smooth[cand] - gravity
    t_c = time_s[cand]
    rel_ok = np.zeros(cand.size, dtype=bool)
    kept = np.flatnonzero(keep)
    for i in kept:
        near = kept[np.abs(t_c[kept] - t_c[i]) <= cfg.step_context_s]
        rel_ok[i] = rise[i] >= cfg.step_rel_height * float(np.median(rise[near]))
    cand = cand[keep & rel_ok]
    # weak peaks for the cadence rule and the soft steps at the bouts' ends: the sensor steady, rising
    # step_track_k sd of the noise (step_noise_k without it)
    weak = np.zeros(0, dtype=np.int64)
    if (cfg.step_track_k is not None or cfg.step_bout_end_motion is not None) and cand.size > 2:
        k_weak = (cfg.step_noise_k if cfg.step_track_k is None else cfg.step_track_k) * noise
        weak, _ = find_peaks(smooth, height=gravity + k_weak, prominence=k_weak)
        weak = weak[steady_all[weak]]
    # the walk's own cadence: weak peaks where the next step is due (and the sensor moving)
    if cfg.step_track_k is not None and cand.size > 2:
        due = weak[moving[weak]]
        extra = _track(time_s, cand, due, moving, smooth, cfg.step_max_interval_s, cfg.step_track_window)
        if extra.size:
            cand = np.union1d(cand, extra)
    # soft steps at the bouts' ends: counted, not walked
    soft = np.zeros(0, dtype=np.int64)
    if cfg.step_bout_end_motion is not None and ratio is not None and cand.size > 2:
        ends = weak[ratio[weak] >= cfg.step_bout_end_motion]
        soft = _bout_ends(time_s, cand, ends, smooth, cfg.step_max_interval_s, cfg.step_track_window)
    # the heel strike: the unsmoothed maximum within the smoothing window around the smoothed peak
    reach = width // 2 + 1

    def strikes(at: np.ndarray) -> np.ndarray:
        out = np.empty_like(at)
        for q, k in enumerate(at):
            lo, hi = max(0, k - reach), min(n, k + reach + 1)
            out[q] = lo + int(np.argmax(norm[lo:hi]))
        return np.unique(out) if out.size > 1 else out

    peaks = strikes(cand)
    soft = strikes(soft)
    if soft.size and peaks.size:  # never a second step at a walked one (bouts 2-3 s apart)
        near = np.min(np.abs(time_s[soft][:, None] - time_s[peaks][None, :]), axis=1)
        soft = soft[near >= cfg.step_min_interval_s]
    peak_time = time_s[peaks]
    intervals = np.diff(peak_time)
    new_bout = np.concatenate([[True], intervals > cfg.step_max_interval_s])
    bout = np.cumsum(new_bout) - 1
    typical = float(np.median(intervals[intervals <= cfg.step_max_interval_s])) if intervals.size else 0.55
    if not np.isfinite(typical):
        typical = 0.55
    start = np.empty_like(peak_time)
    if peaks.size:
        start[1:] = peak_time[:-1]
        start[0] = peak_time[0] - typical
        start[new_bout] = peak_time[new_bout] - typical
        start = np.maximum(start, time_s[0])
    return Steps(
        peaks.astype(np.int64),
        peak_time,
        norm[peaks],
        start,
        bout.astype(np.int64),
        soft_peak_index=soft.astype(np.int64) if cfg.step_bout_end_motion is not None else None,
        soft_peak_time_s=time_s[soft] if cfg.step_bout_end_motion is not None else None,
    )


STAND_BOUT_STEPS = 3
"""A walking bout of fewer steps is shuffling while standing (``in_place_steps``)."""
TURN_ROUND_DEG = 90.0
"""A pause the walker leaves facing more than this away from where it came in is a turn-round."""
TURN_ROUND_TOLERANCE_DEG = 20.0
"""Around a turn-round, a step this far off its bout's heading is turned on the spot."""


def in_place_steps(bout: np.ndarray, heading_rad: np.ndarray) -> np.ndarray:
    """Steps that carry the walker nowhere (``StepSettings.in_place_steps``; magnetic positioning's
    usual pattern at a landmark: walk up, stand, turn round, walk back), shape (J,) bool:

    - every step of a bout of fewer than :data:`STAND_BOUT_STEPS` steps (shuffling while standing), when
      the walk has a longer bout;
    - around a turn-round — a pause between two longer bouts that the walker leaves facing more than
      :data:`TURN_ROUND_DEG` away from its heading coming in — the last steps of the bout before and the
      first of the bout after that are more than :data:`TURN_ROUND_TOLERANCE_DEG` off their bout's
      heading (the median over its steps 3-8 from that end).

    ``heading_rad``: the gyroscope's heading about the up direction at each step's strike, unwrapped.
    Chosen on the IPIN 2023 routes' stands at the far landmark (``magloc experiment realdata``), where
    the detector counts 2-5 such steps, 1-3 m that the walker did not walk."""
    still = np.zeros(bout.shape, dtype=bool)
    walking = []
    for b in np.unique(bout):
        idx = np.flatnonzero(bout == b)
        if idx.size < STAND_BOUT_STEPS:
            still[idx] = True
        else:
            walking.append(idx)
    if not walking:  # no bout to tell shuffling from: a walk of a few steps keeps them
        return np.zeros(bout.shape, dtype=bool)
    tol = math.radians(TURN_ROUND_TOLERANCE_DEG)
    for before, after in zip(walking[:-1], walking[1:], strict=True):
        h_in = float(np.median(heading_rad[before[max(0, before.size - 8) : max(1, before.size - 3)]]))
        h_out = float(np.median(heading_rad[after[min(3, after.size - 1) : 8]]))
        if abs(h_out - h_in) <= math.radians(TURN_ROUND_DEG):
            continue
        for ends, h in ((before[::-1], h_in), (after, h_out)):
            for j in ends:
                if abs(heading_rad[j] - h) <= tol:
                    break
                still[j] = True
    return still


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
