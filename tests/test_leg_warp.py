"""A leg's length with α free along it (localizer.leg_warp): a walker whose steps lengthen half way along a
leg, on a synthetic corridor, across a fixed range of seeds."""

from __future__ import annotations

import numpy as np
import pytest

from localizer.alpha_refit import edge_signature, fine_alphas
from localizer.leg_warp import _piece, _random_walk_step, warped_leg_length
from localizer.placement import run_search
from localizer.prepare import PreparedWalk
from localizer.search import Direction, prepare_signature
from localizer.segments import Cut, whole_walk
from localizer.settings import LocalizerSettings
from localizer.steps import Steps

G = 1.0
N_CELLS = 40
ALPHA = 0.045
PEAK = 11.0
"""Every step's y_a,max, m/s²: the step's length is ALPHA · PEAK · its ratio."""
STEP_S = 0.55
RATE_HZ = 100.0
SEEDS = range(8)

WARPED_TOL_M = 0.5
"""|warped length − true length|: two fine samples (0.25 m each) of the path's end and start; measured
(2026-12-24) at most 0.26 m over SEEDS on the legs below."""
DISTURBED_TOL_M = 1.5
"""|warped length − true length| with a disturbed stretch of field (measured at most 1.25 m)."""
ONE_ALPHA_MISS_M = 0.8
"""The one-α match misses the true length of the leg whose first steps are short by more than this on
every seed (measured 0.92–2.46 m), so that test fails if the warp gave only the one-α answer."""


def _field(seed: int) -> np.ndarray:
    """A smooth random field at the cell centres, (N_CELLS, 3), a.u. about a mean of norm ~1."""
    rng = np.random.default_rng(seed)
    raw = rng.normal(0.0, 0.3, (N_CELLS + 8, 3))
    kernel = np.array([0.25, 0.5, 0.25])
    smooth = np.stack([np.convolve(raw[:, j], kernel, mode="same") for j in range(3)], axis=1)[4:-4]
    return smooth + np.array([0.3, 0.2, -0.8])


def _walk(
    cells: np.ndarray, ratios: np.ndarray, start_m: float, direction: int, seed: int
) -> tuple[PreparedWalk, float]:
    """A walk of len(ratios) steps from ``start_m`` whose step k is ALPHA · PEAK · ratios[k] long, its
    magnetometer the signature where the walker is (interpolated, plus noise): the prepared walk and the
    true length."""
    rng = np.random.default_rng(100 + seed)
    n_steps = ratios.size
    peak_t = (np.arange(n_steps) + 1) * STEP_S
    start_t = peak_t - STEP_S
    t = np.arange(0.0, peak_t[-1] + 1e-9, 1.0 / RATE_HZ)
    walked = np.concatenate([[0.0], np.cumsum(ALPHA * PEAK * ratios)])
    knots_t = np.concatenate([[0.0], peak_t])
    pos = start_m + direction * np.interp(t, knots_t, walked)
    centres = (np.arange(N_CELLS) + 0.5) * G
    mag = np.stack([np.interp(pos, centres, cells[:, j]) for j in range(3)], axis=1)
    mag += rng.normal(0.0, 0.01, mag.shape)
    steps = Steps(
        peak_index=np.searchsorted(t, peak_t),
        peak_time_s=peak_t,
        peak_norm=np.full(n_steps, PEAK),
        start_time_s=start_t,
        bout=np.zeros(n_steps, dtype=np.int64),
    )
    seg = whole_walk(steps)
    acc = np.tile([0.0, 0.0, 9.81], (t.size, 1))
    prep = PreparedWalk(t, mag, acc, steps, [seg], None, True)
    return prep, float(walked[-1])


def _one_alpha(prep: PreparedWalk, cells: np.ndarray, s: LocalizerSettings, direction: Direction):  # type: ignore[no-untyped-def]
    sig = edge_signature(prepare_signature(cells, G, 4, 0.0))
    leg = prep.segments[0]
    m = run_search(sig, prep, leg, fine_alphas(s, ALPHA), np.array([0.0, 0.0, 1.0]), s, (direction,), None)
    assert m is not None
    return sig, leg, m


SETTINGS = LocalizerSettings.handheld()


@pytest.mark.parametrize("direction", [Direction.RIGHT, Direction.LEFT])
def test_the_warp_finds_the_length_of_a_leg_whose_first_steps_are_short(direction: Direction) -> None:
    """A 33 m leg from the corridor's end (a walk after its turn-round there), its first 30 % of steps
    25 % short and the rest 5 % long (the IPIN walks' slow steps after a turn-round): the one-α match of
    the leg misses its length by more than ONE_ALPHA_MISS_M, the warped path finds it within
    WARPED_TOL_M, on every seed."""
    n = 70
    ratios = np.where(np.arange(n) < int(0.3 * n), 0.75, 1.05)
    sign = direction.sign
    start = 0.0 if sign > 0 else N_CELLS * G
    warped_err, one_err = [], []
    for seed in SEEDS:
        cells = _field(seed)
        prep, true_m = _walk(cells, ratios, start, sign, seed)
        sig, leg, m = _one_alpha(prep, cells, SETTINGS, direction)
        got = warped_leg_length(sig, prep, leg, m, ALPHA, SETTINGS)
        assert got is not None
        warped_err.append(abs(got - true_m))
        one_err.append(abs(m.alpha * leg.peak_sum - true_m))
    assert max(warped_err) <= WARPED_TOL_M, warped_err
    assert min(one_err) > ONE_ALPHA_MISS_M, one_err


def test_the_warp_keeps_a_steady_walk_steady() -> None:
    """Steps of one length: the warped length is the true one within WARPED_TOL_M on every seed."""
    ratios = np.full(50, 1.0)
    errs = []
    for seed in SEEDS:
        cells = _field(seed)
        prep, true_m = _walk(cells, ratios, 5.0, 1, seed)
        sig, leg, m = _one_alpha(prep, cells, SETTINGS, Direction.RIGHT)
        got = warped_leg_length(sig, prep, leg, m, ALPHA, SETTINGS)
        assert got is not None
        errs.append(abs(got - true_m))
    assert max(errs) <= WARPED_TOL_M, errs


def test_a_stretch_the_map_does_not_know_costs_the_warp_less_than_one_alpha() -> None:
    """3 m of the walk's field 0.74 a.u. off the map (something moved since the survey; the field itself
    varies by ~0.3): the warped length stays within DISTURBED_TOL_M on every seed and misses less than
    the one-α match on average (measured 2026-12-24: warped 0.0–1.25 m, mean 0.53; one-α mean 1.04)."""
    ratios = np.full(50, 1.0)
    warped_err, one_err = [], []
    for seed in SEEDS:
        cells = _field(seed)
        prep, true_m = _walk(cells, ratios, 5.0, 1, seed)
        t = prep.time_s
        stretch = (t > 0.6 * t[-1]) & (t < 0.6 * t[-1] + 3.0 / (ALPHA * PEAK / STEP_S))
        prep.mag[stretch] += np.array([0.5, -0.4, 0.3])
        sig, leg, m = _one_alpha(prep, cells, SETTINGS, Direction.RIGHT)
        got = warped_leg_length(sig, prep, leg, m, ALPHA, SETTINGS)
        assert got is not None
        warped_err.append(abs(got - true_m))
        one_err.append(abs(m.alpha * leg.peak_sum - true_m))
    assert max(warped_err) <= DISTURBED_TOL_M, warped_err
    assert np.mean(warped_err) < np.mean(one_err), (warped_err, one_err)


def test_no_path_when_the_leg_cannot_fit() -> None:
    """A signature shorter than any warp of the leg: None (the caller keeps the one-α answer)."""
    cells = _field(0)
    prep, _ = _walk(cells, np.full(70, 1.0), 2.0, 1, 0)  # 35 m
    sig_long, leg, m = _one_alpha(prep, cells, SETTINGS, Direction.RIGHT)
    short = edge_signature(prepare_signature(cells[:15], G, 4, 0.0))
    assert warped_leg_length(short, prep, leg, m, ALPHA, SETTINGS) is None
    assert warped_leg_length(sig_long, prep, leg, m, ALPHA, SETTINGS) is not None


def test_legs_end_where_the_gyroscope_turned_round() -> None:
    """A turn-round seen by the gyroscope at a turn cut between two segments ends a leg with no pause
    cut: the '?' segment after it belongs to the next leg (alpha_refit.turned_round_after); at a cut for
    another reason it does not (that segment may have been walked partly each way)."""
    from types import SimpleNamespace

    from localizer.alpha_refit import legs, turned_round_after

    t = np.arange(0.0, 40.0, 0.1)
    heading = np.where(t < 20.0, 0.0, np.pi)  # straight, then back the other way
    bounds = [(0.0, 9.9), (10.0, 19.9), (20.0, 29.9), (30.0, 39.9)]
    segs = [SimpleNamespace(t_start_s=a, t_end_s=b, cut_reason=Cut.TURN) for a, b in bounds]
    prep = SimpleNamespace(time_s=t, heading_rad=heading, segments=segs)
    assert turned_round_after(prep) == {1}  # type: ignore[arg-type]
    R, L = Direction.RIGHT, Direction.LEFT
    rows = [
        SimpleNamespace(located=True, match=object(), start_m=1.0, direction=R, method=None),
        SimpleNamespace(located=True, match=object(), start_m=11.0, direction=R, method=None),
        SimpleNamespace(located=False, match=None, start_m=None, direction=None, method=None),
        SimpleNamespace(located=True, match=object(), start_m=9.0, direction=L, method=None),
    ]
    assert legs(rows, prep) == [([0, 1], R), ([2, 3], L)]  # type: ignore[arg-type]
    segs[1].cut_reason = Cut.LENGTH  # not cut at the turn: segment 2 may hold the turn-round itself
    assert turned_round_after(prep) == set()  # type: ignore[arg-type]
    assert legs(rows, prep) == [([0, 1], R), ([3], L)]  # type: ignore[arg-type]
    segs[1].cut_reason = Cut.TURN
    prep.heading_rad = None  # without a gyroscope the '?' segment belongs to neither leg
    assert legs(rows, prep) == [([0, 1], R), ([3], L)]  # type: ignore[arg-type]


def test_no_leg_is_longer_than_the_corridor_on_simulated_round_trips() -> None:
    """Eight lengths of the bench's 89.7 m corridor by its simulated walker, hand-held profile: every leg
    of :func:`alpha_refit.legs` spans at most the corridor (plus 3 m of the walker's own steps at the true
    α) — a segment walked partly each way (the turn-round inside it, cut for length) belongs to no leg —
    and α̂ ends within 2.5 % of the walker's α.  Measured (2026-12-24): longest leg 81.7 m, α̂ 0.3 % low;
    when a length cut could end a leg (before 0a44858), a leg of 102.0 m."""
    import logging

    import localizer.alpha_refit as ar
    from localizer.estimator import localize
    from sessions import synthetic

    logging.getLogger("localizer.estimator").setLevel(logging.ERROR)
    length_m = 60 * 1.495
    field = synthetic.make_corridor(length_m, seed=3)
    survey = synthetic.simulate_survey(field, n_cells=60, cell_length_m=1.495, samples=200, seed=3)
    person = synthetic.paper_persons(3)[0]
    route = [(1, 60) if i % 2 == 0 else (60, 1) for i in range(8)]
    walk = synthetic.simulate_walk(field, person, route=route, cell_length_m=1.495, seed=4)
    assert walk.truth is not None and walk.truth.alpha is not None
    seen: dict[str, object] = {}
    original = ar.legs

    def spy(results, prep):  # type: ignore[no-untyped-def]
        found = original(results, prep)
        seen["spans"] = [sum(results[i].peak_sum for i in leg) * walk.truth.alpha for leg, _ in found]
        return found

    ar.legs = spy  # type: ignore[assignment]
    try:
        loc = localize(survey, walk, LocalizerSettings.handheld(track=True))
    finally:
        ar.legs = original  # type: ignore[assignment]
    spans = seen["spans"]
    assert isinstance(spans, list) and spans
    assert max(spans) <= length_m + 3.0, spans
    assert abs(loc.alpha_final - walk.truth.alpha) <= 0.025 * walk.truth.alpha


# ------------------------------------------------------------- the compiled kernels against numpy


def _reference_step(cost: np.ndarray, origin: np.ndarray, move: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The random walk's step in plain numpy (as before it was compiled)."""
    reach = np.full_like(cost, np.inf)
    reach_origin = np.full_like(origin, -1)
    rows = np.flatnonzero(np.isfinite(cost).any(axis=1))
    via = cost[rows][:, :, None] + move[None, :, :]
    prev = np.argmin(via, axis=1)
    reach[rows] = np.take_along_axis(via, prev[:, None, :], 1)[:, 0, :]
    reach_origin[rows] = np.take_along_axis(origin[rows], prev, 1)
    return reach, reach_origin


def _reference_piece(reach, reach_origin, ys, shifts, pred, sign, weight, delta2):  # type: ignore[no-untyped-def]
    """One piece in plain numpy, ratio by ratio (as before it was compiled)."""
    n_pos, n_r = reach.shape
    new = np.full((n_pos, n_r), np.inf)
    new_origin = np.full((n_pos, n_r), -1)
    for j in range(n_r):
        y, n, shift = ys[j], ys[j].shape[0], shifts[j]
        i = np.flatnonzero(np.isfinite(reach[:, j]))
        far = i + sign * max(n - 1, shift)
        i = i[(far >= 0) & (far < n_pos)]
        if i.size == 0:
            continue
        q = np.sum((y[None, :, :] - pred[i[:, None] + sign * np.arange(n)[None, :]]) ** 2, axis=2)
        r, d = np.sqrt(q), np.sqrt(delta2)
        c = reach[i, j] + weight * np.sum(np.where(r <= d, q, 2.0 * d * r - delta2), axis=1)
        end = i + sign * shift
        ok = np.isfinite(c)
        new[end[ok], j] = c[ok]
        new_origin[end[ok], j] = reach_origin[i[ok], j]
    return new, new_origin


@pytest.mark.parametrize("sign", [1, -1])
def test_the_compiled_kernels_agree_with_numpy(sign: int) -> None:
    """Random costs with unreachable rows, a predicted field with a missing stretch (NaN): the compiled
    step and piece give numpy's costs (to rounding) and the same path origins."""
    rng = np.random.default_rng(7)
    n_pos, n_r = 90, 9
    cost = rng.uniform(0.0, 5.0, (n_pos, n_r))
    cost[rng.uniform(size=n_pos) < 0.3] = np.inf
    cost[5, :4] = np.inf  # a row reachable at some ratios only
    origin = rng.integers(0, n_pos, (n_pos, n_r)).astype(np.int64)
    ratios = np.linspace(0.8, 1.2, n_r)
    move = (ratios[:, None] - ratios[None, :]) ** 2 / 0.05**2
    got, got_origin = _random_walk_step(cost, origin, move)
    want, want_origin = _reference_step(cost, origin, move)
    np.testing.assert_allclose(got, want, rtol=1e-12)
    np.testing.assert_array_equal(got_origin, want_origin)

    pred = rng.normal(size=(n_pos, 3))
    pred[40:44] = np.nan  # missing cells
    count = rng.integers(3, 12, n_r).astype(np.int64)
    shifts = np.maximum(count - 1 + rng.integers(-1, 2, n_r), 0).astype(np.int64)
    ys = [rng.normal(size=(int(c), 3)) for c in count]
    first = np.concatenate([[0], np.cumsum(count)[:-1]]).astype(np.int64)
    new, new_origin = _piece(got, got_origin, np.concatenate(ys), first, count, shifts, pred, sign, 0.25, 1.5)
    ref, ref_origin = _reference_piece(got, got_origin, ys, shifts, pred, sign, 0.25, 1.5)
    assert np.isfinite(ref).sum() > 100  # the case is not empty
    np.testing.assert_allclose(new, ref, rtol=1e-12)
    np.testing.assert_array_equal(new_origin, ref_origin)
