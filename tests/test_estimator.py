"""The estimator (Section 5): direction determination (16)–(20), fusion (22), ``localize`` end to end
on simulated walks, and bad inputs."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
from conftest import ONE_WAY, ROUND_TRIP, G, person_for
from scipy.spatial.transform import Rotation

from localizer.errors import LocalizerError
from localizer.estimator import localize
from localizer.evaluation import evaluate
from localizer.placement import Method
from localizer.placement import direction_test as _direction_test
from localizer.search import rotation_about
from localizer.settings import LocalizerSettings
from sessions.errors import MaglocError
from sessions.model import Walk

E_Z = np.array([0.0, 0.0, 1.0])


# ---------------------------------------------------------------------------------- C(b_z, π), (17)


def test_rotation_about_bz_by_pi_is_a_half_turn() -> None:
    rng = np.random.default_rng(0)
    for bz in rng.normal(size=(10, 3)):
        b = bz / np.linalg.norm(bz)
        R = rotation_about(bz, math.pi)
        np.testing.assert_allclose(R, 2.0 * np.outer(b, b) - np.eye(3), atol=1e-12)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(R @ b, b, atol=1e-12)
        v = np.cross(b, rng.normal(size=3))
        np.testing.assert_allclose(R @ v, -v, atol=1e-12)
        np.testing.assert_allclose(R, Rotation.from_rotvec(math.pi * b).as_matrix(), atol=1e-12)


def test_rotation_about_any_angle_matches_scipy() -> None:
    rng = np.random.default_rng(1)
    for axis, angle in zip(rng.normal(size=(10, 3)), rng.uniform(-4, 4, 10), strict=True):
        want = Rotation.from_rotvec(angle * axis / np.linalg.norm(axis)).as_matrix()
        np.testing.assert_allclose(rotation_about(axis, float(angle)), want, atol=1e-12)


# ----------------------------------------------------------------------------- direction (19)–(20)


def _reference(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A belt-like C_right (b_z = C e_z), h and a mean signature with a large horizontal part."""
    rng = np.random.default_rng(seed)
    C = Rotation.from_rotvec(rng.normal(0.0, 1.0, 3)).as_matrix()
    return C, rng.normal(0.0, 0.3, 3), C @ E_Z, np.array([0.35, 0.2, -0.5])


@pytest.mark.parametrize("seed", range(4))
def test_direction_right_left_and_undetermined(seed: int) -> None:
    C, h, bz, z_mean = _reference(seed)
    gamma5 = 0.25
    turn = rotation_about(bz, math.pi)
    rng = np.random.default_rng(10 + seed)
    small = rng.normal(0.0, 0.02, 3)
    assert _direction_test(C @ z_mean + h + small, z_mean, C, h, bz, gamma5) == "right"  # (19)
    assert _direction_test(turn @ C @ z_mean + h + small, z_mean, C, h, bz, gamma5) == "left"  # (20)
    # far from both: neither (19) nor (20) holds
    off = 2.0 * gamma5 * np.cross(bz, C @ z_mean) / np.linalg.norm(np.cross(bz, C @ z_mean))
    assert _direction_test(C @ z_mean + h + off + 0.4 * bz, z_mean, C, h, bz, gamma5) is None


def test_direction_needs_the_match_within_gamma5() -> None:
    """The mean lies nearer the 'right' prediction than the 'left' one but more than γ5 from it."""
    C, h, bz, z_mean = _reference(5)
    right = C @ z_mean + h
    left = rotation_about(bz, math.pi) @ C @ z_mean + h
    towards_right = right + 0.3 * (right - left) / np.linalg.norm(right - left)  # 0.3 from right
    assert _direction_test(towards_right, z_mean, C, h, bz, 0.25) is None
    assert _direction_test(towards_right, z_mean, C, h, bz, 0.35) == "right"


def test_direction_uses_the_sign_of_h_as_in_eq_1() -> None:
    """y = C z + h: the residual is y − C z − h (the paper prints + ĥ, a sign slip)."""
    C, h, bz, z_mean = _reference(6)
    h = np.array([0.5, -0.4, 0.3])
    assert _direction_test(C @ z_mean + h, z_mean, C, h, bz, 0.1) == "right"


# ------------------------------------------------------------------------------------- fusion (22)


@pytest.mark.parametrize("profile", ["paper", "belt"])
@pytest.mark.parametrize("seed", [0, 1])
def test_fusion_follows_eq_22(world, walk_factory, profile: str, seed: int) -> None:
    """From the per-segment α*, h*, g of the result: the first located segment initialises α̂, ĥ,
    P = g; each later one fuses by (22); unlocated segments leave the state alone."""
    walk = walk_factory(seed, ROUND_TRIP)
    loc = localize(world.survey, walk, LocalizerSettings.for_profile(profile))
    located = [r for r in loc.segments if r.located]
    assert len(located) >= 3
    alpha = P = math.nan
    h = np.full(3, np.nan)
    initialised = False
    for r in loc.segments:
        if r.located:
            assert r.alpha is not None and r.h is not None and r.g is not None
            if not initialised:
                alpha, h, P, initialised = r.alpha, r.h.copy(), r.g, True
            else:
                g = r.g
                alpha = (g * alpha + P * r.alpha) / (P + g)
                h = (g * h + P * r.h) / (P + g)
                P = P * g / (P + g)
        if not initialised:
            assert r.P is None and math.isnan(r.alpha_hat)
            continue
        assert r.alpha_hat == pytest.approx(alpha, rel=1e-12)
        np.testing.assert_allclose(r.h_hat, h, rtol=1e-12, atol=1e-15)
        assert r.P == pytest.approx(P, rel=1e-12)
    assert P < min(r.g for r in located if r.g is not None)  # fusing shrinks P
    assert loc.state.alpha_hat == pytest.approx(alpha)


# ------------------------------------------------------------------------------------- end to end


def _check_cells_and_directions(walk: Walk, loc) -> dict[str, Any]:
    ev = evaluate(walk, loc)
    for s in ev.segments:
        if s.located:
            assert s.start_cell is not None and s.true_start_cell is not None
            assert abs(s.start_cell - s.true_start_cell) <= 1, s
            assert s.direction == s.true_direction, s
    return ev.summary()


# Tolerances from what the method achieves on the gait-model walkers (seeds 0-9, 30 cells; measured
# 2026-12-17 with `python3` over these tests' own walks): belt, worst |α̂ − α| / α 3.6 % one way and 4.2 %
# on the round trip, worst ‖ĥ − h‖ 0.051 a.u. one way and 0.039 a.u. round trip, every located start
# within one cell and in the right direction, distance errors −4.4 … +0.4 %.  A margin of about 1.5×.
# The paper profile (cell-centre starts, α on the 0.002 grid): 8 of 10 walks within 6 % and 0.10 a.u.;
# one walk (seed 4) misplaces two segments.
BELT_SEEDS = range(8)
BELT_ALPHA_REL = {ONE_WAY: 0.06, ROUND_TRIP: 0.065}
BELT_H_ERR = {ONE_WAY: 0.08, ROUND_TRIP: 0.06}
BELT_DISTANCE_PCT = 6.5
PAPER_SEEDS = range(10)
PAPER_ALPHA_REL = 0.06
PAPER_H_ERR = 0.10


@pytest.mark.parametrize("route", [ONE_WAY, ROUND_TRIP])
@pytest.mark.parametrize("seed", BELT_SEEDS)
def test_belt_profile_end_to_end(world, walk_factory, route: str, seed: int) -> None:
    walk = walk_factory(seed, route)
    loc = localize(world.survey, walk, LocalizerSettings.belt())
    summary = _check_cells_and_directions(walk, loc)
    legs = route.count(",") + 1
    assert summary["located"] >= 2 * legs
    assert loc.segments[0].located  # starts from rest at the corridor's end
    truth = walk.truth
    assert abs(loc.alpha_final - truth.alpha) <= BELT_ALPHA_REL[route] * truth.alpha
    assert np.linalg.norm(loc.h_final - truth.hard_iron_body) <= BELT_H_ERR[route]
    assert abs(summary["distance_error_pct"]) < BELT_DISTANCE_PCT


def test_paper_profile_end_to_end_one_way(world, walk_factory) -> None:
    """Over ten walkers: at least 7 within the α and h tolerances, at least 90 % of located starts within
    one cell and in the right direction (the paper's own figures are looser: 3.1 % distance error)."""
    good = located = right = 0
    for seed in PAPER_SEEDS:
        walk = walk_factory(seed, ONE_WAY)
        loc = localize(world.survey, walk, LocalizerSettings.paper())
        truth = walk.truth
        good += bool(
            abs(loc.alpha_final - truth.alpha) <= PAPER_ALPHA_REL * truth.alpha
            and np.linalg.norm(loc.h_final - truth.hard_iron_body) <= PAPER_H_ERR
        )
        for s in evaluate(walk, loc).segments:
            if s.located and s.start_cell is not None and s.true_start_cell is not None:
                located += 1
                right += abs(s.start_cell - s.true_start_cell) <= 1 and s.direction == s.true_direction
    assert good >= 7, good
    assert located >= 2 * len(PAPER_SEEDS) and right >= 0.9 * located, (right, located)


def test_belt_round_trip_directions(world, walk_factory) -> None:
    """1→30 then 30→1: located segments say right before the turn and left after it."""
    walk = walk_factory(1, ROUND_TRIP)
    loc = localize(world.survey, walk, LocalizerSettings.belt())
    t_turn = walk.truth.time_s[np.argmax(walk.truth.position_m)]
    dirs = [(r.t_end_s < t_turn, r.direction) for r in loc.segments if r.located]
    assert ("right" in {d for before, d in dirs if before}) and (
        "left" in {d for before, d in dirs if not before}
    )
    assert all((d == "right") == before for before, d in dirs)


def test_a_segment_whose_truth_stands_still_has_no_true_direction(world, walk_factory) -> None:
    """Where the true position does not move during a segment (a stand, a turn on the spot) the truth
    has no direction to score the segment's against (it was scored 'left'); the others keep theirs."""
    walk = walk_factory(1, ROUND_TRIP)
    loc = localize(world.survey, walk, LocalizerSettings.belt())
    truth = walk.truth
    first = loc.segments[1]
    frozen = truth.position_m.copy()
    during = (truth.time_s >= first.t_start_s - 1.0) & (truth.time_s <= first.t_end_s + 1.0)
    frozen[during] = np.interp(first.t_start_s - 1.0, truth.time_s, truth.position_m)
    still = dataclasses.replace(walk, truth=dataclasses.replace(truth, position_m=frozen))
    before, after = evaluate(walk, loc).segments, evaluate(still, loc).segments
    assert before[1].true_direction == "right" and after[1].true_direction is None
    assert [s.true_direction for i, s in enumerate(after) if i != 1] == [
        s.true_direction for i, s in enumerate(before) if i != 1
    ]
    assert evaluate(still, loc).summary()["direction_correct"] == evaluate(walk, loc).summary()[
        "direction_correct"
    ] - int(loc.segments[1].located)


def test_a_direction_the_field_does_not_tell_leaves_the_segment_unlocated(world, walk_factory) -> None:
    """direction_margin: a fix is kept only if walking the other way fits clearly worse (f̄ above margin ×
    f̄₁).  An absurd margin doubts every fix and each says why; a plain one keeps the clear fixes."""
    walk = walk_factory(1, ROUND_TRIP)
    plain = localize(world.survey, walk, LocalizerSettings.belt())
    kept = localize(world.survey, walk, LocalizerSettings.belt(direction_margin=1.05))
    doubted = localize(world.survey, walk, LocalizerSettings.belt(direction_margin=1e9))
    located = [r.index for r in plain.segments if r.located]
    assert located and [r.index for r in kept.segments if r.located] == located
    for r in doubted.segments:
        if r.index in located:
            assert not r.located and r.rejected_because is not None
            assert r.rejected_because.startswith("direction doubtful: walking ")


# ----------------------------------------------------------------------------------------- bad input


def test_standing_walk_is_refused(world, standing_walk) -> None:
    with pytest.raises(LocalizerError, match="no walking steps detected") as info:
        localize(world.survey, standing_walk)
    assert isinstance(info.value, MaglocError)
    assert "step threshold 10.0" in str(info.value)


def test_walk_shorter_than_one_cell(world, walk_factory) -> None:
    """Standing, then two steps (~1.3 m): every segment is '?' for being too short."""
    walk = walk_factory(0, ONE_WAY)
    k = int(round(walk.truth.step_times_s[1] * walk.sample_rate_hz)) + 30
    short = Walk(
        time_s=walk.time_s[:k],
        acc_body=walk.acc_body[:k],
        mag_body=walk.mag_body[:k],
        gyr_body=walk.gyr_body[:k],
    )
    assert walk.truth.position_at(short.time_s[-1]) < G
    for profile in ("paper", "belt"):
        loc = localize(world.survey, short, LocalizerSettings.for_profile(profile))
        assert loc.segments
        for r in loc.segments:
            assert not r.located and r.start_cell is None
            assert r.rejected_because is not None and r.rejected_because.startswith("too short")


@pytest.mark.parametrize("profile", ["paper", "belt"])
def test_nan_samples_still_localize(world, walk_factory, profile: str) -> None:
    walk = walk_factory(2, ROUND_TRIP)
    rng = np.random.default_rng(3)
    acc, mag, gyr = walk.acc_body.copy(), walk.mag_body.copy(), walk.gyr_body.copy()
    rows = rng.choice(walk.n_samples, walk.n_samples // 100, replace=False)
    acc[rows] = np.nan
    mag[rng.choice(walk.n_samples, walk.n_samples // 100, replace=False)] = np.nan
    mag[3000:3004, 1] = np.nan
    gyr[rows[:20]] = np.nan
    holed = dataclasses.replace(walk, acc_body=acc, mag_body=mag, gyr_body=gyr)
    loc = localize(world.survey, holed, LocalizerSettings.for_profile(profile))
    clean = localize(world.survey, walk, LocalizerSettings.for_profile(profile))
    assert sum(r.located for r in loc.segments) >= sum(r.located for r in clean.segments) - 1
    if profile == "belt":
        _check_cells_and_directions(holed, loc)
    assert np.all(np.isfinite([r.distance_m for r in loc.segments]))


@pytest.mark.parametrize("profile", ["paper", "belt"])
@pytest.mark.parametrize("missing", [[10], [14, 15], [1]])
def test_segments_are_never_placed_over_missing_cells(world, walk_factory, profile: str, missing) -> None:
    """missing_cells='exclude' (the paper profile's): no window over a missing cell is matched."""
    holed = world.survey.without_cells(missing)
    assert holed.missing_cells == missing
    settings = LocalizerSettings.for_profile(profile, missing_cells="exclude")
    loc = localize(holed, walk_factory(0, ROUND_TRIP), settings)
    for r in loc.segments:
        if not r.located:
            continue
        assert r.start_m is not None and r.end_m is not None
        lo, hi = min(r.start_m, r.end_m), max(r.start_m, r.end_m)
        for c in missing:
            # the signature is NaN from the centre of cell c − 1 to the centre of cell c + 1 (exclusive)
            assert hi <= (c - 1.5) * G + 1e-9 or lo >= (c + 0.5) * G - 1e-9, (r.index, lo, hi, c)


@pytest.mark.parametrize(("missing", "min_surveyed"), [([10], 0.9), ([10, 11], 0.75), ([15, 16], 0.75)])
def test_masked_missing_cells_are_matched_on_their_surveyed_points(
    world, walk_factory, missing, min_surveyed: float
) -> None:
    """missing_cells='mask' (belt, handheld): a segment over a missing cell is matched on its surveyed
    points; on round trips every located segment is then within one cell with the right direction, and
    more of them are than when those windows are excluded.  (Segments here are ~14 points: two missing
    cells need mask_min_surveyed below the default 0.9.)"""
    holed = world.survey.without_cells(missing)
    counts = {}
    for mode in ("exclude", "mask"):
        right = over = 0
        for seed in range(3):
            walk = walk_factory(seed, ROUND_TRIP)
            settings = LocalizerSettings.belt(missing_cells=mode, mask_min_surveyed=min_surveyed)
            loc = localize(holed, walk, settings)
            ev = evaluate(walk, loc)
            for r, t in zip(loc.segments, ev.segments, strict=True):
                if not r.located:
                    continue
                assert t.start_cell is not None and t.true_start_cell is not None
                ok = abs(t.start_cell - t.true_start_cell) <= 1 and t.direction == t.true_direction
                # excluding them, a segment over a missing cell may land where the field happens to fit
                assert ok or mode == "exclude", (mode, seed, r.index, t.start_cell, t.true_start_cell)
                right += ok
                if r.match is not None and not np.all(np.isfinite(r.match.z_nav)):
                    over += 1  # matched with points on a missing cell left out
                    assert mode == "mask"
        counts[mode] = (right, over)
    assert counts["mask"][1] > 0
    assert counts["mask"][0] > counts["exclude"][0], counts


def test_with_tracking_only_continuity_places_a_segment_over_missing_cells(world, walk_factory) -> None:
    """With windows over missing cells excluded, no magnetic fix lies over one; with tracking, a segment
    the walker walked over cells 10–11 that the survey lacks is placed there by continuity (its end at the
    next, confirmed fix).  Over ten walkers: every segment placed over the gap is placed so, at least four
    walkers have one, and at least 80 % of them start within 2 m of the truth (measured: 6 walkers, 5
    within 2 m, the sixth 2.8 m off).  (Not every case ends this well: with cells 15–17 missing the chain
    it hangs on is itself wrong, docs/algorithm.md.)"""
    missing = [10, 11]
    holed = world.survey.without_cells(missing)
    settings = LocalizerSettings.belt(track=True, join_doubtful_g=1.1, missing_cells="exclude")
    errors = []
    for seed in range(10):
        walk = walk_factory(seed, ROUND_TRIP)
        loc = localize(holed, walk, settings)
        ev = evaluate(walk, loc)
        for r, t in zip(loc.segments, ev.segments, strict=True):
            if not r.located:
                continue
            assert r.start_m is not None and r.end_m is not None
            lo, hi = min(r.start_m, r.end_m), max(r.start_m, r.end_m)
            if any(not (hi <= (c - 1.5) * G + 1e-9 or lo >= (c + 0.5) * G - 1e-9) for c in missing):
                assert r.method == Method.TRACK_CONTINUITY and r.match is None, (seed, r.index, r.method)
                assert t.start_error_m is not None
                errors.append(abs(t.start_error_m))
    assert len(errors) >= 4, "the walks cross the missing cells: some segments should be placed over them"
    assert np.mean(np.array(errors) <= 2.0) >= 0.8, errors


def test_survey_with_no_cells_is_refused(world, walk_factory) -> None:
    survey = world.survey
    empty = dataclasses.replace(
        survey, signature_nav=np.full_like(survey.signature_nav, np.nan), count=np.zeros_like(survey.count)
    )
    with pytest.raises(LocalizerError, match="no surveyed cell"):
        localize(empty, walk_factory(0, ONE_WAY))


def test_default_segments_long_for_the_corridor_are_warned_about(world, walk_factory, caplog) -> None:
    import logging

    survey = world.survey
    short = dataclasses.replace(
        survey, signature_nav=survey.signature_nav[:20], std_nav=survey.std_nav[:20], count=survey.count[:20]
    )
    walk = walk_factory(0, ONE_WAY)
    with caplog.at_level(logging.WARNING, logger="localizer.estimator"):
        localize(short, walk)
    assert any("few windows to tell apart" in r.getMessage() for r in caplog.records)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="localizer.estimator"):
        localize(short, walk, LocalizerSettings.belt(segment_length_m=7.0))  # chosen: no advice
        localize(survey, walk)  # the full corridor: Table 2's segments fit it
    assert not any("few windows" in r.getMessage() for r in caplog.records)


def test_a_segment_longer_than_the_survey_says_so(world, walk_factory) -> None:
    survey = world.survey
    short = dataclasses.replace(
        survey, signature_nav=survey.signature_nav[:4], std_nav=survey.std_nav[:4], count=survey.count[:4]
    )
    loc = localize(short, walk_factory(0, ONE_WAY))
    reasons = [r.rejected_because or "" for r in loc.segments]
    assert reasons and all("longer than the surveyed corridor" in r for r in reasons if "too short" not in r)
    assert any("longer than the surveyed corridor" in r for r in reasons)


def test_mismatched_units_are_refused(world, walk_factory) -> None:
    walk = walk_factory(0, ONE_WAY)
    in_ut = dataclasses.replace(walk, mag_body=walk.mag_body * 49.0, mag_unit="uT")
    with pytest.raises(LocalizerError, match=r"mismatched units: the survey is in a\.u\. and the walk in uT"):
        localize(world.survey, in_ut)


def _in_microtesla(world, walk: Walk, factor: float = 49.0):
    s = world.survey
    survey = dataclasses.replace(
        s, signature_nav=s.signature_nav * factor, std_nav=s.std_nav * factor, unit="uT"
    )
    return survey, dataclasses.replace(walk, mag_body=walk.mag_body * factor, mag_unit="uT")


def _cells(loc) -> list[tuple[int | None, str | None]]:
    return [(r.start_cell, r.direction) for r in loc.segments]


def test_microtesla_data_give_the_same_cells_belt(world, walk_factory) -> None:
    walk = walk_factory(0, ROUND_TRIP)
    survey_ut, walk_ut = _in_microtesla(world, walk)
    s = LocalizerSettings.belt()
    loc_au = localize(world.survey, walk, s)
    loc_ut = localize(survey_ut, walk_ut, s)
    assert _cells(loc_ut) == _cells(loc_au)
    assert loc_ut.unit == "uT"
    # h is reported in the walk's unit
    np.testing.assert_allclose(loc_ut.h_final * loc_ut.scale / 49.0, loc_au.h_final, atol=0.01)


def test_microtesla_data_give_the_same_cells_paper(world, walk_factory) -> None:
    walk = walk_factory(0, ONE_WAY)
    survey_ut, walk_ut = _in_microtesla(world, walk)
    s = LocalizerSettings.paper()
    assert _cells(localize(survey_ut, walk_ut, s)) == _cells(localize(world.survey, walk, s))


def test_person_parameters_are_in_the_profiles_range() -> None:
    """The paper's persons (the simulator's truth) lie inside α_min … α_max of Table 2."""
    s = LocalizerSettings.paper()
    for seed in range(9):
        assert s.matching.alpha_min <= person_for(seed).alpha <= s.matching.alpha_max


# ------------------------------------------------------------------------------ joined segments


@pytest.mark.parametrize("seed", [0, 3])
def test_a_short_left_over_is_matched_joined_to_its_neighbour(world, walk_factory, seed: int) -> None:
    """The left-over at the end of a straight run (shorter than half of γ3) is matched together with
    the segment before it, and placed where that joined fix puts its part."""
    walk = walk_factory(seed, ONE_WAY)
    base = LocalizerSettings.belt(segment_length_m=8.0, min_points=3)
    joined = localize(world.survey, walk, base.replace(join_doubtful_g=1.5))
    gamma3 = base.resolved_gamma3()
    last = joined.segments[-1]
    assert last.peak_sum < 0.5 * gamma3, "the route should end in a short left-over"
    assert last.located and last.joined_to == last.index - 1
    assert last.method_text.endswith(f"joined to segment {last.index - 1}")
    ev = evaluate(walk, joined)
    t = ev.segments[-1]
    assert t.start_error_m is not None and abs(t.start_error_m) <= G
    assert t.direction == t.true_direction
    alone = localize(world.survey, walk, base)
    assert alone.segments[-1].joined_to is None and "joined" not in alone.segments[-1].method_text


def test_joining_every_segment_keeps_the_fixes_right(world, walk_factory) -> None:
    """join_doubtful_g = 1 (g's least value): every segment with a straight neighbour is also matched
    joined to it; the more confident fix is kept, and every located start stays within a cell."""
    walk = walk_factory(1, ROUND_TRIP)
    loc = localize(world.survey, walk, LocalizerSettings.belt(join_doubtful_g=1.0))
    assert any(r.joined_to is not None for r in loc.segments)
    ev = evaluate(walk, loc)
    located = [s for s in ev.segments if s.located and s.start_error_m is not None]
    assert len(located) >= 4
    assert all(abs(s.start_error_m) <= G for s in located), [s.start_error_m for s in located]
    assert all(s.direction == s.true_direction for s in located)


# --------------------------------------------------------------------------------------- tracking


def _twin_survey(survey, k: int = 16):
    """The survey with a copy of its first k cells appended: a walk's first segment fits the copy
    (which, unlike cell 1, has a neighbour before it) better than the truth."""
    return dataclasses.replace(
        survey,
        signature_nav=np.vstack([survey.signature_nav, survey.signature_nav[:k]]),
        std_nav=np.vstack([survey.std_nav, survey.std_nav[:k]]),
        count=np.concatenate([survey.count, survey.count[:k]]),
    )


@pytest.mark.parametrize("seed", [0, 2, 5])
def test_tracking_recovers_from_a_wrong_first_fix(world, walk_factory, seed: int) -> None:
    """Independently the first segment lands on the copy; tracking then sees the second segment's own
    fix contradict the prediction (track lost), takes it, and the backward pass re-places the first
    segment so that it ends where the second starts."""
    twin = _twin_survey(world.survey)
    walk = walk_factory(seed, ONE_WAY)
    alone = evaluate(walk, localize(twin, walk, LocalizerSettings.belt()))
    assert alone.segments[0].start_cell != alone.segments[0].true_start_cell, "precondition: a wrong fix"
    loc = localize(twin, walk, LocalizerSettings.belt(track=True))
    ev = evaluate(walk, loc)
    assert loc.segments[0].method == Method.TRACK_BACKWARD
    for t in ev.segments[:2]:
        assert t.located and t.start_error_m is not None and abs(t.start_error_m) <= G
        assert t.direction == t.true_direction


def test_tracking_without_a_contradiction_keeps_the_independent_fixes(world, walk_factory) -> None:
    walk = walk_factory(1, ROUND_TRIP)
    alone = localize(world.survey, walk, LocalizerSettings.belt())
    tracked = localize(world.survey, walk, LocalizerSettings.belt(track=True))
    assert not any(r.track_lost for r in tracked.segments)
    for a, t in zip(alone.segments, tracked.segments, strict=True):
        if a.located and t.located:
            assert a.start_m is not None and t.start_m is not None
            assert abs(a.start_m - t.start_m) <= G


def test_a_one_point_left_over_is_placed_by_the_join(world, walk_factory) -> None:
    """A left-over of a single resampled point has nothing to fit on its own; the joined fix's point at
    its place stands for it.  Over ten walkers and two segment lengths, the walks that end in a one-point
    left-over (measured: 7): at least 80 % placed by a join, at least 80 % of those within 3 m, every
    direction right."""
    cases = placed = near = 0
    for seed in range(10):
        walk = walk_factory(seed, ONE_WAY)
        for length_m in (6.0, 11.0):
            settings = LocalizerSettings.belt(segment_length_m=length_m, join_doubtful_g=1.5)
            loc = localize(world.survey, walk, settings)
            last = loc.segments[-1]
            if last.n_points != 1:
                continue
            cases += 1
            if last.located:
                assert last.joined_to is not None
                t = evaluate(walk, loc).segments[-1]
                assert t.start_error_m is not None and t.direction == t.true_direction
                placed += 1
                near += abs(t.start_error_m) <= 3.0
    assert cases >= 5, "the routes should end in one-point left-overs (else this test shows nothing)"
    assert placed >= 0.8 * cases and near >= 0.8 * placed, (cases, placed, near)


def test_tracking_places_segments_over_a_wrongly_surveyed_stretch_by_continuity(world, walk_factory) -> None:
    """The survey's first 10 cells are wrong (random), so the walk's first two segments cannot be matched
    there: alone they are rejected or land elsewhere.  Tracking's backward pass, finding the field will
    not meet the confirmed fixes after them (or that they walk the other way with no turn between), places
    them by the walk's continuity (dead reckoning back from the next fix), with no magnetic fit.  Over ten
    walkers (measured: 6 placed so within 3 m, dead reckoning over two 8 m segments; 4 not, their later
    fixes being wrong too) at least half are."""
    rng = np.random.default_rng(0)
    z = world.survey.signature_nav.copy()
    z[:10] = rng.normal(0.0, 0.4, (10, 3))
    bad = dataclasses.replace(world.survey, signature_nav=z)
    settings = LocalizerSettings.belt(segment_length_m=8.0)
    recovered = 0
    for seed in range(10):
        walk = walk_factory(seed, ONE_WAY)
        alone = evaluate(walk, localize(bad, walk, settings))
        assert not any(t.start_cell == t.true_start_cell for t in alone.segments[:2]), "precondition"
        loc = localize(bad, walk, settings.replace(track=True))
        ev = evaluate(walk, loc)
        pairs = list(zip(loc.segments[:2], ev.segments[:2], strict=True))
        if all(r.method == Method.TRACK_CONTINUITY for r, _ in pairs):
            for r, _ in pairs:
                assert r.match is None and r.g is None
            recovered += all(
                t.start_error_m is not None
                and abs(t.start_error_m) <= 3.0
                and t.direction == t.true_direction
                for _, t in pairs
            )
    assert recovered >= 5, recovered


def test_segments_too_short_for_min_points_at_alpha_min_are_warned_of(world, walk_factory, caplog) -> None:
    walk = walk_factory(0, ONE_WAY)
    with caplog.at_level("WARNING", logger="localizer.estimator"):
        localize(world.survey, walk, LocalizerSettings.belt(segment_length_m=7.0))
    assert any("fewer than min_points" in r.message for r in caplog.records)
    caplog.clear()
    with caplog.at_level("WARNING", logger="localizer.estimator"):
        localize(world.survey, walk, LocalizerSettings.belt())
    assert not any("fewer than min_points" in r.message for r in caplog.records)


# ------------------------------------------------------------- short segments after the first fix


def _short_segment_walks() -> list[tuple[Any, Walk]]:
    """Hand-held round trips on the steps experiment's simulated corridors (40 cells), 6 m segments."""
    from localizer.experiments.common import CELL_LENGTH_M
    from sessions import synthetic

    out = []
    for seed in range(4):
        fld = synthetic.make_corridor(40 * CELL_LENGTH_M, seed=1000 + seed)
        survey = synthetic.simulate_survey(fld, n_cells=40, cell_length_m=CELL_LENGTH_M, seed=seed)
        person = synthetic.random_person(seed, f"p{seed}", gait="normal")
        walk = synthetic.simulate_walk(
            fld,
            person,
            route=synthetic.parse_route("1-40,40-1,1-40"),
            cell_length_m=CELL_LENGTH_M,
            seed=seed,
            acc_noise=0.25,
            stand_s=5.0,
            end_stand_s=5.0,
        )
        out.append((survey, walk))
    return out


def test_after_the_first_fix_no_segment_is_matched_on_fewer_than_min_points() -> None:
    """A segment long enough at α̂ is searched over the whole α grid; at a low α it resamples to fewer
    points, and 4-5 points fit somewhere by chance (on the IPIN route 24 such a match put a walk's first
    segment after the far landmark the wrong way).  Every α row it is matched on keeps min_points points.
    Measured before the rule (these four walks and six more): 22 of 92 such matches had 4-5 points."""
    s = LocalizerSettings.handheld(segment_length_m=6.0)
    checked = 0
    for survey, walk in _short_segment_walks():
        loc = localize(survey, walk, s)
        for r in loc.segments:
            if r.match is None or r.joined_to is not None:
                continue  # a joined piece's share of its join's match is not matched on its own
            if r.method in (Method.DIRECTION, Method.FALLBACK):
                checked += 1
                assert r.match.n_points >= s.matching.min_points, (r.index, r.match.n_points, r.method)
    assert checked >= 20
