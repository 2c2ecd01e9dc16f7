"""``magloc map --floor``: routes of landmark-tagged walks joined into one floor at shared landmarks
(simulated walks with latitude/longitude fixes; the IPIN 2023 routes, skipped without ../shared/data)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from localizer.errors import LocalizerError
from localizer.route_map import ROUTE_TO_CORRIDOR, build_route_floor, build_route_map
from localizer.settings import LocalizerSettings
from sessions import synthetic
from sessions.landmarks import EARTH_RADIUS_M
from sessions.model import WalkTruth

ROOT = Path(__file__).resolve().parents[1]
IPIN = ROOT.parent / "shared" / "data" / "ipin2023-t3-floor-2"
G = 1.0
N = 24
LAT0, LON0 = 49.46, 11.11


def _lat_lon(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lat = LAT0 + np.degrees(xy[:, 1] / EARTH_RADIUS_M)
    lon = LON0 + np.degrees(xy[:, 0] / (EARTH_RADIUS_M * np.cos(np.radians(LAT0))))
    return lat, lon


def _landmark_walk(field, seed: int, legs, origin, heading, marks):
    """A simulated walk along a straight corridor whose plan line starts at ``origin`` with unit
    ``heading``; fixes where it passes ``marks`` (m along), with their latitude and longitude."""
    person = synthetic.random_person(seed, f"P{seed}")
    walk = synthetic.simulate_walk(field, person, route=legs, cell_length_m=G, seed=100 + seed)
    t, p = walk.truth.time_s, walk.truth.position_m
    times, places = [], []
    for i in range(1, len(p)):
        for m in marks:
            if (p[i - 1] - m) * (p[i] - m) < 0:
                times.append(t[i - 1] + (m - p[i - 1]) / (p[i] - p[i - 1]) * (t[i] - t[i - 1]))
                places.append(m)
    order = np.argsort(times)
    places = np.array(places)[order]
    lat, lon = _lat_lon(np.asarray(origin) + places[:, None] * np.asarray(heading))
    truth = WalkTruth(
        time_s=np.array(times)[order],
        position_m=places,
        kind="fixes",
        fix_latitude_deg=lat,
        fix_longitude_deg=lon,
    )
    return dataclasses.replace(walk, truth=truth)


@pytest.fixture(scope="module")
def cross():
    """Route A along +x from (0, 0), route B along +y crossing it: B's landmark at 6 m is A's at 12 m."""
    fa = synthetic.make_corridor(N * G, seed=21)
    fb = synthetic.make_corridor(N * G, seed=22)
    marks = [0.5, 6.0, 12.0, 18.0, 23.0]
    out_back = [(1, N), (N, 1)]
    a = [(f"a{s}", _landmark_walk(fa, s, out_back, (0.0, 0.0), (1.0, 0.0), marks)) for s in (1, 2)]
    b = [(f"b{s}", _landmark_walk(fb, s, out_back, (12.0, -6.0), (0.0, 1.0), marks)) for s in (3, 4)]
    back = [(N, 1), (1, N)]  # walked from the far end first: the same route, reversed
    b.append(("b5", _landmark_walk(fb, 5, back, (12.0, -6.0), (0.0, 1.0), marks)))
    return a, b


def test_routes_become_corridors_joined_at_their_shared_landmark(cross) -> None:
    a, b = cross
    settings = LocalizerSettings.belt()
    floor, report = build_route_floor(a + b, G, settings=settings, name="cross")
    assert floor.names == ["route-1", "route-2"] and report.corridors == floor.names
    # plan: metres east and north of the first walk's first landmark (A's at 0.5 m, i.e. (0.5, 0))
    np.testing.assert_allclose(floor.corridors[0].polyline_xy[[0, -1]], [[0, 0], [22.5, 0]], atol=1e-3)
    np.testing.assert_allclose(
        floor.corridors[1].polyline_xy[[0, -1]], [[11.5, -5.5], [11.5, 17.0]], atol=1e-3
    )
    # one junction, at A's 12 m landmark = B's 6 m one (both measured from their first landmark, 0.5 m)
    assert len(floor.junctions) == 1
    j = floor.junctions[0]
    np.testing.assert_allclose(j.xy, (11.5, 0.0), atol=1e-3)
    assert [c for c, _ in j.members] == [0, 1]
    np.testing.assert_allclose([s for _, s in j.members], [11.5, 5.5], atol=1e-3)
    assert report.unjoined == "" and len(report.junctions) == 1
    # B's three walks (one starting at the far end) are one route, mapped as build_route_map maps them
    assert len(report.routes[1].passes) == 6
    shifted = [
        (n, dataclasses.replace(w, truth=dataclasses.replace(w.truth, position_m=w.truth.position_m - 0.5)))
        for n, w in b
    ]
    alone, _ = build_route_map(shifted, G, settings=settings, route_name="route-2")
    np.testing.assert_allclose(
        floor.survey(1).signature_nav, alone.signature_nav @ ROUTE_TO_CORRIDOR.T, atol=1e-9
    )
    # route frame (+y along) → floor frame: B runs north, so its corridor frame is the floor's turned by 90°
    np.testing.assert_allclose(
        floor.corridors[1].signature_floor[:, :2] @ [[0, -1], [1, 0]],
        floor.survey(1).signature_nav[:, :2],
        atol=1e-9,
    )
    assert np.isfinite(report.disagreement_rms) and report.disagreement_rms < 0.1  # a.u.: one field per route


def test_routes_without_a_shared_landmark_are_left_unjoined_saying_how_far(cross) -> None:
    a, b = cross
    far = [
        (
            n,
            dataclasses.replace(
                w, truth=dataclasses.replace(w.truth, fix_longitude_deg=w.truth.fix_longitude_deg + 1e-4)
            ),
        )
        for n, w in b
    ]
    floor, report = build_route_floor(a + far, G, settings=LocalizerSettings.belt())
    assert floor.junctions == ()
    assert "not joined (no landmark shared within 0.5 m): route-1 (" in report.unjoined
    assert "route-2" in report.unjoined
    _, wide = build_route_floor(a + far, G, settings=LocalizerSettings.belt(), landmark_tolerance_m=8.0)
    assert wide.unjoined == ""


def test_a_walk_without_landmark_coordinates_is_refused(cross) -> None:
    a, _ = cross
    name, w = a[0]
    bare = dataclasses.replace(w, truth=dataclasses.replace(w.truth, fix_latitude_deg=None))
    with pytest.raises(LocalizerError, match="a1: its fixes have no latitude and longitude"):
        build_route_floor([(name, bare)], G)


needs_ipin = pytest.mark.skipif(
    not IPIN.is_dir(), reason=f"../shared/data not found: {IPIN} is absent (the IPIN 2023 walks stay there)"
)


@needs_ipin
def test_the_ipin_routes_join_where_they_share_landmarks(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import magloc_cli
    from sessions import load_floor

    walks = [str(IPIN / f"trial{t}-rep01.txt.gz") for t in (21, 22, 23, 24)]
    out = tmp_path / "f.h5"
    assert magloc_cli.main(["map", *walks, "--cell-length", "1", "--floor", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    floor = load_floor(out)
    # 22 ends… at 23's start; 23 and 24 share two landmarks; 21 shares none (4.2 m from 22's nearest)
    pairs = sorted(tuple(c for c, _ in j.members) for j in floor.junctions)
    assert pairs == [(1, 2), (2, 3), (2, 3)]
    assert "route-1 (4.2 m from another route's landmark)" in text
    assert "disagreement between passes over the floor" in text
