"""Segment generation (Section 4): the cutting rules (12), (13), gyro turns and pauses, and the
resampling of a segment every G metres (Fig. 6)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import ROUND_TRIP, G

from localizer.estimator import prepare_walk
from localizer.segments import (
    Segment,
    cut_segments,
    distance_knots,
    resample_times,
    sample_field,
    step_mean_field,
)
from localizer.settings import LocalizerSettings
from localizer.steps import Steps

RATE_HZ = 100.0


def _steps(peak_times: np.ndarray, peak_norms: np.ndarray, bout: np.ndarray | None = None) -> Steps:
    """Steps as the detector makes them: each starts at the previous strike (a bout's first one
    median interval before its strike)."""
    peak_times = np.asarray(peak_times, dtype=np.float64)
    bout = np.zeros(peak_times.size, dtype=np.int64) if bout is None else np.asarray(bout)
    interval = float(np.median(np.diff(peak_times)))
    start = np.concatenate([[peak_times[0] - interval], peak_times[:-1]])
    first_of_bout = np.concatenate([[True], bout[1:] != bout[:-1]])
    start[first_of_bout] = peak_times[first_of_bout] - interval
    index = np.round(peak_times * RATE_HZ).astype(np.int64)
    return Steps(index, peak_times, np.asarray(peak_norms, dtype=np.float64), start, bout)


def _whole(steps: Steps) -> Segment:
    return Segment(
        1,
        0,
        steps.count,
        float(steps.start_time_s[0]),
        float(steps.peak_time_s[-1]),
        float(steps.peak_norm.sum()),
        "end",
    )


def _mag_per_step(time_s: np.ndarray, steps: Steps, fields: np.ndarray) -> np.ndarray:
    """A magnetometer holding fields[j] from just after strike j − 1 to strike j (and the last value
    after the last strike)."""
    j = np.searchsorted(steps.peak_time_s, time_s - 1e-9, side="left")
    return fields[np.minimum(j, steps.count - 1)]


def _time(steps: Steps) -> np.ndarray:
    return np.arange(0.0, steps.peak_time_s[-1] + 1.0, 1.0 / RATE_HZ)


def _bounds(segments: list[Segment]) -> list[tuple[int, int, str]]:
    return [(s.first_step, s.stop_step, s.cut_reason) for s in segments]


# ------------------------------------------------------------------------------------- resampling


def test_resampling_a_constant_speed_walk() -> None:
    """20 steps of 0.5 s, y_a,max = 15, α = 0.04: 0.6 m steps at 1.2 m/s, 12 m in all, so
    N_seg = ⌊12 / G⌋ + 1 = 9 points at t₀ + i G / v."""
    alpha, period, peak = 0.04, 0.5, 15.0
    steps = _steps(1.0 + period * np.arange(20), np.full(20, peak))
    seg = _whole(steps)
    times = resample_times(seg, steps, alpha, G)
    length = alpha * peak * 20
    assert times.size == math.floor(length / G) + 1 == 9
    speed = alpha * peak / period
    np.testing.assert_allclose(times, 0.5 + np.arange(9) * G / speed, atol=1e-12)
    assert np.all(np.diff(times) > 0)


def test_resampling_knots_are_the_strikes() -> None:
    steps = _steps(np.array([1.0, 1.6, 2.1, 2.7]), np.array([12.0, 14.0, 13.0, 15.0]))
    t, d = distance_knots(_whole(steps), steps)
    np.testing.assert_allclose(t, [0.4, 1.0, 1.6, 2.1, 2.7])
    np.testing.assert_allclose(d, [0.0, 12.0, 26.0, 39.0, 54.0])


@pytest.mark.parametrize("seed", range(5))
def test_resampled_times_sit_at_the_walked_distances(seed: int) -> None:
    """Irregular steps: the distance walked at each resampled time (growing linearly within each
    step, found here by a plain loop over the steps) is i·G."""
    rng = np.random.default_rng(seed)
    n = 25
    periods = rng.uniform(0.4, 0.7, n)
    steps = _steps(2.0 + np.cumsum(periods), rng.uniform(11.0, 19.0, n))
    alpha = rng.uniform(0.03, 0.05)
    times = resample_times(_whole(steps), steps, alpha, G)
    assert times.size == math.floor(alpha * steps.peak_norm.sum() / G + 1e-9) + 1
    assert np.all(np.diff(times) > 0)

    def walked(t: float) -> float:
        total, t_prev = 0.0, float(steps.start_time_s[0])
        for t_peak, y in zip(steps.peak_time_s, steps.peak_norm, strict=True):
            if t >= t_peak:
                total += alpha * y
            else:
                total += alpha * y * max(0.0, t - t_prev) / (t_peak - t_prev)
                break
            t_prev = t_peak
        return total

    np.testing.assert_allclose([walked(t) for t in times], np.arange(times.size) * G, atol=1e-9)


@pytest.mark.parametrize("cells", [1, 3, 7])
def test_point_count_at_an_exact_multiple_of_g(cells: int) -> None:
    """α Σ y = k·G exactly (up to rounding) gives k + 1 points, not k."""
    n = 10
    peak = cells * G / (0.04 * n)
    steps = _steps(1.0 + 0.5 * np.arange(n), np.full(n, peak))
    assert resample_times(_whole(steps), steps, 0.04, G).size == cells + 1


def test_field_sampled_at_the_resampled_times_is_the_known_field(world) -> None:
    """A walker at constant speed over the simulated corridor: the magnetometer (the field at x(t),
    noise-free) sampled at the resampled times is the field every G from the start.  Linear
    interpolation between 100 Hz samples errs by at most Δx² / 8 · max|f''|."""
    corridor = world.corridor
    alpha, period, peak, x0 = 0.04, 0.5, 15.0, 3.0
    steps = _steps(1.0 + period * np.arange(40), np.full(40, peak))
    speed = alpha * peak / period
    t = _time(steps)
    x = x0 + speed * np.clip(t - steps.start_time_s[0], 0.0, None)
    mag = corridor.field_nav(x)
    times = resample_times(_whole(steps), steps, alpha, G)
    got = sample_field(t, mag, times)
    want = corridor.field_nav(x0 + np.arange(times.size) * G)
    fine = np.linspace(0.0, corridor.length_m, 20001)
    h = fine[1] - fine[0]
    f = corridor.field_nav(fine)
    curvature = np.max(np.abs(f[2:] - 2 * f[1:-1] + f[:-2])) / h**2
    dx = speed / RATE_HZ
    np.testing.assert_allclose(got, want, rtol=0, atol=1.2 * dx**2 / 8 * curvature + 1e-12)


def test_step_mean_field_is_the_mean_over_each_step() -> None:
    rng = np.random.default_rng(3)
    steps = _steps(1.0 + 0.55 * np.arange(8), np.full(8, 14.0))
    t = _time(steps)
    mag = rng.normal(size=(t.size, 3))
    got = step_mean_field(t, mag, steps)
    for j in range(steps.count):
        inside = (t >= steps.start_time_s[j]) & (t <= steps.peak_time_s[j])
        np.testing.assert_allclose(got[j], mag[inside].mean(axis=0), atol=1e-12)


# ---------------------------------------------------------------------------------------- the rules


NO_LENGTH_CUT = LocalizerSettings.paper(gamma3=1e9)


def _field_steps(fields: np.ndarray) -> tuple[np.ndarray, np.ndarray, Steps]:
    steps = _steps(1.0 + 0.5 * np.arange(len(fields)), np.full(len(fields), 14.0))
    t = _time(steps)
    return t, _mag_per_step(t, steps, fields), steps


def test_rule_12_cuts_where_the_step_mean_field_jumps_more_than_gamma2() -> None:
    base = np.array([0.3, -0.2, 0.5])
    jump = np.array([0.0, 0.3, 0.0])  # 0.3 a.u. > γ2 = 0.2
    fields = np.array([base] * 6 + [base + jump] * 6)
    t, mag, steps = _field_steps(fields)
    segments = cut_segments(t, mag, steps, NO_LENGTH_CUT)
    assert _bounds(segments) == [(0, 6, "direction (12)"), (6, 12, "end")]
    assert segments[1].t_start_s == steps.start_time_s[6]


def test_rule_12_keeps_a_jump_below_gamma2() -> None:
    base = np.array([0.3, -0.2, 0.5])
    fields = np.array([base] * 6 + [base + np.array([0.0, 0.15, 0.0])] * 6)
    t, mag, steps = _field_steps(fields)
    assert _bounds(cut_segments(t, mag, steps, NO_LENGTH_CUT)) == [(0, 12, "end")]


def test_rule_12_compares_with_every_step_of_the_segment() -> None:
    """A drift of 0.06 a.u. per step: neighbours never differ by γ2, but step j differs from the
    segment's first step by 0.24 ≥ γ2 four steps on — the cut comes there."""
    base = np.array([0.3, -0.2, 0.5])
    fields = base + np.outer(np.arange(12), [0.06, 0.0, 0.0])
    t, mag, steps = _field_steps(fields)
    segments = cut_segments(t, mag, steps, NO_LENGTH_CUT)
    assert _bounds(segments) == [(0, 4, "direction (12)"), (4, 8, "direction (12)"), (8, 12, "end")]


def test_rule_12_threshold_is_a_setting() -> None:
    base = np.array([0.3, -0.2, 0.5])
    fields = np.array([base] * 6 + [base + np.array([0.0, 0.15, 0.0])] * 6)
    t, mag, steps = _field_steps(fields)
    s = LocalizerSettings.paper(gamma3=1e9, gamma2=0.1)
    assert _bounds(cut_segments(t, mag, steps, s)) == [(0, 6, "direction (12)"), (6, 12, "end")]


def test_rule_13_cuts_when_the_peak_sum_reaches_gamma3() -> None:
    """Peaks of 10 and γ3 = 50: four steps (Σ = 40) fit, the fifth would make Σ = 50 ≥ γ3."""
    n = 14
    steps = _steps(1.0 + 0.5 * np.arange(n), np.full(n, 10.0))
    t = _time(steps)
    mag = np.tile([0.3, -0.2, 0.5], (t.size, 1))
    segments = cut_segments(t, mag, steps, LocalizerSettings.paper(gamma3=50.0))
    assert _bounds(segments) == [
        (0, 4, "length (13)"),
        (4, 8, "length (13)"),
        (8, 12, "length (13)"),
        (12, 14, "end"),
    ]
    assert [s.peak_sum for s in segments] == [40.0, 40.0, 40.0, 20.0]


@pytest.mark.parametrize("seed", range(4))
def test_rule_13_holds_for_irregular_peaks(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 60
    steps = _steps(1.0 + 0.5 * np.arange(n), rng.uniform(11.0, 20.0, n))
    t = _time(steps)
    mag = np.tile([0.3, -0.2, 0.5], (t.size, 1))
    gamma3 = 130.0
    segments = cut_segments(t, mag, steps, LocalizerSettings.paper(gamma3=gamma3))
    assert segments[0].first_step == 0 and segments[-1].stop_step == n
    for a, b in zip(segments[:-1], segments[1:], strict=True):
        assert a.stop_step == b.first_step
        assert a.peak_sum < gamma3  # eq. (13)
        assert a.peak_sum + steps.peak_norm[a.stop_step] >= gamma3  # cut no earlier than needed
    assert segments[-1].peak_sum < gamma3


def test_gamma3_defaults_to_table_2_and_follows_segment_length() -> None:
    assert LocalizerSettings().resolved_gamma3() == pytest.approx(15.0 / 0.03)
    assert LocalizerSettings.paper(gamma3=42.0).resolved_gamma3() == 42.0
    assert LocalizerSettings.paper(gamma3=42.0, segment_length_m=6.0).resolved_gamma3() == pytest.approx(
        200.0
    )


def _turning_gyro(t: np.ndarray, bz: np.ndarray, t0: float, duration: float, angle: float) -> np.ndarray:
    """A yaw rate about bz turning ``angle`` rad between t0 and t0 + duration, plus a constant rate
    about a perpendicular axis (which must not count as a turn)."""
    rate = np.where((t >= t0) & (t < t0 + duration), angle / duration, 0.0)
    perp = np.cross(bz, [1.0, 0.0, 0.0])
    perp /= np.linalg.norm(perp)
    return rate[:, None] * bz[None, :] + 0.8 * perp[None, :]


def test_gyro_turn_cuts_at_the_turn() -> None:
    """Strikes every 0.5 s; a 90° turn about b_z from 0.1 s after strike 5 over 1 s: the heading is
    36° at strike 6 and 81° at strike 7 — beyond 45° from the segment's start, so the cut is at 7."""
    bz = np.array([0.98, 0.15, -0.13])
    bz /= np.linalg.norm(bz)
    base = np.array([0.3, -0.2, 0.5])
    t, mag, steps = _field_steps(np.array([base] * 14))
    gyr = _turning_gyro(t, bz, float(steps.peak_time_s[5]) + 0.1, 1.0, np.pi / 2)
    s = LocalizerSettings.paper(gamma3=1e9, turn_detection="gyro")
    segments = cut_segments(t, mag, steps, s, gyr_body=gyr, bz=bz)
    assert _bounds(segments) == [(0, 7, "turn (gyro)"), (7, 14, "end")]


def test_gyro_mode_ignores_rule_12_and_falls_back_to_it_without_a_gyro() -> None:
    bz = np.array([1.0, 0.0, 0.0])
    base = np.array([0.3, -0.2, 0.5])
    fields = np.array([base] * 6 + [base + np.array([0.0, 0.3, 0.0])] * 6)
    t, mag, steps = _field_steps(fields)
    gyr = np.zeros((t.size, 3))
    s = LocalizerSettings.paper(gamma3=1e9, turn_detection="gyro")
    assert _bounds(cut_segments(t, mag, steps, s, gyr_body=gyr, bz=bz)) == [(0, 12, "end")]
    assert _bounds(cut_segments(t, mag, steps, s)) == [(0, 6, "direction (12)"), (6, 12, "end")]
    both = LocalizerSettings.paper(gamma3=1e9, turn_detection="both")
    assert _bounds(cut_segments(t, mag, steps, both, gyr_body=gyr, bz=bz))[0] == (0, 6, "direction (12)")


def test_a_pause_starts_a_new_segment() -> None:
    times = np.concatenate([1.0 + 0.5 * np.arange(5), 6.0 + 0.5 * np.arange(5)])
    steps = _steps(times, np.full(10, 14.0), bout=np.array([0] * 5 + [1] * 5))
    t = _time(steps)
    mag = np.tile([0.3, -0.2, 0.5], (t.size, 1))
    segments = cut_segments(t, mag, steps, NO_LENGTH_CUT)
    assert _bounds(segments) == [(0, 5, "pause"), (5, 10, "end")]
    assert segments[1].t_start_s == pytest.approx(6.0 - 0.5)
    assert segments[0].t_end_s == pytest.approx(3.0)


def test_a_pause_on_the_spot_seen_by_the_gyro_does_not_cut() -> None:
    """With a gyroscope watching for turns, standing still between two bouts is not a reason to cut;
    a turn during the pause still is."""
    times = np.concatenate([1.0 + 0.5 * np.arange(5), 6.0 + 0.5 * np.arange(5)])
    steps = _steps(times, np.full(10, 14.0), bout=np.array([0] * 5 + [1] * 5))
    t = _time(steps)
    mag = np.tile([0.3, -0.2, 0.5], (t.size, 1))
    bz = np.array([0.0, 0.0, 1.0])
    s = LocalizerSettings.paper(gamma3=1e9, turn_detection="gyro")
    still = np.zeros((t.size, 3))
    assert _bounds(cut_segments(t, mag, steps, s, gyr_body=still, bz=bz)) == [(0, 10, "end")]
    turned = _turning_gyro(t, bz, 3.5, 1.0, np.pi)  # a half turn on the spot during the pause
    assert _bounds(cut_segments(t, mag, steps, s, gyr_body=turned, bz=bz)) == [
        (0, 5, "turn (gyro)"),
        (5, 10, "end"),
    ]


def test_a_long_standstill_cuts_even_when_the_gyro_watches() -> None:
    """pause_cut_s: a standstill longer than it ends the segment although no turn is seen (walkers who
    stop often turn round on the spot); a shorter one does not."""
    times = np.concatenate([1.0 + 0.5 * np.arange(5), 6.0 + 0.5 * np.arange(5)])  # standing 3.0 -> 5.5 s
    steps = _steps(times, np.full(10, 14.0), bout=np.array([0] * 5 + [1] * 5))
    t = _time(steps)
    mag = np.tile([0.3, -0.2, 0.5], (t.size, 1))
    still, bz = np.zeros((t.size, 3)), np.array([0.0, 0.0, 1.0])
    for cut_s, want in ((2.0, [(0, 5, "pause"), (5, 10, "end")]), (3.0, [(0, 10, "end")])):
        s = LocalizerSettings.paper(gamma3=1e9, turn_detection="gyro", pause_cut_s=cut_s)
        assert _bounds(cut_segments(t, mag, steps, s, gyr_body=still, bz=bz)) == want, cut_s


def test_the_walker_stands_still_through_a_pause() -> None:
    """Distance knots across a pause: the distance holds from the last strike before it to the start
    of the first step after it, so no resampled point falls inside the pause."""
    times = np.array([1.0, 1.5, 2.0, 6.0, 6.5, 7.0])
    steps = _steps(times, np.full(6, 10.0), bout=np.array([0, 0, 0, 1, 1, 1]))
    t, d = distance_knots(_whole(steps), steps)
    np.testing.assert_allclose(t, [0.5, 1.0, 1.5, 2.0, 5.5, 6.0, 6.5, 7.0])
    np.testing.assert_allclose(d, [0.0, 10.0, 20.0, 30.0, 30.0, 40.0, 50.0, 60.0])
    times_out = resample_times(_whole(steps), steps, 0.04, 0.2)  # every 5 units of y
    assert not np.any((times_out > 2.0 + 1e-9) & (times_out < 5.5 - 1e-9))
    assert times_out.size == 13


def test_no_steps_no_segments() -> None:
    empty = np.zeros(0)
    steps = Steps(np.zeros(0, dtype=np.int64), empty, empty, empty, np.zeros(0, dtype=np.int64))
    t = np.arange(100) / RATE_HZ
    assert cut_segments(t, np.zeros((100, 3)), steps, LocalizerSettings()) == []


@pytest.mark.parametrize("profile", ["paper", "belt"])
def test_segments_of_a_simulated_round_trip_are_walked_one_way(walk_factory, profile: str) -> None:
    """Whatever cuts them, no segment holds both directions: the true positions at its strikes move
    one way (turn steps in place aside), and the segments tile the steps."""
    walk = walk_factory(0, ROUND_TRIP)
    s = LocalizerSettings.for_profile(profile)
    prep = prepare_walk(walk, 1.0, s)
    assert prep.segments[0].first_step == 0 and prep.segments[-1].stop_step == prep.steps.count
    for a, b in zip(prep.segments[:-1], prep.segments[1:], strict=True):
        assert a.stop_step == b.first_step
    truth = walk.truth
    nearest = np.argmin(np.abs(prep.steps.peak_time_s[:, None] - truth.step_times_s[None, :]), axis=1)
    turn = truth.step_is_turn[nearest]
    x = walk.truth.position_at(prep.steps.peak_time_s)
    for seg in prep.segments:
        sl = slice(seg.first_step, seg.stop_step)
        moves = np.diff(x[sl][~turn[sl]])
        moves = moves[np.abs(moves) > 0.05]
        assert np.all(moves > 0) or np.all(moves < 0), (seg.index, seg.cut_reason)
