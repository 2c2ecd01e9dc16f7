"""Survey by walking (``magloc map``): routes from landmark fixes, positions from steps, the map itself,
and the real IPIN 2023 walks (skipped, saying so, without ../shared/data)."""

from __future__ import annotations

import dataclasses
import gzip
import logging
from pathlib import Path

import numpy as np
import pytest

from localizer.estimator import localize
from localizer.evaluation import evaluate
from localizer.route_map import build_route_map, walk_positions
from localizer.settings import LocalizerSettings
from localizer.steps import detect_steps
from sessions import synthetic
from sessions.landmarks import EARTH_RADIUS_M, route_from_fixes
from sessions.model import WalkTruth

ROOT = Path(__file__).resolve().parents[1]
IPIN = ROOT.parent / "shared" / "data" / "ipin2023-t3-floor-2"
G = 1.495
N_CELLS = 40


def test_a_route_is_the_polyline_through_the_landmarks_in_the_order_first_reached() -> None:
    # an L-shaped route walked out and back: (0, 0) -> (10, 0) -> (10, 5), back to (0, 0)
    east = np.array([0.0, 10.0, 10.0, 10.0, 10.0, 0.0])
    north = np.array([0.0, 0.0, 5.0, 5.0, 0.0, 0.0])
    lat0, lon0 = 49.46, 11.11
    lat = lat0 + np.degrees(north / EARTH_RADIUS_M)
    lon = lon0 + np.degrees(east / (EARTH_RADIUS_M * np.cos(np.radians(lat0))))
    route = route_from_fixes(lat, lon)
    np.testing.assert_allclose(route.fix_position_m, [0, 10, 15, 15, 10, 0], atol=1e-6)
    assert route.fix_landmark.tolist() == [0, 1, 2, 2, 1, 0]
    assert route.length_m == pytest.approx(15.0)


@pytest.fixture(scope="module")
def corridor():
    field = synthetic.make_corridor(N_CELLS * G, seed=11)
    survey = synthetic.simulate_survey(field, n_cells=N_CELLS, cell_length_m=G, seed=12)
    return field, survey


def _with_fixes(walk, every_m: float = 6.0):
    """The simulated walk's truth turned into landmark fixes: the times it passes every ``every_m``, and
    a landmark just before the far end."""
    t, p = walk.truth.time_s, walk.truth.position_m
    marks = np.append(np.arange(0.0, p.max() - 1.0, every_m), p.max() - 0.05)  # and one near the far end
    times, places = [], []
    for i in range(1, len(p)):
        for m in marks:
            if (p[i - 1] - m) * (p[i] - m) < 0 or p[i] == m:
                f = (m - p[i - 1]) / (p[i] - p[i - 1]) if p[i] != p[i - 1] else 0.0
                times.append(t[i - 1] + f * (t[i] - t[i - 1]))
                places.append(m)
    order = np.argsort(times)
    fixes = WalkTruth(time_s=np.array(times)[order], position_m=np.array(places)[order], kind="fixes")
    return dataclasses.replace(walk, truth=fixes), walk.truth


def _walk(field, seed: int, route):
    person = synthetic.random_person(seed, f"P{seed}")
    return synthetic.simulate_walk(field, person, route=route, cell_length_m=G, seed=100 + seed)


@pytest.mark.parametrize("seed", range(4))
def test_positions_between_fixes_come_from_the_steps(corridor, seed: int) -> None:
    field, _ = corridor
    fixed, truth = _with_fixes(_walk(field, seed, [(1, N_CELLS)]))
    steps = detect_steps(fixed.time_s, fixed.acc_body, LocalizerSettings.belt())
    pos, direction = walk_positions(fixed, steps)
    inside = np.isfinite(pos)
    assert inside.mean() > 0.8 and set(np.unique(direction[inside])) == {1}
    err = pos[inside] - truth.position_at(fixed.time_s[inside])
    assert np.max(np.abs(err)) < 1.0, np.max(np.abs(err))  # fixes 6 m apart, steps of ~0.7 m


def test_a_map_from_two_walks_localizes_a_third(corridor) -> None:
    field, survey = corridor
    walks = [(f"w{s}", _with_fixes(_walk(field, s, [(1, N_CELLS), (N_CELLS, 1)]))[0]) for s in (1, 2)]
    mapped, report = build_route_map(walks, G, settings=LocalizerSettings.belt())
    assert report.cells == report.cells_covered == N_CELLS and len(report.passes) == 4
    assert report.disagreement_rms < 0.05  # a.u.: the sensor noise and the walkers' sway
    located, locatable, wrong_way = [], [], 0
    for seed in range(3, 9):  # six other walkers, each there and back
        walk = _walk(field, seed, [(1, N_CELLS), (N_CELLS, 1)])
        ev = evaluate(walk, localize(mapped, walk, LocalizerSettings.belt(segment_length_m=10.0)))
        here = [s for s in ev.segments if s.located and s.start_error_m is not None]
        located += [abs(s.start_error_m) for s in here]
        locatable += [s for s in ev.segments if s.locatable]  # long enough (the turn's pieces are not)
        wrong_way += sum(s.direction != s.true_direction for s in here)
    assert len(located) >= 0.8 * len(locatable) and len(locatable) >= 36
    # the belt profile has no direction margin: one wrong direction of 44 fixes measured (2026-12-17)
    assert np.mean(np.array(located) <= 2.0) >= 0.9 and wrong_way <= 0.05 * len(located)


def test_a_walk_without_fixes_is_refused(corridor) -> None:
    from localizer.errors import LocalizerError

    field, _ = corridor
    walk = _walk(field, 1, [(1, 10)])
    with pytest.raises(LocalizerError, match="no landmark fixes"):
        build_route_map([("w", walk)], G)


def test_between_cuts_a_walk_and_its_fixes(corridor) -> None:
    field, _ = corridor
    fixed, _ = _with_fixes(_walk(field, 1, [(1, 20)]))
    t0 = float(fixed.truth.time_s[1])
    cut = fixed.between(t0, t0 + 5.0)
    assert cut.time_s[0] == 0.0 and cut.duration_s <= 5.0 + 1e-9
    np.testing.assert_allclose(cut.truth.time_s, fixed.truth.time_s - cut.time_s[0] - t0, atol=0.02)
    np.testing.assert_array_equal(
        cut.acc_body, fixed.acc_body[(fixed.time_s >= t0) & (fixed.time_s <= t0 + 5)]
    )


def test_a_gzip_getsensordata_log_is_read_as_it_is(tmp_path: Path) -> None:
    from sessions.importers import import_walk_getsensordata

    lines = ["% a GetSensorData log"]
    for k in range(300):
        t = k * 0.02
        lines.append(f"ACCE;{t:.3f};{t:.3f};0.1;0.2;9.8;3")
        lines.append(f"MAGN;{t:.3f};{t:.3f};20.0;-5.0;-40.0;3")
    lines += ["POSI;1.0;1;49.4600;11.1100;-2;100", "POSI;5.0;2;49.4601;11.1100;-2;100"]
    plain = tmp_path / "log.txt"
    plain.write_text("\n".join(lines) + "\n")
    packed = tmp_path / "log.txt.gz"
    packed.write_bytes(gzip.compress(plain.read_bytes()))
    a, _ = import_walk_getsensordata(plain, fix_positions_m="route")
    b, _ = import_walk_getsensordata(packed, fix_positions_m="route")
    np.testing.assert_array_equal(a.mag_body, b.mag_body)
    assert b.truth is not None and b.truth.position_m is not None
    np.testing.assert_allclose(b.truth.position_m, [0.0, 11.1], atol=0.05)  # 0.0001° of latitude


needs_ipin = pytest.mark.skipif(
    not IPIN.is_dir(), reason=f"../shared/data not found: {IPIN} is absent (the IPIN 2023 walks stay there)"
)


@needs_ipin
def test_the_ipin_maps_agree_within_a_few_microtesla() -> None:
    from localizer.route_map import read_mapping_walk

    walks = [(f"rep{r}", read_mapping_walk(str(IPIN / f"trial23-rep{r:02d}.txt.gz"))) for r in (1, 2, 3, 4)]
    _, report = build_route_map(walks, 1.0)
    assert report.cells_covered == report.cells == 24 and len(report.passes) == 8
    assert report.disagreement_rms < 2.0  # µT; 0.98 measured (docs/import.md)


@needs_ipin
def test_an_ipin_walk_is_localized_on_the_other_phones_map(caplog: pytest.LogCaptureFixture) -> None:
    from localizer.route_map import read_mapping_walk

    caplog.set_level(logging.ERROR)
    walks = {r: read_mapping_walk(str(IPIN / f"trial24-rep{r:02d}.txt.gz")) for r in (1, 2, 3, 4)}
    survey, _ = build_route_map([(f"rep{r}", walks[r]) for r in (1, 2)], 1.0)  # SM-A520F
    w = walks[3]  # SM-G930F
    assert w.truth is not None and w.truth.time_s is not None
    w = w.between(float(w.truth.time_s[0]) - 2.0, float(w.truth.time_s[-1]) + 0.5)
    ev = evaluate(w, localize(survey, w, LocalizerSettings.handheld(segment_length_m=10.0, track=True)))
    located = [s for s in ev.segments if s.located and s.start_error_m is not None]
    assert sum(abs(s.start_error_m) <= 2.0 for s in located) >= 6, [s.start_error_m for s in located]


@needs_ipin
@pytest.mark.parametrize("track", [False, True])
def test_the_first_segment_after_the_far_landmark_walks_the_right_way(
    caplog: pytest.LogCaptureFixture, track: bool
) -> None:
    """trial24-rep02 on the other phone's map (reps 03+04): its segment of 81.4-88.4 s, the first after
    the 30 s stand at the far landmark, was matched walking the wrong way (α 0.034 on 5 points) once the
    hand-held steps found the stand's neighbours; every α row now keeps min_points (docs/algorithm.md,
    "Doubtful directions and short segments").  Measured: located the right way, 0.23 m from its start;
    no located segment of the walk the wrong way, with or without tracking."""
    from localizer.route_map import read_mapping_walk

    caplog.set_level(logging.ERROR)
    walks = {r: read_mapping_walk(str(IPIN / f"trial24-rep{r:02d}.txt.gz")) for r in (2, 3, 4)}
    survey, _ = build_route_map([(f"rep{r}", walks[r]) for r in (3, 4)], 1.0)
    w = walks[2]
    assert w.truth is not None and w.truth.time_s is not None
    w = w.between(float(w.truth.time_s[0]) - 2.0, float(w.truth.time_s[-1]) + 0.5)
    loc = localize(survey, w, LocalizerSettings.handheld(segment_length_m=10.0, track=track))
    ev = evaluate(w, loc)
    wrong = [
        (r.index, r.t_start_s)
        for r, e in zip(loc.segments, ev.segments, strict=True)
        if r.located and r.direction is not None and e.true_direction not in (None, r.direction.value)
    ]
    assert not wrong
    after = [r for r in loc.segments if 81.0 <= r.t_start_s <= 82.0]
    assert len(after) == 1 and after[0].located
