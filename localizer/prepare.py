"""A walk made ready for matching: NaN samples filled, the magnetometer in a.u. (smoothed over a step,
tilt-compensated as set), steps (10) and b_z (4)–(5), the segments (12)–(13), and each segment resampled
every G metres (Fig. 6)."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.ndimage import uniform_filter1d

from sessions.model import Walk

from .errors import LocalizerError, WalkError
from .segments import Segment, cut_segments, heading_at, resample_times, sample_field
from .settings import BzSource, LocalizerSettings
from .steps import Steps, detect_steps, gravity_direction, in_place_steps, standstill_bz

log = logging.getLogger(__name__)


def _fill_nan(time_s: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, int]:
    bad = ~np.all(np.isfinite(x), axis=1)
    if not bad.any():
        return x, 0
    if bad.all():
        raise LocalizerError("every sample is NaN")
    good = ~bad
    out = x.copy()
    for i in range(3):
        out[bad, i] = np.interp(time_s[bad], time_s[good], x[good, i])
    return out, int(bad.sum())


def resample_signature(survey_z: np.ndarray, survey_G: float, G: float) -> np.ndarray:
    """The signature at the centres of cells of length G over the same corridor (linear interpolation)."""
    n_old = survey_z.shape[0]
    length = n_old * survey_G
    n_new = int(math.floor(length / G + 1e-9))
    if n_new < 2:
        raise LocalizerError(f"cell length {G} m leaves fewer than 2 cells in a {length:.1f} m corridor")
    x_old = (np.arange(n_old) + 0.5) * survey_G
    x_new = (np.arange(n_new) + 0.5) * G
    return np.stack([np.interp(x_new, x_old, survey_z[:, i]) for i in range(3)], axis=1)


def levelling_rotations(time_s: np.ndarray, acc: np.ndarray, window_s: float) -> np.ndarray:
    """(N, 3, 3): for each sample the rotation that takes the low-passed gravity to e_z (the smallest)."""
    dt = float(np.median(np.diff(time_s)))
    width = max(1, int(round(window_s / dt)))
    g = uniform_filter1d(acc, width, axis=0, mode="nearest")
    g = g / np.linalg.norm(g, axis=1, keepdims=True)
    ez = np.array([0.0, 0.0, 1.0])
    v = np.cross(g, ez)
    c = g @ ez
    vx = np.zeros((len(g), 3, 3))
    vx[:, 0, 1], vx[:, 0, 2], vx[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    vx[:, 1, 0], vx[:, 2, 0], vx[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return np.eye(3) + vx + (vx @ vx) / (1.0 + c)[:, None, None]


def level_field(time_s: np.ndarray, acc: np.ndarray, mag: np.ndarray, window_s: float) -> np.ndarray:
    """Tilt-compensate each magnetometer sample: rotate it so the low-passed gravity is e_z."""
    return np.einsum("nij,nj->ni", levelling_rotations(time_s, acc, window_s), mag)


@dataclass(frozen=True, eq=False)
class PreparedWalk:
    """A walk ready for matching: magnetometer in a.u. (smoothed / levelled as set), steps, segments."""

    time_s: np.ndarray
    mag: np.ndarray
    acc: np.ndarray
    steps: Steps
    segments: list[Segment]
    bz_standstill: np.ndarray | None
    levelled: bool
    hard_iron_body: np.ndarray | None = None
    """The body-frame offset removed before levelling (a.u.; ``estimate_hard_iron``), or None."""
    heading_rad: np.ndarray | None = None
    """The gyroscope's heading about the up axis at each sample (rad, counter-clockwise seen from above,
    from 0 at the first sample), or None without a gyroscope."""


def prepare_walk(
    walk: Walk,
    scale: float,
    settings: LocalizerSettings,
    field_shape: tuple[float, float] | None = None,
) -> PreparedWalk:
    """Steps (10), b_z (4)–(5), the magnetometer in a.u. and the segments (12)–(13).

    ``field_shape``: the survey's (vertical, horizontal) field in a.u. (:func:`localizer.hard_iron.
    survey_field_shape`), for ``estimate_hard_iron``."""
    t = walk.time_s
    if walk.n_samples < 3:
        raise WalkError(f"the walk has only {walk.n_samples} samples")
    if np.any(np.diff(t) <= 0):
        raise WalkError("walk timestamps are not strictly increasing")
    acc, n_bad_acc = _fill_nan(t, walk.acc_body)
    mag, n_bad_mag = _fill_nan(t, walk.mag_body)
    if n_bad_acc or n_bad_mag:
        log.warning(
            "filled %d NaN accelerometer and %d NaN magnetometer samples by interpolation",
            n_bad_acc,
            n_bad_mag,
        )
    mag = mag / scale
    steps = detect_steps(t, acc, settings)
    if steps.count == 0:
        peak = float(np.max(np.linalg.norm(acc, axis=1)))
        raise WalkError(
            f"no walking steps detected ({walk.n_samples} samples; the largest acceleration norm is "
            f"{peak:.1f} m/s², the step threshold {settings.steps.step_min_peak} m/s²)"
        )
    bz0 = standstill_bz(t, acc, steps, settings)
    levelled = settings.steps.level_magnetometer
    hard_iron = None
    if levelled and settings.steps.estimate_hard_iron and field_shape is not None:
        from .hard_iron import estimate_hard_iron

        fit = estimate_hard_iron(mag, levelling_rotations(t, acc, 1.0), *field_shape)
        if fit.used:
            hard_iron = fit.offset
            mag = mag - hard_iron
    if settings.steps.smooth_steps > 0 and steps.count > 1:
        interval = float(np.median(np.diff(steps.peak_time_s)))
        dt = float(np.median(np.diff(t)))
        width = max(1, int(round(settings.steps.smooth_steps * interval / dt)))
        mag = uniform_filter1d(mag, width, axis=0, mode="nearest")
    if levelled:
        mag = level_field(t, acc, mag, window_s=1.0)
    bz_cut = np.array([0.0, 0.0, 1.0]) if levelled else (bz0 if bz0 is not None else gravity_direction(acc))
    if settings.steps.turn_step_deg is not None and walk.gyr_body is not None:
        turned = np.abs(
            heading_at(t, walk.gyr_body, bz_cut, steps.peak_time_s)
            - heading_at(t, walk.gyr_body, bz_cut, steps.start_time_s)
        )
        turning = np.rad2deg(turned) > settings.steps.turn_step_deg
        steps = replace(
            steps,
            peak_norm=np.where(turning, 0.0, steps.peak_norm),
            turning=turning,
            raw_peak_norm=steps.peak_norm,
        )
    heading = None if walk.gyr_body is None else _heading_about_up(t, acc, walk.gyr_body)
    if settings.steps.in_place_steps and heading is not None and steps.count:
        still = in_place_steps(steps.bout, heading[steps.peak_index])
        steps = replace(
            steps,
            peak_norm=np.where(still, 0.0, steps.peak_norm),
            raw_peak_norm=steps.peak_norm if steps.raw_peak_norm is None else steps.raw_peak_norm,
        )
    segments = cut_segments(t, mag, steps, settings, gyr_body=walk.gyr_body, bz=bz_cut)
    return PreparedWalk(t, mag, acc, steps, segments, bz0, levelled, hard_iron, heading)


def _heading_about_up(t: np.ndarray, acc: np.ndarray, gyr: np.ndarray, window_s: float = 1.0) -> np.ndarray:
    """The heading (rad) integrated from the gyroscope's rate about the up direction of each moment (the
    accelerometer averaged over ``window_s``), so that it holds however the sensor is held."""
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.01
    width = max(1, int(round(window_s / dt)))
    up = uniform_filter1d(acc, width, axis=0, mode="nearest")
    up /= np.maximum(np.linalg.norm(up, axis=1, keepdims=True), 1e-9)
    rate = np.einsum("ni,ni->n", np.nan_to_num(gyr), up)
    return np.cumsum(rate * np.diff(t, prepend=t[0]))


def segment_bz(prep: PreparedWalk, seg: Segment, settings: LocalizerSettings) -> np.ndarray:
    if prep.levelled:
        return np.array([0.0, 0.0, 1.0])
    if settings.steps.bz_source == BzSource.STANDSTILL and prep.bz_standstill is not None:
        return prep.bz_standstill
    mask = (prep.time_s >= seg.t_start_s) & (prep.time_s <= seg.t_end_s)
    return gravity_direction(prep.acc[mask] if mask.sum() > 3 else prep.acc)


def segment_samples(prep: PreparedWalk, seg: Segment) -> slice:
    """The samples a segment's resampling interpolates between: from the last one before its start to the
    first one after its end."""
    lo = max(0, int(np.searchsorted(prep.time_s, seg.t_start_s)) - 1)
    hi = min(len(prep.time_s), int(np.searchsorted(prep.time_s, seg.t_end_s)) + 2)
    return slice(lo, hi)


def resample_segment(prep: PreparedWalk, seg: Segment, alphas: np.ndarray, G: float) -> list[np.ndarray]:
    """The segment resampled every G metres for each α (Fig. 6), on the segment's own samples only."""
    own = segment_samples(prep, seg)
    t = prep.time_s[own]
    mag = np.ascontiguousarray(prep.mag[own])
    return [sample_field(t, mag, resample_times(seg, prep.steps, a, G)) for a in alphas]
