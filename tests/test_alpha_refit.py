"""The α refit over the whole walk (localizer.alpha_refit): which fixes form a run, the track's
least-squares α, and end to end on simulated walks across a fixed range of seeds."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROUND_TRIP, sim_walk

from localizer.alpha_refit import edge_signature, legs, route_runs, track_alpha
from localizer.estimator import localize
from localizer.placement import Method
from localizer.results import SegmentResult
from localizer.search import Direction
from localizer.segments import Cut
from localizer.settings import AlphaRefit, LocalizerSettings

ALPHA = 0.05


def _result(
    index: int,
    peak_sum: float,
    start_m: float | None,
    direction: Direction | None,
    *,
    turn: bool = False,
    corridor: int | None = None,
    method: Method = Method.DIRECTION,
) -> SegmentResult:
    """A segment row with only what the refit reads; ``start_m`` None = a '?' segment."""
    located = start_m is not None
    return SegmentResult(
        index=index,
        t_start_s=float(index),
        t_end_s=float(index) + 1.0,
        steps=10,
        distance_m=ALPHA * peak_sum,
        located=located,
        start_cell=None,
        end_cell=None,
        start_m=start_m,
        end_m=None,
        direction=direction if located else None,
        alpha=ALPHA if located else None,
        alpha_hat=ALPHA,
        h=None,
        h_hat=np.zeros(3),
        g=1.0 if located else None,
        P=None,
        rejected_because=None if located else "doubtful",
        direction_change=turn,
        method=method,
        cut_reason=Cut.TURN if turn else Cut.LENGTH,
        peak_sum=peak_sum,
        match=object() if located else None,  # type: ignore[arg-type]
        corridor=corridor,
    )


def _chain(
    peaks: list[float],
    directions: list[Direction],
    *,
    alpha: float = ALPHA,
    noise_m: float = 0.0,
    seed: int = 0,
    located: list[bool] | None = None,
    turns: list[bool] | None = None,
) -> list[SegmentResult]:
    """Segments walked one after another (a reversal turns in place between two of them), their starts
    placed at the true position plus noise."""
    rng = np.random.default_rng(seed)
    x, out = 5.0, []
    for k, (p, d) in enumerate(zip(peaks, directions, strict=True)):
        loc = located[k] if located is not None else True
        start = x + rng.normal(0.0, noise_m) if loc else None
        out.append(_result(k + 1, p, start, d, turn=bool(turns and turns[k])))
        x += d.sign * alpha * p
    return out


R, L = Direction.RIGHT, Direction.LEFT


def test_runs_go_through_corners_but_not_reversals_or_question_marks() -> None:
    res = _chain(
        [200.0] * 8,
        [R, R, R, R, L, L, L, L],
        located=[True, True, True, False, True, True, True, True],
        turns=[False, True, False, False, False, False, True, False],
    )
    # straight: the corner in segment 2 ends its run; a '?' ends one; the reversal ends one
    assert route_runs(res, through_turns=False) == [[0, 1], [2], [4, 5, 6], [7]]
    # through turns: the corner is inside a run, so it stays; '?' and the reversal still end runs
    assert route_runs(res, through_turns=True) == [[0, 1, 2], [4, 5, 6, 7]]


def test_runs_end_at_a_change_of_corridor_and_skip_dead_reckoned_fixes() -> None:
    res = _chain([200.0] * 4, [R, R, R, R])
    res[2] = _result(3, 200.0, 10.0, R, corridor=1)
    res[3] = _result(4, 200.0, 20.0, R, corridor=1, method=Method.TRACK_CONTINUITY)
    assert route_runs(res, through_turns=True) == [[0, 1], [2]]


def test_track_alpha_recovers_the_slope_from_noisy_starts() -> None:
    """Out and back over 2 × 4 segments of 7.5-12.5 m, starts off by 0.3 m (sd), 50 seeds: α within 2 %
    in at least 48 (measured 2026-12-17: 49 of 50, the worst 2.7 %, median 0.8 %)."""
    ok = 0
    for seed in range(50):
        rng = np.random.default_rng(seed)
        peaks = list(rng.uniform(150.0, 250.0, 8))
        res = _chain(peaks, [R] * 4 + [L] * 4, noise_m=0.3, seed=seed)
        alpha, length = track_alpha(res, alpha_hat=0.8 * ALPHA)
        assert alpha is not None
        assert length == pytest.approx(ALPHA * (sum(peaks[:3]) + sum(peaks[4:7])), rel=0.05)
        ok += abs(alpha - ALPHA) <= 0.02 * ALPHA
    assert ok >= 48


def test_track_alpha_drops_a_wrong_fix() -> None:
    res = _chain([200.0] * 6, [R] * 6, noise_m=0.1, seed=3)
    res[3] = _result(4, 200.0, float(res[3].start_m) + 6.0, R)  # type: ignore[arg-type]
    alpha, _ = track_alpha(res, alpha_hat=ALPHA)
    assert alpha is not None and abs(alpha - ALPHA) <= 0.01 * ALPHA


def test_track_alpha_needs_a_baseline() -> None:
    """Two fixes 10 m apart are less than the 20 m the refits ask for; so is a lone fix per run."""
    assert track_alpha(_chain([200.0, 200.0], [R, R]), alpha_hat=ALPHA) == (None, 0.0)
    assert track_alpha(_chain([200.0] * 4, [R, L, R, L]), alpha_hat=ALPHA) == (None, 0.0)


def test_track_alpha_refuses_a_slope_far_from_alpha_hat() -> None:
    res = _chain([200.0] * 5, [R] * 5, alpha=2.0 * ALPHA)
    assert track_alpha(res, alpha_hat=ALPHA) == (None, 0.0)


# ------------------------------------------------------------------------- end to end, simulated

SEEDS = range(12)
"""A fixed range of seeds: every one is run, the share that meets the tolerance is asserted."""

ALPHA_REL_TOL = 0.025
"""|α̂ − α| / α after the refit; measured (2026-12-17) on the round trips below: at most 1.9 % through
turns (12 of 12 within 2 %), 3.0 % straight (11 of 12), 2.2 % over legs (12 of 12 within 2.5 %)."""


@pytest.mark.parametrize(
    ("refit", "need"),
    [
        (AlphaRefit.THROUGH_TURNS, 11),
        (AlphaRefit.THROUGH_TURNS_TRACK, 11),
        (AlphaRefit.STRAIGHT, 10),
        (AlphaRefit.LEGS, 11),
        (AlphaRefit.LEGS_WARPED, 11),
    ],
)
def test_refit_alpha_on_simulated_round_trips(world, refit: AlphaRefit, need: int) -> None:  # type: ignore[no-untyped-def]
    """Belt walkers there and back (the gait model's own α as truth), gyro turn detection, runs matched
    again: α̂ within ALPHA_REL_TOL of the walk's α in ``need`` of the 12 seeds (one below what was
    measured, for changes in step detection).  Through turns, a run's end segment that holds the
    turn-round (steps turned on the spot, a fix of the other direction beyond it) is left out of the
    run; before it was, 6 of the 12 were within ALPHA_REL_TOL (α̂ 1-4 % low: the run started at the
    corridor's end, where the search places the walker up to half a cell short)."""
    s = LocalizerSettings.belt(
        turn_detection="gyro",
        segment_length_m=10.0,
        run_alpha=True,
        baseline_alpha=False,
        track=True,
        alpha_refit=refit,
    )
    ok = []
    for seed in SEEDS:
        walk = sim_walk(seed, ROUND_TRIP)
        loc = localize(world.survey, walk, s)
        assert walk.truth is not None and walk.truth.alpha is not None
        ok.append(abs(loc.alpha_final - walk.truth.alpha) <= ALPHA_REL_TOL * walk.truth.alpha)
    assert sum(ok) >= need, ok


def test_alpha_refit_is_a_setting_with_the_three_values() -> None:
    assert LocalizerSettings.belt().refinement.alpha_refit == AlphaRefit.STRAIGHT
    assert LocalizerSettings.handheld().refinement.alpha_refit == AlphaRefit.LEGS_WARPED
    assert LocalizerSettings.handheld().refinement.warp_sigma == pytest.approx(0.05)
    assert LocalizerSettings.handheld().steps.in_place_steps
    assert not LocalizerSettings.belt().steps.in_place_steps
    s = LocalizerSettings.belt(alpha_refit="through-turns")
    assert s.refinement.alpha_refit == AlphaRefit.THROUGH_TURNS


# ------------------------------------------------------------------------- legs (alpha_refit="legs")


def _with_cuts(results: list[SegmentResult], pauses: set[int]) -> tuple[list[SegmentResult], object]:
    """The rows and a stand-in PreparedWalk whose segments end in a pause after the indices ``pauses``."""
    from types import SimpleNamespace

    segs = [SimpleNamespace(cut_reason=Cut.PAUSE if k in pauses else Cut.LENGTH) for k in range(len(results))]
    return results, SimpleNamespace(segments=segs, heading_rad=None)


def test_legs_end_where_the_direction_flips_and_drop_the_segments_between() -> None:
    res = _chain([200.0] * 6, [R, R, R, L, L, L], located=[True, True, False, False, True, True])
    rows, prep = _with_cuts(res, set())
    # the '?' segments 2 and 3 lie between a right fix and a left one: the turn-round is in one of them
    assert legs(rows, prep) == [([0, 1], R), ([4, 5], L)]  # type: ignore[arg-type]


def test_legs_end_at_a_pause_and_keep_their_unlocated_segments() -> None:
    res = _chain([200.0] * 6, [R, R, R, L, L, L], located=[True, False, False, False, True, False])
    rows, prep = _with_cuts(res, {2})
    # a stand after segment 2: the turn-round is there, so the '?' segments on either side belong to legs
    assert legs(rows, prep) == [([0, 1, 2], R), ([3, 4, 5], L)]  # type: ignore[arg-type]
    # a stretch without any fix is no leg
    rows, prep = _with_cuts(_chain([200.0] * 3, [R] * 3, located=[False] * 3), set())
    assert legs(rows, prep) == []  # type: ignore[arg-type]


def test_edge_signature_reaches_the_corridor_ends() -> None:
    from localizer.search import prepare_signature

    cells = np.arange(30.0)[:, None] * np.array([1.0, 0.5, -0.2])
    sig = prepare_signature(cells, 1.0, 4, 0.0)
    wide = edge_signature(sig)
    assert sig.position_m(0) == pytest.approx(0.5)  # the first cell's centre
    assert wide.position_m(0) == pytest.approx(0.0)  # the corridor's own end
    assert wide.position_m(wide.z_nav.shape[0] - 1) == pytest.approx(30.0)
    np.testing.assert_allclose(wide.z_nav[wide.lead :: 4][:30], cells)
