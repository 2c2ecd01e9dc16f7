"""Step detection (eq. (10)) and the gravity reference b_z (eqs. (4)–(5)).

Oracle: the simulator's truth (heel-strike times, y_a,max) for normal, brisk, slow and gait-impaired
walkers over a fixed range of seeds.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
from conftest import ONE_WAY, ROUND_TRIP, G

from localizer.settings import LocalizerSettings
from localizer.steps import Steps, detect_steps, gravity_direction, standstill_bz
from sessions.model import Walk
from sessions.sim.person import GAITS
from sessions.synthetic import make_corridor, parse_route, random_person, simulate_walk

ACC_NOISE = 0.15  # m/s² per axis, the simulator's default (conftest)


def _match(found: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """|time to the nearest detected step| for every true strike, s."""
    if found.size == 0:
        return np.full(truth.shape, np.inf)
    return np.min(np.abs(found[:, None] - truth[None, :]), axis=0)


SEEDS = range(10)
"""The fixed seed range of the walker experiments (no hand-picked seeds)."""


@functools.cache
def _walker(gait: str, seed: int, acc_noise: float) -> Walk:
    field = make_corridor(30 * G, seed=500 + seed)
    return simulate_walk(
        field,
        random_person(seed, gait, gait=gait),
        route=parse_route("1-10,11-20,20-1"),
        cell_length_m=G,
        seed=seed,
        acc_noise=acc_noise,
        stand_s=4.0,
        end_stand_s=4.0,
    )


# Measured with the default settings on seeds 0..9 (magloc experiment steps prints the same figures on
# its own walks): on the belt (with its motion rule, since 2026-12-24: 40/40 walks, 39/40 without it, an
# impaired walker's step while standing) |count error| at most 4.0 % and a median timing error of at most
# 0.01 s.  At the hand-held noise (0.25 m/s², the profile with the motion rule, the cadence rule inside
# gaps and, since 2026-12-24 session 11, the soft steps at the bouts' ends) normal and brisk walkers
# 10/10, slow and impaired 9/10 each (5/10 each without the soft steps; count errors -1.6 to -5.7 % and
# -2.1 to -8.6 %, no step while standing).  The one miss of each is seed 1: the slow walker turns round
# on the spot without a stand (eight steps around it missed, the four turned with a motion ratio of
# 1.8-2.4), and the impaired walker's last nine steps before the end stand fail the periodicity rule
# (0.24-0.30 against 0.35; their windows lie (all but 0.1 s) in the walking, not cut short).  These
# walks' legs are only 10 cells, so a leg's soft steps around the stop, the turn on the spot and a slow
# walker's last steps weigh about twice as much as in tests/test_steps_gaits.py.  Asserted: the issue's
# targets (5 %, 0.15 s, no standing steps) in at least 9 of 10 seeds per gait and mount.
@pytest.mark.parametrize("gait", GAITS)
@pytest.mark.parametrize(("profile", "acc_noise", "need"), [("belt", 0.15, 9), ("handheld", 0.25, 9)])
def test_steps_of_every_walker_over_a_seed_range(
    gait: str, profile: str, acc_noise: float, need: int
) -> None:
    s = LocalizerSettings.for_profile(profile)
    ok = 0
    for seed in SEEDS:
        w = _walker(gait, seed, acc_noise)
        found = detect_steps(w.time_s, w.acc_body, s).every_peak_time_s  # the soft ones at bout ends too
        assert w.truth is not None and w.truth.step_times_s is not None
        truth = w.truth.step_times_s
        count_ok = abs(found.size - truth.size) <= 0.05 * truth.size
        timing_ok = float(np.median(_match(found, truth))) <= 0.15
        standing = _match(truth, found) > 1.0 if found.size else np.zeros(0, dtype=bool)
        ok += int(count_ok and timing_ok and not standing.any())
    assert ok >= need, (gait, profile, ok)


def test_a_waved_phone_makes_no_steps() -> None:
    """A phone turned about at 1.5 Hz (a compass calibration): ‖acc‖ peaks like steps, but gravity's
    direction in the sensor frame goes round, so steadiness rejects them."""
    rng = np.random.default_rng(3)
    t = np.arange(0, 20, 0.02)
    angle = 2.0 * np.pi * 0.4 * t + 1.2 * np.sin(2 * np.pi * 1.5 * t)
    g = 9.81 * np.stack([np.cos(angle), np.sin(angle), 0.3 * np.ones_like(t)], axis=1) / np.hypot(1, 0.3)
    shake = 6.0 * np.maximum(np.sin(2 * np.pi * 1.5 * t), 0)[:, None] ** 4 * np.array([0.0, 0.0, 1.0])
    acc = g + shake + rng.normal(0.0, 0.05, (t.size, 3))
    assert detect_steps(t, acc, LocalizerSettings.handheld()).count == 0


def _cruising(truth) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Walking strikes that are neither a leg's first nor its last (those start from or end at rest)."""
    walking = ~truth.step_is_turn
    out = walking.copy()
    for i in np.unique(truth.step_leg):
        idx = np.flatnonzero(walking & (truth.step_leg == i))
        out[[idx[0], idx[-1]]] = False
    return out


@pytest.mark.parametrize("seed", range(6))
def test_steps_match_the_simulated_truth_without_noise(walk_factory, seed: int) -> None:
    """acc_noise = 0: every cruising heel strike found at its sample with y_a,max exact; the count (turns
    and the soft first and last steps of each leg included) within 5 %."""
    walk = walk_factory(seed, ROUND_TRIP, acc_noise=0.0)
    steps = detect_steps(walk.time_s, walk.acc_body, LocalizerSettings())
    truth = walk.truth
    assert abs(steps.count - truth.step_times_s.size) <= 0.05 * truth.step_times_s.size
    cruise = _cruising(truth)
    hit = np.isin(np.round(truth.step_times_s[cruise], 9), np.round(steps.peak_time_s, 9))
    assert hit.all()
    where = np.searchsorted(steps.peak_time_s, truth.step_times_s[cruise] - 1e-9)
    np.testing.assert_allclose(steps.peak_norm[where], truth.step_peak_acc[cruise], rtol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_steps_match_the_simulated_truth_with_noise(walk_factory, seed: int) -> None:
    """σ = 0.15 m/s² per axis: each cruising strike found within 2 samples (shock σ ≥ 13 ms at 10 ms
    sampling); its peak norm off by the noise of a few samples, within 5σ; the count within 5 %."""
    walk = walk_factory(seed, ONE_WAY)
    steps = detect_steps(walk.time_s, walk.acc_body, LocalizerSettings())
    truth = walk.truth
    dt = 1.0 / walk.sample_rate_hz
    assert abs(steps.count - truth.step_times_s.size) <= 0.05 * truth.step_times_s.size
    t_true = truth.step_times_s[_cruising(truth)]
    j = np.argmin(np.abs(steps.peak_time_s[:, None] - t_true[None, :]), axis=0)
    assert np.max(np.abs(steps.peak_time_s[j] - t_true)) <= 2 * dt + 1e-9
    err = steps.peak_norm[j] - truth.step_peak_acc[_cruising(truth)]
    assert np.max(np.abs(err)) < 5 * ACC_NOISE
    assert abs(np.mean(err)) < ACC_NOISE  # no gross bias
    assert steps.bout.tolist() == [0] * steps.count


def test_every_cruising_strike_of_a_round_trip_is_found(walk_factory) -> None:
    walk = walk_factory(0, ROUND_TRIP)
    steps = detect_steps(walk.time_s, walk.acc_body, LocalizerSettings())
    truth = walk.truth
    walking = truth.step_times_s[_cruising(truth)]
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
    assert k not in set(got.peak_index)
    assert clean.count - 3 <= got.count <= clean.count - 1  # the rules look ±2 s around: neighbours may go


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


# ------------------------------------------------------------------ steps that carry the walker nowhere


def _turn_round(h_before: list[float], h_after: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """Two walking bouts (headings in degrees at each step) around a pause."""
    bout = np.array([0] * len(h_before) + [1] * len(h_after))
    return bout, np.radians(np.array(h_before + h_after, dtype=float))


def test_in_place_steps_flag_the_steps_turned_round_at_a_pause() -> None:
    from localizer.steps import in_place_steps

    # ten steps east, two while already turning, a stand, then back west with one step still turning
    east = [0, 2, -1, 1, 0, 3, -2, 0, 1, -1, 26, 65]
    bout, heading = _turn_round(east, [150, 178, 181, 179, 180, 182, 178, 180])
    still = in_place_steps(bout, heading)
    assert still.tolist() == [False] * 10 + [True, True] + [True] + [False] * 7


def test_in_place_steps_leave_a_stop_without_turning_and_flag_lone_shuffles() -> None:
    from localizer.steps import in_place_steps

    # a stop that the walker leaves the same way: the 26° step is a curve of the route, not a turn-round
    bout, heading = _turn_round([0, 2, -1, 1, 0, 3, -2, 0, 1, 26], [20, 10, 5, 0, 1, 2])
    assert not in_place_steps(bout, heading).any()
    # two lone steps while standing (bouts of one and two) between two walking bouts
    bout = np.array([0] * 6 + [1] + [2, 2] + [3] * 6)
    still = in_place_steps(bout, np.zeros(bout.size))
    assert still.tolist() == [False] * 6 + [True] * 3 + [False] * 6
    # a walk of two steps alone keeps them: there is no walking to tell shuffling from
    assert not in_place_steps(np.array([0, 0]), np.zeros(2)).any()


# ------------------------------------------------------------------ soft steps at the bouts' ends


def test_bout_ends_add_one_soft_step_at_each_end_of_a_walking_bout() -> None:
    from localizer.steps import _bout_ends

    time_s = np.arange(0.0, 40.0, 0.01)
    smooth = np.zeros(time_s.size)
    at = lambda t: int(round(t * 100))  # noqa: E731
    # a bout of steps every 1.0 s from 10 to 15 s, a pause, a bout of two steps at 25 and 26 s
    steps = np.array([at(t) for t in (10, 11, 12, 13, 14, 15, 25, 26)])
    # weak peaks: one period before and after the first bout (the later one higher), one more a period
    # further on, one 0.4 s after its last step, and around the short bout
    weak_t = [8.0, 9.05, 15.4, 15.9, 16.05, 17.0, 24.0, 27.0]
    weak = np.array([at(t) for t in weak_t])
    smooth[weak] = [1, 1, 5, 1, 2, 1, 1, 1]
    found = time_s[_bout_ends(time_s, steps, weak, smooth, 2.0, 0.3)]
    # before 10 s: 9.05 (8.0 is two periods back); after 15 s the highest within 0.7-1.3 s: 16.05, not
    # 15.4 (too early), not 17.0 (a second step into the stand); nothing around the bout of two
    assert found.tolist() == pytest.approx([9.05, 16.05])
    assert _bout_ends(time_s, steps[:2], weak, smooth, 2.0, 0.3).size == 0


def test_soft_steps_are_counted_but_carry_the_walker_nowhere() -> None:
    from localizer.prepare import prepare_walk

    w = _walker("slow", 2, 0.25)
    s = LocalizerSettings.handheld()
    off = s.replace(step_bout_end_motion=None)
    steps = detect_steps(w.time_s, w.acc_body, s)
    plain = detect_steps(w.time_s, w.acc_body, off)
    assert w.truth is not None and w.truth.step_times_s is not None
    assert steps.soft_peak_time_s is not None and plain.soft_peak_time_s is None
    # the walker's first and last steps around the stands are found, each at a true heel strike
    assert steps.total_count - steps.count >= 2
    assert np.all(_match(w.truth.step_times_s, steps.soft_peak_time_s) <= 0.15)
    assert steps.total_count == steps.every_peak_time_s.size > plain.total_count == plain.count
    soft = steps.total_count - steps.count
    assert steps.describe() == f"{steps.count} steps (+{soft} soft at bouts' ends, no length)"
    assert plain.describe() == f"{plain.count} steps"
    # and the dead reckoning has exactly the steps without the rule
    np.testing.assert_array_equal(steps.peak_time_s, plain.peak_time_s)
    prep = prepare_walk(w, 1.0, s)
    np.testing.assert_array_equal(prep.steps.peak_time_s, plain.peak_time_s)
