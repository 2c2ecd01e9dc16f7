"""Localizing on a floor (localizer/floor_localize.py): the batched search over every corridor never runs a
window across a corridor's end, the tracking prior goes through junctions, the per-corridor direction
test, and the two real KAIST walks on the whole KAIST 7th floor."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from localizer.experiments.kaist import KAIST, kaist_floor, kaist_maps, kaist_walks
from localizer.floor_evaluation import evaluate_floor
from localizer.floor_localize import floor_links, localize_floor, off_the_graph, route_of
from localizer.placement import Method, floor_directions
from localizer.results import SegmentResult
from localizer.search import (
    Direction,
    Match,
    Signature,
    floor_signature,
    prepare_signature,
    rotation_about,
    search,
)
from localizer.segments import Cut
from localizer.settings import LocalizerSettings, MatchSettings
from sessions.floor import Corridor, Floor, Junction

DATA = Path(__file__).resolve().parent / "data" / KAIST  # tests/data/README.md


def _floor(z_by: list[np.ndarray], junctions: tuple[Junction, ...] = ()) -> Floor:
    corridors = [
        Corridor(
            f"c{i}", np.array([[0.0, 10.0 * i], [len(z), 10.0 * i]]), z, np.zeros_like(z), np.ones(len(z))
        )
        for i, z in enumerate(z_by)
    ]
    return Floor("test", 1.0, tuple(corridors), junctions)


def _smooth_field(rng: np.random.Generator, n: int) -> np.ndarray:
    raw = rng.normal(0.0, 0.15, (n + 8, 3))
    kernel = np.ones(4) / 4
    z = np.stack([np.convolve(raw[:, k], kernel, mode="valid")[:n] for k in range(3)], axis=1)
    return z + np.array([0.3, 0.1, -0.5])


def _seg(
    i: int, c: int | None, d: Direction | None, a: float, b: float, dist: float | None = None
) -> SegmentResult:
    """A segment result for the route and graph tests: located on corridor c from a to b metres (walked
    ``dist``, default |b − a|, or 10 m when not located), or '?' when c is None."""
    located = c is not None
    return SegmentResult(
        index=i,
        t_start_s=0.0,
        t_end_s=1.0,
        steps=10,
        distance_m=(abs(b - a) if located else 10.0) if dist is None else dist,
        located=located,
        start_cell=None,
        end_cell=None,
        start_m=a if located else None,
        end_m=b if located else None,
        direction=d,
        alpha=None,
        alpha_hat=0.04,
        h=None,
        h_hat=np.zeros(3),
        g=None,
        P=None,
        rejected_because=None,
        direction_change=False,
        method=Method.NONE,
        cut_reason=Cut.LENGTH,
        peak_sum=0.0,
        corridor=c,
        corridor_name=None if c is None else f"c{c}",
    )


def test_no_window_runs_across_a_corridors_end() -> None:
    """A stretch of field that exists only across the seam of two corridors laid back to back is never
    matched there: the same walk is matched on the corridor where it lies whole."""
    rng = np.random.default_rng(3)
    a, b = _smooth_field(rng, 40), _smooth_field(rng, 40)
    walked = np.vstack([a[-6:], b[:6]])  # 12 points across a's end and b's start
    c = _smooth_field(rng, 40)
    c[10:22] = walked + rng.normal(0.0, 0.02, walked.shape)  # ... also lying whole (and noisier) on c
    sig = floor_signature([a, b, c], 1.0, 1, 0.5, ((), (), ()))
    settings = MatchSettings(cell_length_m=1.0)
    m = search(sig, [walked], np.array([1.0]), np.array([0.0, 0.0, 1.0]), settings, (Direction.RIGHT,))
    assert m is not None
    assert int(sig.part[m.first_index]) == 2
    assert m.start_m - sig.graph.offset_m[2] == pytest.approx(10.5)
    # on one corridor made of the same cells (a then b) the seam is an ordinary stretch, and wins
    from localizer.search import prepare_signature

    one = prepare_signature(np.vstack([a, b, c]), 1.0)
    m1 = search(one, [walked], np.array([1.0]), np.array([0.0, 0.0, 1.0]), settings, (Direction.RIGHT,))
    assert m1 is not None and m1.first_index == 34


@pytest.mark.parametrize("subcell, edge_cells", [(1, 0.0), (4, 0.0), (4, 0.5)])
@pytest.mark.parametrize("first_short", [False, True])
def test_every_corridors_cell_centres_lie_at_their_own_metres(subcell, edge_cells, first_short) -> None:
    """Each corridor's cell centre m lies at (m − ½)·G along it on the floor line, a corridor of one cell
    too (it had no fine samples of its own and shifted, or when first set the whole line's spacing)."""
    rng = np.random.default_rng(5)
    sizes = [1, 7, 1, 5] if first_short else [7, 1, 5, 1]
    z = [_smooth_field(rng, n) for n in sizes]
    sig = floor_signature(z, 1.0, subcell, edge_cells, tuple(() for _ in z))
    assert sig.subcell == subcell
    along = sig.position_m(np.arange(len(sig.part))) - sig.graph.offset_m[sig.part]
    for c, cells in enumerate(z):
        on_c = sig.part == c
        for m, value in enumerate(cells):
            at = np.flatnonzero(on_c & np.isclose(along, m + 0.5))
            assert at.size == 1, (c, m)
            assert np.allclose(sig.z_nav[at[0]], value)
        assert along[on_c].min() == pytest.approx(0.5 - edge_cells if subcell > 1 else 0.5)


def test_tracking_distance_goes_through_a_junction() -> None:
    rng = np.random.default_rng(4)
    z = [_smooth_field(rng, 30), _smooth_field(rng, 20), _smooth_field(rng, 25)]
    # corridor 0 meets corridor 1 at 0's 12 m and 1's 0 m; corridor 2 is apart
    fl = _floor(z, (Junction((12.0, 0.0), ((0, 12.0), (1, 0.0))),))
    sig = floor_signature([x for x in z], 1.0, 1, 0.5, floor_links(fl))
    d = sig.graph.distance_m(sig, 0, 10.0)
    x = sig.position_m(np.arange(len(sig.part))) - sig.graph.offset_m[sig.part]
    on0, on1, on2 = sig.part == 0, sig.part == 1, sig.part == 2
    np.testing.assert_allclose(d[on0], np.abs(x[on0] - 10.0))
    np.testing.assert_allclose(d[on1], 2.0 + np.abs(x[on1]))
    assert np.all(np.isinf(d[on2]))


def test_tracking_distance_goes_through_several_junctions_the_shortest_way() -> None:
    """A walk unlocated for two corridors reaches a third (the prior had been limited to one junction,
    ∞ beyond: a tracked simulated walk down a cross corridor and along the next row lost every fix after
    it); where two ways lead to a corridor the shorter one counts."""
    rng = np.random.default_rng(9)
    z = [_smooth_field(rng, 40), _smooth_field(rng, 20), _smooth_field(rng, 40), _smooth_field(rng, 20)]
    # rows 0 and 2 (40 m), joined by cross corridors 1 (at 10 m) and 3 (at 30 m), each 20 m long
    junctions = (
        Junction((10.0, 0.0), ((0, 10.0), (1, 0.0))),
        Junction((10.0, 20.0), ((2, 10.0), (1, 20.0))),
        Junction((30.0, 0.0), ((0, 30.0), (3, 0.0))),
        Junction((30.0, 20.0), ((2, 30.0), (3, 20.0))),
    )
    fl = _floor(z, junctions)
    sig = floor_signature([x for x in z], 1.0, 1, 0.5, floor_links(fl))
    d = sig.graph.distance_m(sig, 0, 14.0)
    x = sig.position_m(np.arange(len(sig.part))) - sig.graph.offset_m[sig.part]
    on = [sig.part == c for c in range(4)]
    np.testing.assert_allclose(d[on[0]], np.abs(x[on[0]] - 14.0))
    np.testing.assert_allclose(d[on[1]], 4.0 + np.abs(x[on[1]]))  # back 4 m to cross corridor 1
    np.testing.assert_allclose(d[on[3]], 16.0 + np.abs(x[on[3]]))  # on 16 m to cross corridor 3
    # row 2: up cross corridor 1 (4 + 20) or 3 (16 + 20), then along row 2, whichever is shorter
    expect = np.minimum(24.0 + np.abs(x[on[2]] - 10.0), 36.0 + np.abs(x[on[2]] - 30.0))
    np.testing.assert_allclose(d[on[2]], expect)
    assert np.isfinite(d).all()


def test_floor_direction_test_picks_each_corridors_own_direction() -> None:
    """Ĉ for walking right holds on every corridor; a corridor whose mean field the segment's mean fits
    walking left is allowed left only, a corridor it fits neither way is left out."""
    bz = np.array([0.0, 0.0, 1.0])
    C = rotation_about(np.array([0.0, 0.0, 1.0]), 0.7)  # keeps the vertical: C e_z = b_z
    h = np.array([0.05, -0.02, 0.01])
    z_means = np.array([[0.3, 0.0, -0.5], [0.0, 0.3, -0.5], [-0.3, 0.0, -0.5]])
    y_mean = rotation_about(bz, np.pi) @ C @ z_means[0] + h  # walking left along corridor 0
    allowed = floor_directions(y_mean, z_means, C, h, bz, gamma5=0.1)
    assert allowed is not None
    assert allowed.tolist() == [[False, True], [False, False], [True, False]]  # 2 right = 0 left
    assert floor_directions(y_mean + 1.0, z_means, C, h, bz, gamma5=0.1) is None


def test_route_joins_segments_on_one_corridor_and_direction() -> None:

    rng = np.random.default_rng(5)
    fl = _floor([_smooth_field(rng, 30), _smooth_field(rng, 30)])
    legs = route_of(
        [
            _seg(1, 0, Direction.RIGHT, 1.0, 11.0),
            _seg(2, None, None, 0, 0),
            _seg(3, 0, Direction.RIGHT, 21.0, 29.0),
            _seg(4, 1, Direction.LEFT, 28.0, 18.0),
        ],
        fl,
    )
    assert [(leg.name, leg.direction, leg.from_m, leg.to_m, leg.segments) for leg in legs] == [
        ("c0", Direction.RIGHT, 1.0, 29.0, (0, 2)),
        ("c1", Direction.LEFT, 28.0, 18.0, (3,)),
    ]


@pytest.fixture(scope="module")
def kaist():
    return kaist_floor(DATA), kaist_maps(DATA)["grid 0.5 m"][0], [w for _, w in kaist_walks(DATA)]


def test_kaist_floor_north_is_the_walks_corridor(kaist) -> None:
    floor, grid, _ = kaist
    assert len(floor.corridors) == 6 and len(floor.junctions) == 8
    north = floor.survey("north")
    np.testing.assert_allclose(north.signature_nav, grid.signature_nav, atol=1e-9)


@pytest.mark.parametrize("track", [False, True])
def test_kaist_walks_on_the_whole_floor_as_on_their_corridor(kaist, track) -> None:
    """The issue's target: the two real walks on the KAIST floor survey (all six corridors) are placed as
    on the single corridor — every located segment on the walks' corridor, ≥ 95 % within 2 m with
    tracking, every direction right."""
    floor, grid, walks = kaist
    from localizer.estimator import localize

    settings = LocalizerSettings.handheld(segment_length_m=10.0, track=track)
    segs = []
    for w in walks:
        on_floor = localize_floor(floor, w, settings)
        alone = localize(grid, w, settings)
        # the same placements, up to the tracking prior's scale (it reads the noise level off the best
        # fit anywhere, now on six corridors): within half a metre
        assert [s.located for s in on_floor.segments] == [s.located for s in alone.segments]
        for a, b in zip(on_floor.segments, alone.segments, strict=True):
            assert a.start_m is None or abs(a.start_m - b.start_m) <= 0.5
        ev = evaluate_floor(w, on_floor, walk_corridor="north")
        segs += ev.segments
    located = [s for s in segs if s.located]
    assert located and all(s.corridor == "north" for s in located)
    assert all(s.direction == s.true_direction for s in located)
    within = [s for s in segs if s.start_error_m is not None and abs(s.start_error_m) <= 2.0]
    assert len(within) >= (0.95 if track else 0.85) * len(segs)


def test_route_turns_at_junctions_and_infers_a_corridor_with_no_fix() -> None:
    """A turn between two corridors is put at the junction joining them; a corridor walked without a
    located segment is inferred where it alone joins the legs around it at the distance walked — and not
    where the distance does not fit."""

    rng = np.random.default_rng(6)
    # c0 along x (0..30), c1 along y from c0's 30 m (0..20), c2 along x back from c1's 20 m end (0..30)
    corridors = [
        Corridor(
            "c0", np.array([[0.0, 0.0], [30.0, 0.0]]), _smooth_field(rng, 30), np.zeros((30, 3)), np.ones(30)
        ),
        Corridor(
            "c1",
            np.array([[30.0, 0.0], [30.0, 20.0]]),
            _smooth_field(rng, 20),
            np.zeros((20, 3)),
            np.ones(20),
        ),
        Corridor(
            "c2",
            np.array([[30.0, 20.0], [0.0, 20.0]]),
            _smooth_field(rng, 30),
            np.zeros((30, 3)),
            np.ones(30),
        ),
    ]
    fl = Floor("u", 1.0, tuple(corridors)).with_junctions()
    assert len(fl.junctions) == 2
    turned = route_of([_seg(1, 0, Direction.RIGHT, 18.0, 28.5), _seg(2, 1, Direction.RIGHT, 1.0, 11.0)], fl)
    assert [(leg.name, leg.to_m, leg.last_fix_m) for leg in turned][0] == ("c0", 30.0, 28.5)
    assert turned[1].from_m == 0.0 and turned[0].end_junction is not None
    # c0 -> (c1 unlocated, 20 m) -> c2: inferred from the distance walked between the fixes
    legs = route_of(
        [
            _seg(1, 0, Direction.RIGHT, 18.0, 28.0),
            _seg(2, None, None, 0, 0, 22.0),
            _seg(3, 2, Direction.RIGHT, 1.0, 11.0),
        ],
        fl,
    )
    assert [(leg.name, leg.inferred) for leg in legs] == [("c0", False), ("c1", True), ("c2", False)]
    assert (legs[1].from_m, legs[1].to_m, legs[1].direction) == (0.0, 20.0, Direction.RIGHT)
    far = route_of(
        [
            _seg(1, 0, Direction.RIGHT, 18.0, 28.0),
            _seg(2, None, None, 0, 0, 60.0),
            _seg(3, 2, Direction.RIGHT, 1.0, 11.0),
        ],
        fl,
    )
    assert [leg.name for leg in far] == ["c0", "c2"]


def _parallel() -> Floor:
    """c0 along x at y = 0 and c1 parallel at y = 20, joined only at their x = 0 ends by c2 (20 m)."""
    rng = np.random.default_rng(7)
    lines = {
        "c0": [[0.0, 0.0], [60.0, 0.0]],
        "c1": [[0.0, 20.0], [60.0, 20.0]],
        "c2": [[0.0, 0.0], [0.0, 20.0]],
    }
    corridors = [
        Corridor(name, np.array(xy), _smooth_field(rng, n), np.zeros((n, 3)), np.ones(n))
        for name, xy in lines.items()
        for n in [int(round(np.hypot(*np.subtract(xy[1], xy[0]))))]
    ]
    return Floor("p", 1.0, tuple(corridors)).with_junctions()


def test_a_fix_the_floor_graph_rules_out_is_made_unlocated() -> None:
    """A fix on a corridor that neither the fix before nor the one after can reach in the distance walked
    between them (while they reach each other) is a look-alike field elsewhere: it becomes '?'; a fix
    the walk can reach stays."""

    fl = _parallel()
    walk = [
        _seg(1, 0, Direction.RIGHT, 10.0, 20.0),
        _seg(2, 1, Direction.RIGHT, 20.0, 30.0),
        _seg(3, 0, Direction.RIGHT, 30.0, 40.0),
    ]
    out = off_the_graph(walk, fl)  # c1 at 20 m is 60 m away over c2: not 10 m on
    assert [r.located for r in out] == [True, False, True]
    assert out[1].rejected_because is not None and "off the floor's graph" in out[1].rejected_because
    near = [
        _seg(1, 0, Direction.LEFT, 20.0, 10.0),
        _seg(2, 0, Direction.LEFT, 10.0, 0.5),
        _seg(3, 2, Direction.RIGHT, 0.5, 10.0),
    ]
    assert [r.located for r in off_the_graph(near, fl)] == [True, True, True]


def test_tracking_ahead_of_the_fix_reaches_only_what_lies_ahead() -> None:
    """A walker heading up the cross corridor c2 towards c1 (not turned round) is ahead of the fix: along
    c2 forward (and its own uncertainty back), on c1 through the junction ahead; c0, behind at c2's other
    end, only by walking back — which the prior ahead leaves out (either way, it is 18 m away)."""
    fl = _parallel()
    z = [c.signature_floor.copy() for c in fl.corridors]
    sig = floor_signature(z, 1.0, 1, 0.5, floor_links(fl))
    x = sig.position_m(np.arange(len(sig.part))) - sig.graph.offset_m[sig.part]
    on = [sig.part == c for c in range(3)]
    both = sig.graph.distance_m(sig, 2, 18.0)
    np.testing.assert_allclose(both[on[0]], 18.0 + x[on[0]])
    d = sig.graph.distance_ahead_m(sig, 2, 18.0, +1, 3.0)
    np.testing.assert_allclose(d[on[1]], 2.0 + x[on[1]])
    assert np.all(np.isinf(d[on[0]]))
    behind = on[2] & (x < 15.0)
    assert np.all(np.isinf(d[behind])) and np.allclose(d[on[2] & ~behind], np.abs(x[on[2] & ~behind] - 18.0))
    np.testing.assert_allclose(sig.graph.distance_ahead_m(sig, 2, 2.0, -1, 3.0)[on[0]], 2.0 + x[on[0]])


@pytest.mark.parametrize(
    ("turned_deg", "ahead"),
    [(0.0, -1), (90.0, -1), (-120.0, -1), (180.0, None), (-200.0, None), (360.0, None), (None, None)],
)
def test_the_prior_looks_ahead_until_the_walker_may_have_turned_round(turned_deg, ahead) -> None:
    """A leftward fix: ahead is −1 while the gyroscope's net turn since it stays under 135°; after a turn
    round — or all the way round a block (360°, unwrapped: not 0) — and without a gyroscope, either way."""
    from localizer.results import EstimatorState
    from localizer.tracking import state_prior

    state = EstimatorState(initialized=True, last_end_m=12.0, last_direction=Direction.LEFT)
    turned = None if turned_deg is None else np.radians(turned_deg)
    prior = state_prior(state, [], LocalizerSettings.belt().replace(track=True), turned)
    assert prior is not None and prior.ahead == ahead and prior.mu == 12.0


def test_tracking_ahead_never_pulls_a_segment_onto_a_look_alike_behind_the_fix() -> None:
    """The segment after the fix on c2 walks c1 from its 0 m; c0's first metres (behind the fix, 18 m back
    along c2) match it better than c1 itself.  The prior ahead places it on c1; the prior either way lets
    the look-alike win (the prior is weak where the field fits almost exactly)."""
    from localizer.placement import Prior, _track_prior

    fl = _parallel()
    z = [c.signature_floor.copy() for c in fl.corridors]
    rng = np.random.default_rng(3)
    y = z[1][0:12].copy()  # the segment: c1's field from 0 m
    z[1][0:12] = y + rng.normal(0.0, 0.05, (12, 3))  # c1 surveyed with some noise
    z[0][0:12] = y  # c0 at 0-11 m: the very field the segment saw
    sig = floor_signature(z, 1.0, 1, 0.5, floor_links(fl))
    mu = float(sig.graph.offset_m[2]) + 18.0  # the fix ended on c2 at 18 m, walking up it
    found = {}
    for ahead in (None, +1):
        prior = _track_prior(sig, Prior(mu, 4.0, corridor=2, ahead=ahead, behind_m=2.0))
        m = search(sig, [y], np.array([0.04]), np.array([0.0, 0.0, 1.0]), MatchSettings(), prior=prior)
        assert m is not None
        found[ahead] = fl.corridors[int(sig.part[m.first_index])].name
    assert found == {None: "c0", +1: "c1"}


def test_the_first_and_last_fix_are_checked_against_the_two_beside_them() -> None:
    """The walk's last fix has no fix after it: it is ruled out when the two fixes before it reach each
    other and the nearer cannot reach it (a look-alike field on the parallel corridor after a walk down
    a link, `experiment floor --seed 31`); the first fix likewise by the two after it.  Two fixes that
    agree are not ruled out by a third that does not (it is the odd one)."""
    fl = _parallel()
    last = [
        _seg(1, 0, Direction.RIGHT, 10.0, 20.0),
        _seg(2, 0, Direction.RIGHT, 20.0, 30.0),
        _seg(3, 1, Direction.RIGHT, 30.0, 40.0),  # c1 at 30 m: 80 m away over c2, not 0 m on
    ]
    out = off_the_graph(last, fl)
    assert [r.located for r in out] == [True, True, False]
    assert "segments 1 and 2 reach each other, but segment 2 cannot reach it" in str(out[2].rejected_because)
    first = [
        _seg(1, 1, Direction.RIGHT, 10.0, 20.0),
        _seg(2, 0, Direction.RIGHT, 20.0, 30.0),
        _seg(3, 0, Direction.RIGHT, 30.0, 40.0),
    ]
    assert [r.located for r in off_the_graph(first, fl)] == [False, True, True]
    # two fixes only: nothing outvotes either
    assert [r.located for r in off_the_graph(last[1:], fl)] == [True, True]


def _tee() -> Floor:
    """c0 along x (0..30 m); at its end c1 goes up (+y, 20 m) and c3 down (−y, 20 m)."""
    rng = np.random.default_rng(8)
    lines = {
        "c0": [[0.0, 0.0], [30.0, 0.0]],
        "c1": [[30.0, 0.0], [30.0, 20.0]],
        "c3": [[30.0, 0.0], [30.0, -20.0]],
    }
    corridors = [
        Corridor(name, np.array(xy), _smooth_field(rng, n), np.zeros((n, 3)), np.ones(n))
        for name, xy in lines.items()
        for n in [int(round(np.hypot(*np.subtract(xy[1], xy[0]))))]
    ]
    return Floor("tee", 1.0, tuple(corridors)).with_junctions()


def _timed(r: SegmentResult, t0: float, t1: float, cut: Cut = Cut.LENGTH) -> SegmentResult:
    return dataclasses.replace(r, t_start_s=t0, t_end_s=t1, cut_reason=cut)


def _heading(turn_deg: float, at_s: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    """The gyroscope's heading: 0 until ``at_s``, then turned by ``turn_deg`` (counter-clockwise +)."""
    t = np.arange(0.0, 60.0, 0.1)
    return t, np.where(t < at_s, 0.0, np.deg2rad(turn_deg))


def _tail(after_m: float = 12.0) -> list[SegmentResult]:
    """A fix on c0 (10 → 20 m), then '?' segments: 10 m on to the junction, a gyro turn, ``after_m``."""
    return [
        _timed(_seg(1, 0, Direction.RIGHT, 10.0, 20.0), 0.0, 10.0),
        _timed(_seg(2, None, None, 0, 0, 10.0), 10.0, 20.0, Cut.TURN),
        _timed(_seg(3, None, None, 0, 0, after_m), 20.0, 20.0 + after_m, Cut.END),
    ]


@pytest.mark.parametrize("turn_deg, corridor", [(90.0, "c1"), (-90.0, "c3")])
def test_route_infers_the_corridor_walked_after_the_last_fix(turn_deg: float, corridor: str) -> None:
    """After the last fix the walk turns at c0's end: the gyroscope's turn (left or right on the plan)
    tells which of the two corridors leaving the junction the unlocated rest of the walk was on."""
    fl = _tee()
    legs = route_of(_tail(), fl, _heading(turn_deg))
    assert [(leg.name, leg.inferred) for leg in legs] == [("c0", False), (corridor, True)]
    assert legs[0].to_m == 30.0 and legs[0].end_junction is not None
    assert (legs[1].direction, legs[1].from_m, legs[1].to_m) == (Direction.RIGHT, 0.0, 12.0)
    assert [leg.name for leg in route_of(_tail(), fl)] == ["c0"]  # no gyroscope: not inferred


@pytest.mark.parametrize(
    "segments, turn_deg",
    [
        (_tail(), 180.0),  # a turn-round: back along c0, no corridor of the plan at that angle
        (_tail(), 45.0),  # an angle no corridor leaves at
        (_tail(after_m=3.0), 90.0),  # too short a walk after the turn
        (_tail(after_m=40.0), 90.0),  # longer than c1
        ([_tail()[0], dataclasses.replace(_tail()[1], cut_reason=Cut.LENGTH), _tail()[2]], 90.0),  # no turn
    ],
)
def test_route_infers_no_corridor_after_the_last_fix_where_none_fits(segments, turn_deg: float) -> None:
    assert [leg.name for leg in route_of(segments, _tee(), _heading(turn_deg))] == ["c0"]


def test_route_infers_the_corridor_walked_before_the_first_fix() -> None:
    """The walk came down c1 (12 m, walking towards c0), turned right onto c0 and was first located
    there 5 m later (the time-mirror of the test above)."""
    segments = [
        _timed(_seg(1, None, None, 0, 0, 12.0), 0.0, 12.0, Cut.TURN),
        _timed(_seg(2, None, None, 0, 0, 5.0), 12.0, 20.0),
        _timed(_seg(3, 0, Direction.LEFT, 25.0, 15.0), 20.0, 30.0),
    ]
    # walking −y (heading −90°) down c1 to the junction, then −x along c0 (heading 180°): a right turn
    t = np.arange(0.0, 60.0, 0.1)
    heading = (t, np.where(t < 12.0, np.deg2rad(-90.0), np.deg2rad(-180.0)))
    legs = route_of(segments, _tee(), heading)
    assert [(leg.name, leg.inferred) for leg in legs] == [("c1", True), ("c0", False)]
    assert (legs[0].direction, legs[0].from_m, legs[0].to_m) == (Direction.LEFT, 12.0, 0.0)
    assert legs[1].from_m == 30.0 and legs[0].end_junction is not None


def test_fixes_on_two_corridors_are_as_far_apart_as_the_graph_says() -> None:
    """Tracking compares a segment's own fix with the tracked one (``tracking.apart_m``): on a floor by
    the walking distance over the graph, not by the corridors' places on the search's line, where the end
    of one corridor lies next to the start of the next."""
    from localizer.tracking import apart_m

    rng = np.random.default_rng(10)
    z = [_smooth_field(rng, 30), _smooth_field(rng, 30)]
    # c1 starts where c0's line ends on the search's line, but on the plan they meet at c0's 0 m only
    fl = _floor(z, (Junction((0.0, 0.0), ((0, 0.0), (1, 0.0))),))
    sig = floor_signature([x for x in z], 1.0, 1, 0.5, floor_links(fl))

    def match(c: int, s_m: float) -> Match:
        x = float(sig.graph.offset_m[c]) + s_m
        k = int(round(x - 0.5))
        return dataclasses.replace(_probe(sig), first_index=k, start_m=x, end_m=x + 5.0)

    end_of_c0, start_of_c1 = match(0, 29.5), match(1, 0.5)
    assert abs(end_of_c0.start_m - start_of_c1.start_m) <= 1.0 + 1e-9  # neighbours on the line
    assert apart_m(sig, end_of_c0, start_of_c1) == pytest.approx(30.0)  # 29.5 back to the junction, 0.5 on
    assert apart_m(sig, match(0, 10.0), match(0, 14.0)) == pytest.approx(4.0)
    assert apart_m(None, end_of_c0, start_of_c1) == pytest.approx(1.0)  # a corridor: the difference


def _probe(sig: Signature) -> Match:
    """Any match on ``sig`` (its fields replaced by the caller)."""
    rng = np.random.default_rng(0)
    y = sig.z_nav[3:11] + rng.normal(0.0, 0.01, (8, 3))
    m = search(sig, [y], np.array([1.0]), np.array([0.0, 0.0, 1.0]), MatchSettings(cell_length_m=1.0))
    assert m is not None
    return m


def test_route_alpha_measures_the_walk_over_the_graph_and_drops_what_it_cannot_explain() -> None:
    """``refits.route_alpha``: α from the graph distances between consecutive fixes (through the
    junction), a wrong fix and a turn-round on one corridor left out."""
    from localizer.refits import route_alpha

    rng = np.random.default_rng(10)
    z = [_smooth_field(rng, 40), _smooth_field(rng, 40)]
    fl = _floor(z, (Junction((0.0, 0.0), ((0, 0.0), (1, 0.0))),))
    sig = floor_signature([x for x in z], 1.0, 1, 0.5, floor_links(fl))
    alpha = 0.05

    def fix(i: int, c: int, s_m: float, d: Direction, walked_m: float = 10.0) -> SegmentResult:
        x = float(sig.graph.offset_m[c]) + s_m
        m = dataclasses.replace(_probe(sig), first_index=int(round(x - 0.5)), start_m=x, direction=d)
        return dataclasses.replace(_seg(i, c, d, s_m, s_m), match=m, peak_sum=walked_m / alpha)

    L, R = Direction.LEFT, Direction.RIGHT
    # down c0 from 35 m to its 0 m, through the junction, up c1: every fix 10 m on from the one before
    walk = [fix(0, 0, 35.0, L), fix(1, 0, 25.0, L), fix(2, 0, 15.0, L), fix(3, 0, 5.0, L)]
    walk += [fix(4, 1, 5.0, R), fix(5, 1, 15.0, R), fix(6, 1, 25.0, R)]
    got, length = route_alpha(walk, sig, alpha_hat=0.9 * alpha)
    assert got == pytest.approx(alpha)
    assert length == pytest.approx(60.0)
    # a wrong fix (c1 at 38 m instead of 15 m) leaves its two pairs out; the rest still gives α
    wrong = walk[:5] + [fix(5, 1, 38.0, R)] + walk[6:]
    got, length = route_alpha(wrong, sig, alpha_hat=0.9 * alpha)
    assert got == pytest.approx(alpha)
    assert length == pytest.approx(40.0)
    # a turn-round on c1 (walked 10 m up and 10 m back between two fixes 0 m apart) is no baseline
    back = walk + [fix(7, 1, 25.0, L, walked_m=20.0)]
    assert route_alpha(back, sig, alpha_hat=alpha)[1] == pytest.approx(60.0)
    # too little to go on, and a single corridor (no graph): nothing
    assert route_alpha(walk[:2], sig, alpha_hat=alpha) == (None, 0.0)
    assert route_alpha(walk, prepare_signature(z[0], 1.0), alpha_hat=alpha) == (None, 0.0)
