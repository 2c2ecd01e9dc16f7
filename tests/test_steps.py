"""Step detection (eq. (10)) and the gravity reference b_z (eqs. (4)–(5)).

Oracles: a plain Python scan of ‖acc‖ with the detector's rules (local maximum, height, minimum
interval keeping the higher peak, prominence), and the simulator's truth (heel-strike times, y_a,max).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import ONE_WAY, ROUND_TRIP

from localizer.settings import LocalizerSettings
from localizer.steps import Steps, acc_norm, detect_steps, gravity_direction, standstill_bz
from sessions.model import Walk

ACC_NOISE = 0.15  # m/s² per axis, the simulator's default (conftest)


def _slow_peaks(x: list[float], height: float, distance: int, prominence: float) -> list[int]:
    """Local maxima of x with the detector's rules, one sample at a time.

    1. a local maximum rises strictly and falls strictly (the middle of a flat top);
    2. its value is at least ``height``;
    3. of two maxima closer than ``distance`` samples the higher is kept (highest first);
    4. its prominence — height above the higher of the lowest points between it and the nearest
       higher sample on each side (or the signal's end) — is at least ``prominence``.
    """
    n = len(x)
    peaks = []
    i = 1
    while i < n - 1:
        if x[i - 1] < x[i]:
            ahead = i + 1
            while ahead < n - 1 and x[ahead] == x[i]:
                ahead += 1
            if x[ahead] < x[i]:
                peaks.append((i + ahead - 1) // 2)
                i = ahead
                continue
        i += 1
    peaks = [p for p in peaks if x[p] >= height]
    keep = [True] * len(peaks)
    for j in sorted(range(len(peaks)), key=lambda q: x[peaks[q]], reverse=True):
        if not keep[j]:
            continue
        for k in range(len(peaks)):
            if k != j and abs(peaks[k] - peaks[j]) < distance:
                keep[k] = False
    peaks = [p for p, k in zip(peaks, keep, strict=True) if k]
    out = []
    for p in peaks:
        left_min = x[p]
        i = p
        while i >= 0 and x[i] <= x[p]:
            left_min = min(left_min, x[i])
            i -= 1
        right_min = x[p]
        i = p
        while i < n and x[i] <= x[p]:
            right_min = min(right_min, x[i])
            i += 1
        if x[p] - max(left_min, right_min) >= prominence:
            out.append(p)
    return out


def _oracle(walk: Walk, s: LocalizerSettings) -> list[int]:
    norm = [float(v) if np.isfinite(v) else 9.81 for v in acc_norm(walk.acc_body)]
    distance = max(1, int(round(s.steps.step_min_interval_s / float(np.median(np.diff(walk.time_s))))))
    return _slow_peaks(norm, s.steps.step_min_peak, distance, s.steps.step_min_prominence)


SETTINGS = {
    "default": LocalizerSettings(),
    "low thresholds": LocalizerSettings.paper(
        step_min_peak=10.0, step_min_prominence=0.3, step_min_interval_s=0.1
    ),
    "long interval": LocalizerSettings.paper(step_min_interval_s=0.8),
    "high prominence": LocalizerSettings.paper(step_min_prominence=4.0),
}


@pytest.mark.parametrize("name", list(SETTINGS))
@pytest.mark.parametrize("route", [ONE_WAY, ROUND_TRIP])
def test_detector_matches_slow_scan(walk_factory, name: str, route: str) -> None:
    walk = walk_factory(1, route)
    s = SETTINGS[name]
    steps = detect_steps(walk.time_s, walk.acc_body, s)
    want = _oracle(walk, s)
    assert len(want) > 10
    np.testing.assert_array_equal(steps.peak_index, want)
    np.testing.assert_array_equal(steps.peak_time_s, walk.time_s[want])
    np.testing.assert_allclose(steps.peak_norm, acc_norm(walk.acc_body)[want], rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_steps_match_the_simulated_truth_without_noise(walk_factory, seed: int) -> None:
    """acc_noise = 0: every heel strike (turns included) found at its sample, y_a,max exact."""
    walk = walk_factory(seed, ROUND_TRIP, acc_noise=0.0)
    steps = detect_steps(walk.time_s, walk.acc_body, LocalizerSettings())
    truth = walk.truth
    assert steps.count == truth.step_times_s.size
    np.testing.assert_allclose(steps.peak_time_s, truth.step_times_s, atol=1e-9)
    np.testing.assert_allclose(steps.peak_norm, truth.step_peak_acc, rtol=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_steps_match_the_simulated_truth_with_noise(walk_factory, seed: int) -> None:
    """σ = 0.15 m/s² per axis: the strike sample or a neighbour wins (shock σ ≥ 13 ms at 10 ms
    sampling); the peak norm is off by the noise of a few samples, within 5σ."""
    walk = walk_factory(seed, ONE_WAY)
    steps = detect_steps(walk.time_s, walk.acc_body, LocalizerSettings())
    truth = walk.truth
    dt = 1.0 / walk.sample_rate_hz
    assert steps.count == truth.step_times_s.size
    assert np.max(np.abs(steps.peak_time_s - truth.step_times_s)) <= 2 * dt + 1e-9
    err = steps.peak_norm - truth.step_peak_acc
    assert np.max(np.abs(err)) < 5 * ACC_NOISE
    assert abs(np.mean(err)) < ACC_NOISE  # no gross bias
    assert steps.bout.tolist() == [0] * steps.count


def test_every_walking_strike_of_a_round_trip_is_found(walk_factory) -> None:
    walk = walk_factory(0, ROUND_TRIP)
    steps = detect_steps(walk.time_s, walk.acc_body, LocalizerSettings())
    truth = walk.truth
    walking = truth.step_times_s[~truth.step_is_turn]
    nearest = np.min(np.abs(steps.peak_time_s[None, :] - walking[:, None]), axis=1)
    assert np.max(nearest) <= 0.02 + 1e-9


def test_step_starts_are_the_previous_strikes(walk_factory) -> None:
    walk = walk_factory(2, ONE_WAY)
    steps = detect_steps(walk.time_s, walk.acc_body, LocalizerSettings())
    np.testing.assert_array_equal(steps.start_time_s[1:], steps.peak_time_s[:-1])
    typical = np.median(np.diff(steps.peak_time_s))
    assert steps.start_time_s[0] == pytest.approx(steps.peak_time_s[0] - typical)
    np.testing.assert_allclose(steps.lengths_m(0.04), 0.04 * steps.peak_norm)


def test_no_steps_while_standing(standing_walk) -> None:
    steps = detect_steps(standing_walk.time_s, standing_walk.acc_body, LocalizerSettings())
    assert steps.count == 0
    assert steps.peak_index.shape == (0,) and steps.peak_norm.shape == (0,)


def test_no_steps_in_too_few_samples() -> None:
    acc = np.array([[0.0, 0.0, 9.81], [0.0, 0.0, 15.0]])
    assert detect_steps(np.array([0.0, 0.01]), acc, LocalizerSettings()).count == 0


def _with_nan(walk: Walk, rows: np.ndarray) -> Walk:
    acc = walk.acc_body.copy()
    acc[rows] = np.nan
    return dataclasses.replace(walk, acc_body=acc)


def test_nan_samples_away_from_strikes_change_nothing(walk_factory) -> None:
    walk = walk_factory(1, ONE_WAY)
    s = LocalizerSettings()
    clean = detect_steps(walk.time_s, walk.acc_body, s)
    rng = np.random.default_rng(20)
    near = np.zeros(walk.n_samples, dtype=bool)
    for k in clean.peak_index:
        near[max(0, k - 8) : k + 9] = True
    rows = rng.choice(np.flatnonzero(~near), size=walk.n_samples // 30, replace=False)
    got = detect_steps(walk.time_s, _with_nan(walk, rows).acc_body, s)
    np.testing.assert_array_equal(got.peak_index, clean.peak_index)
    np.testing.assert_array_equal(got.peak_norm, clean.peak_norm)


def test_nan_block_over_a_strike_loses_only_that_step(walk_factory) -> None:
    walk = walk_factory(1, ONE_WAY)
    s = LocalizerSettings()
    clean = detect_steps(walk.time_s, walk.acc_body, s)
    k = int(clean.peak_index[20])
    rows = np.arange(k - 15, k + 16)  # ±0.15 s: the strike and the crest of the trunk oscillation
    noisy = _with_nan(walk, rows)
    got = detect_steps(walk.time_s, noisy.acc_body, s)
    assert got.count == clean.count - 1
    assert set(got.peak_index) == set(clean.peak_index) - {k}
    np.testing.assert_array_equal(got.peak_index, _oracle(noisy, s))


def test_a_pause_starts_a_new_bout(walk_factory) -> None:
    """Insert 3 s of standing after the 30th strike: one new bout, its first step starts one median
    interval before its strike."""
    walk = walk_factory(0, ONE_WAY)
    s = LocalizerSettings()
    clean = detect_steps(walk.time_s, walk.acc_body, s)
    cut = int(clean.peak_index[29]) + 25
    rng = np.random.default_rng(21)
    still = np.array([[0.0, 0.0, 0.0]]) + walk.truth.R_body_nav[:, 2] * 9.81
    pause = still + rng.normal(0.0, ACC_NOISE, (300, 3))
    acc = np.vstack([walk.acc_body[:cut], pause, walk.acc_body[cut:]])
    t = np.arange(acc.shape[0]) / walk.sample_rate_hz
    steps = detect_steps(t, acc, s)
    assert steps.count == clean.count
    assert steps.bout.tolist() == [0] * 30 + [1] * (clean.count - 30)
    typical = np.median(np.diff(clean.peak_time_s))
    assert steps.start_time_s[30] == pytest.approx(steps.peak_time_s[30] - typical, abs=0.02)
    assert steps.peak_time_s[30] - steps.peak_time_s[29] > s.steps.step_max_interval_s


def test_standstill_bz_is_the_true_up_direction(walk_factory) -> None:
    """Eqs. (4)–(5): the mean acceleration of ~1 s standing, normalised.  With n samples of noise σ
    the direction error is about σ / (g √n) per perpendicular axis; allowed 6 times that."""
    walk = walk_factory(1, ONE_WAY)
    s = LocalizerSettings()
    steps = detect_steps(walk.time_s, walk.acc_body, s)
    bz = standstill_bz(walk.time_s, walk.acc_body, steps, s)
    assert bz is not None
    n = int(s.steps.standstill_s * walk.sample_rate_hz)
    truth = walk.truth.R_body_nav[:, 2]
    angle = np.arccos(np.clip(bz @ truth, -1.0, 1.0))
    assert angle < 6.0 * ACC_NOISE / (9.81 * np.sqrt(n))
    assert np.linalg.norm(bz) == pytest.approx(1.0)


def test_standstill_bz_needs_a_still_period(walk_factory) -> None:
    """A walk cut to start mid-stride has no standstill before its first step."""
    walk = walk_factory(1, ONE_WAY)
    s = LocalizerSettings()
    k0 = int(walk.truth.step_times_s[5] * walk.sample_rate_hz)
    t = walk.time_s[k0:] - walk.time_s[k0]
    acc = walk.acc_body[k0:]
    steps = detect_steps(t, acc, s)
    assert steps.count > 0
    assert standstill_bz(t, acc, steps, s) is None


def test_gravity_direction_ignores_nan_and_handles_zero() -> None:
    acc = np.array([[0.0, 0.0, 9.8], [np.nan, np.nan, np.nan], [0.0, 0.1, 9.8]])
    bz = gravity_direction(acc)
    np.testing.assert_allclose(bz, np.array([0.0, 0.05, 9.8]) / np.hypot(0.05, 9.8))
    np.testing.assert_allclose(gravity_direction(np.zeros((4, 3))), [0.0, 0.0, 1.0])


def test_steps_record_is_consistent(walk_factory) -> None:
    walk = walk_factory(0, ONE_WAY)
    steps: Steps = detect_steps(walk.time_s, walk.acc_body, LocalizerSettings())
    assert steps.count == steps.peak_time_s.size == steps.peak_norm.size == steps.start_time_s.size
    assert np.all(np.diff(steps.peak_time_s) > 0)
    assert np.all(steps.start_time_s < steps.peak_time_s)
    assert np.all(steps.peak_norm >= LocalizerSettings().steps.step_min_peak)
