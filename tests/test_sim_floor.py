"""Simulated floors: the floor field, the layouts and their survey, routes through junctions, the walk."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sessions import load_floor, load_walk, save_floor
from sessions.errors import SessionError
from sessions.sim.floor_field import (
    BUMP_REACH_SIGMAS,
    FloorField,
    GridField,
    floor_field_from_json,
    floor_field_from_survey,
    grid_field_from_csv,
    make_floor_field,
)
from sessions.sim.floor_layouts import layout_lines, read_geojson_lines, simulate_floor_survey
from sessions.sim.floor_walk import (
    format_floor_route,
    parse_floor_route,
    random_floor_route,
    simulate_floor_walk,
)
from sessions.synthetic import make_corridor, random_person

G = 1.495
KAIST = Path(__file__).resolve().parent / "data" / "kaist-n1-7f"  # tests/data/README.md
KAIST_CORRIDORS = Path(__file__).resolve().parents[1] / "docs" / "examples" / "kaist-n1-7f-corridors.geojson"


def _floor(layout: str = "loop", seed: int = 1, **sizes: int):
    lines = layout_lines(layout, G, **sizes)
    field = make_floor_field(lines.lines, seed=seed)
    return simulate_floor_survey(field, lines, cell_length_m=G, seed=seed, samples=50), field


@pytest.fixture(scope="module")
def ladder():
    return _floor("ladder")


# ------------------------------------------------------------------------------------------------ field


@pytest.mark.parametrize("layout", ["loop", "ladder", "grid"])
def test_field_is_the_same_at_a_junction_from_either_corridor(layout):
    floor, field = _floor(layout)
    assert floor.junctions
    for j in floor.junctions:
        (c1, s1), (c2, s2) = j.members[:2]
        # approach the junction along each corridor; the two limits agree
        eps = 1e-7
        a = field.field_floor(floor.xy(c1, np.array([s1 - eps if s1 > eps else s1 + eps])))
        b = field.field_floor(floor.xy(c2, np.array([s2 - eps if s2 > eps else s2 + eps])))
        np.testing.assert_allclose(a, b, atol=1e-5)
        np.testing.assert_allclose(
            field.field_floor(floor.xy(c1, np.array([s1]))),
            field.field_floor(floor.xy(c2, np.array([s2]))),
            atol=1e-12,
        )


def test_bump_weight_vanishes_at_its_reach():
    """The smooth bumps are cut where their weight is zero, so the field has no step anywhere."""
    field = make_floor_field([np.array([[0.0, 0.0], [10.0, 0.0]])], seed=2)
    grid = field.bumps[0]
    centre, sigma = grid.centres[5, 5], grid.sigmas[5, 5]
    keep = grid.amplitudes.copy()
    only = np.zeros_like(keep)
    only[5, 5] = keep[5, 5]
    single = type(grid)(grid.origin, grid.spacing, grid.centres, grid.sigmas, only)
    r = BUMP_REACH_SIGMAS * sigma
    inside = single.evaluate(centre[None, :] + [[r * (1 - 1e-9), 0.0]])
    outside = single.evaluate(centre[None, :] + [[r * (1 + 1e-9), 0.0]])
    assert np.abs(inside).max() < 1e-9 and np.abs(outside).max() == 0.0
    np.testing.assert_allclose(single.evaluate(centre[None, :]), keep[5, 5][None, :], rtol=1e-12)


def test_tiled_evaluation_equals_the_plain_sums_over_every_term():
    """Bumps, dipoles and doors are each evaluated tile by tile against what can reach the tile; the
    oracle sums every term for every point."""
    from sessions.sim.floor_field import _dipoles_dense, _doors_dense, dipoles_at, doors_at

    lines = layout_lines("grid", G).lines
    field = make_floor_field(lines, seed=5, sharp_per_m=0.3)
    xy = np.random.default_rng(1).uniform([-10, -10], [100, 55], (700, 2))
    for grid in field.bumps:
        c, sig, amp = grid.centres.reshape(-1, 2), grid.sigmas.ravel(), grid.amplitudes.reshape(-1, 3)
        r2 = ((xy[:, None, :] - c[None]) ** 2).sum(-1) / sig**2
        cut = np.exp(-0.5 * BUMP_REACH_SIGMAS**2)
        weight = np.where(r2 < BUMP_REACH_SIGMAS**2, (np.exp(-0.5 * r2) - cut) / (1 - cut), 0.0)
        np.testing.assert_allclose(grid.evaluate(xy), weight @ amp, rtol=0, atol=1e-15)
    np.testing.assert_allclose(
        dipoles_at(xy, field.dipole_position, field.dipole_moment),
        _dipoles_dense(xy, field.dipole_position, field.dipole_moment),
        rtol=0,
        atol=1e-15,
    )
    doors = (field.door_centre, field.door_heading_rad, field.door_width_m, field.door_vector)
    np.testing.assert_allclose(doors_at(xy, *doors), _doors_dense(xy, *doors), rtol=0, atol=1e-15)


def test_field_along_a_corridor_has_the_corridor_simulators_statistics():
    """Anomaly sd per axis and autocorrelation at 0.5 / 1 / 2 m on a 1500 m line, as the corridor's."""
    length = 1500.0
    x = np.arange(0.0, length, 0.05)
    floor_anomaly = make_floor_field([np.array([[0.0, 0.0], [length, 0.0]])], seed=3).anomaly_floor(
        np.stack([x, np.zeros_like(x)], axis=1)
    )
    corridor_anomaly = make_corridor(length, seed=3).anomaly_nav(x)
    for name, v in (("floor", floor_anomaly), ("corridor", corridor_anomaly)):
        v = v - v.mean(axis=0)
        acf = [float((v[:-k] * v[k:]).sum() / (v * v).sum()) for k in (10, 20, 40)]
        if name == "floor":
            floor_sd, floor_acf = v.std(axis=0), acf
        else:
            np.testing.assert_allclose(floor_sd, v.std(axis=0), rtol=0.2)
            np.testing.assert_allclose(floor_acf, acf, atol=0.1)


def test_json_round_trip_rebuilds_the_same_field():
    floor, field = _floor("grid")
    again = floor_field_from_json(field.to_json())
    assert isinstance(again, FloorField)
    xy = np.random.default_rng(0).uniform([-5, -5], [95, 50], (500, 2))
    np.testing.assert_array_equal(again.field_floor(xy), field.field_floor(xy))
    assert again.n_sharp == field.n_sharp == round(floor.length_m / 15)


def test_a_saved_floor_rebuilds_its_field(tmp_path):
    floor, field = _floor("loop")
    save_floor(floor, tmp_path / "f.h5")
    back = load_floor(tmp_path / "f.h5")
    xy = np.concatenate([c.polyline_xy for c in back.corridors])
    np.testing.assert_array_equal(floor_field_from_survey(back).field_floor(xy), field.field_floor(xy))


def test_a_changed_field_or_a_real_floor_is_refused():
    floor, field = _floor("loop")
    data = json.loads(field.to_json())
    data["check"]["field_floor"][0][0] += 1e-6
    with pytest.raises(ValueError, match="differs from the one stored"):
        floor_field_from_json(json.dumps(data))
    data["generator"] = "someone else/1"
    with pytest.raises(ValueError, match="generator 'someone else/1'"):
        floor_field_from_json(json.dumps(data))
    import dataclasses

    with pytest.raises(SessionError, match="not made by the simulator"):
        floor_field_from_survey(dataclasses.replace(floor, metadata={}))


def test_survey_signature_is_the_field_at_the_cell_centres():
    lines = layout_lines("ladder", G)
    field = make_floor_field(lines.lines, seed=4)
    floor = simulate_floor_survey(field, lines, cell_length_m=G, seed=4, samples=400, noise_au=0.004)
    for c in floor.corridors:
        z = field.field_floor(c.xy_at(c.cell_centres_s(G)))
        # mean of 400 readings with 0.004 a.u. noise: sd 0.0002; 5 sd
        assert np.abs(c.signature_floor - z).max() < 5 * 0.004 / np.sqrt(400) + 0.0005
        assert 0.0035 < float(np.median(c.std_floor)) < 0.0045


# ---------------------------------------------------------------------------------------------- layouts


@pytest.mark.parametrize(
    ("layout", "corridors", "junctions"), [("loop", 4, 4), ("ladder", 6, 8), ("grid", 7, 12)]
)
def test_layouts(layout, corridors, junctions):
    floor, _ = _floor(layout)
    assert len(floor.corridors) == corridors and len(floor.junctions) == junctions
    if layout != "loop":
        assert floor.length_m >= 400.0


def test_a_grid_of_fifty_corridors_of_two_hundred_cells():
    lines = layout_lines("grid", G, rows=25, cols=25, row_cells=200, col_cells=200)
    assert len(lines.lines) == 50
    assert all(np.isclose(np.linalg.norm(np.diff(x, axis=0)), 200 * G) for x in lines.lines)


def test_geojson_layout(tmp_path):
    doc = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"name": "main"},
                "geometry": {"type": "LineString", "coordinates": [[0, 0], [30, 0]]},
            },
            {
                "type": "Feature",
                "properties": {"name": "side"},
                "geometry": {"type": "LineString", "coordinates": [[15, 0], [15, 12], [25, 12]]},
            },
        ],
    }
    path = tmp_path / "c.geojson"
    path.write_text(json.dumps(doc))
    lines = read_geojson_lines(path)
    assert lines.names == ("main", "side")
    floor = simulate_floor_survey(
        make_floor_field(lines.lines, seed=1), lines, cell_length_m=1.0, seed=1, samples=10
    )
    assert [c.n_cells for c in floor.corridors] == [30, 22]
    assert len(floor.junctions) == 1 and floor.junctions[0].at(1) == pytest.approx(0.0)
    # a walk round the bend of 'side' turns with it
    walk = simulate_floor_walk(floor, "main:1-15,side:1-22", random_person(2), 3)
    t = walk.truth
    far = t.corridor_index == 1
    end_heading = np.degrees(t.heading_rad[far][-1]) % 360
    assert abs(end_heading - 0.0) < 8 or abs(end_heading - 360) < 8  # along +x after the bend


# ------------------------------------------------------------------------------------------------ routes


def test_route_parsing_snaps_legs_to_their_junction(ladder):
    floor, _ = ladder
    legs = parse_floor_route("R1:1-34, X2:1-20,R2:34-100", floor)
    x2 = floor.corridors[floor.index("X2")].polyline_xy[0, 0]
    assert legs[0].end_m == pytest.approx(x2) and legs[1].start_m == pytest.approx(0.0)
    assert legs[1].end_m == pytest.approx(20 * G) and legs[2].start_m == pytest.approx(x2)
    assert format_floor_route(floor, legs) == "R1:1-34,X2:1-20,R2:34-100"
    same = parse_floor_route("R1:1-40,R1:40-1", floor)
    assert [(lg.start_m, lg.end_m) for lg in same] == [
        (0.0, pytest.approx(40 * G)),
        (pytest.approx(40 * G), 0.0),
    ]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "empty route"),
        ("R1 1-4", "is not CORRIDOR:FROM-TO"),
        ("Q:1-4", "no corridor 'Q' on this floor (it has R1, R2, X1, X2, X3, X4)"),
        ("R1:1-x", "FROM-TO must be two cell numbers"),
        ("R1:1-2-3", "FROM-TO must be two cell numbers"),
        ("R1:0-4", "cell 0 is outside corridor R1's cells 1..100"),
        ("X1:1-21", "cell 21 is outside corridor X1's cells 1..20"),
        ("R1:5-5", "goes nowhere"),
        ("R1:1-20,X2:1-20", "route legs R1:1-20 and X2:1-20 do not meet at a junction"),
        ("R1:1-20,R2:20-1", "the two corridors never meet"),
        ("R1:1-20,R1:25-1", "route legs R1:1-20 and R1:25-1 are on one corridor but do not connect"),
        ("R1:1-34,X2:20-1", "route legs R1:1-34 and X2:20-1 do not meet at a junction"),
    ],
)
def test_bad_routes_are_one_clear_error(ladder, text, message):
    floor, _ = ladder
    with pytest.raises(ValueError) as exc:
        parse_floor_route(text, floor)
    assert message in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize("layout", ["loop", "ladder", "grid"])
def test_random_routes_turn_at_n_junctions_with_long_enough_legs(layout):
    floor, _ = _floor(layout)
    for seed in range(8):
        legs = random_floor_route(floor, np.random.default_rng(seed), 3, min_leg_m=10.0)
        assert len(legs) == 4 and all(a.corridor != b.corridor for a, b in zip(legs, legs[1:], strict=False))
        assert all(lg.length_m >= 10.0 - 2 * G for lg in legs)
        # it is a route the parser accepts as written
        again = parse_floor_route(format_floor_route(floor, legs), floor)
        assert again == legs
    same = random_floor_route(floor, np.random.default_rng(5), 3)
    assert same == random_floor_route(floor, np.random.default_rng(5), 3)


def test_a_route_that_cannot_exist_is_refused():
    floor, _ = _floor("loop")
    with pytest.raises(ValueError, match="no route through 3 junctions with legs of at least 500 m"):
        random_floor_route(floor, np.random.default_rng(0), 3, min_leg_m=500.0)


# -------------------------------------------------------------------------------------------------- walk


@pytest.mark.parametrize("handheld", [False, True])
def test_walk_passes_through_its_junctions_and_reads_the_rotated_floor_field(ladder, handheld):
    floor, field = ladder
    person = random_person(7)
    route = "R1:1-34,X2:1-20,R2:34-67,X3:20-1,R1:67-80"
    walk = simulate_floor_walk(floor, route, person, 11, handheld=handheld)
    t = walk.truth
    assert t is not None and t.floor_xy is not None and t.corridor_index is not None
    legs = parse_floor_route(route, floor)
    switches = np.flatnonzero(np.diff(t.corridor_index) != 0)
    assert [int(t.corridor_index[k + 1]) for k in switches] == [lg.corridor for lg in legs[1:]]
    for k, leg in zip(switches, legs[1:], strict=True):
        jxy = floor.xy(leg.corridor, leg.start_m)
        np.testing.assert_allclose(t.floor_xy[k], jxy, atol=1e-9)
        np.testing.assert_allclose(t.floor_xy[k + 1], jxy, atol=1e-9)  # turning in place
        assert t.position_m[k + 1] == pytest.approx(leg.start_m)
    # position along the corridor maps to the floor position
    for c in np.unique(t.corridor_index):
        sel = t.corridor_index == c
        np.testing.assert_allclose(floor.xy(int(c), t.position_m[sel]), t.floor_xy[sel], atol=1e-9)
    # heading follows each leg's corridor mid-leg
    for i, leg in enumerate(legs):
        on = np.flatnonzero((np.asarray(t.step_leg) == i) & ~np.asarray(t.step_is_turn, dtype=bool))
        mid = int(round(t.step_times_s[on[len(on) // 2]] * walk.sample_rate_hz))
        want = floor.corridors[leg.corridor].heading_at(leg.start_m) + (0 if leg.direction > 0 else np.pi)
        assert abs((t.heading_rad[mid] - want + np.pi) % (2 * np.pi) - np.pi) < np.radians(8)
    assert int(np.sum(t.step_is_turn)) >= 3 * 4  # turning steps at every junction
    # the magnetometer is the floor field rotated into the body, plus h, plus noise
    predicted = (
        Rotation.from_quat(t.attitude_quat_xyzw).apply(field.field_floor(t.floor_xy)) + t.hard_iron_body
    )
    residual = walk.mag_body - predicted
    assert np.all(np.abs(residual.mean(axis=0)) < 0.0005)
    np.testing.assert_allclose(residual.std(axis=0), 0.005, rtol=0.05)
    b_z = Rotation.from_quat(t.attitude_quat_xyzw[0]).apply([0.0, 0.0, 1.0])
    up_axis = 2 if handheld else 0
    assert abs(b_z[up_axis]) > np.cos(np.radians(35 if handheld else 8))
    assert walk.labels["route"] == route.replace(" ", "")


def test_walk_over_a_floor_with_random_persons_is_reproducible(ladder):
    floor, _ = ladder
    legs = random_floor_route(floor, np.random.default_rng(3), 3)
    a = simulate_floor_walk(floor, legs, random_person(4), 5)
    b = simulate_floor_walk(floor, legs, random_person(4), 5)
    np.testing.assert_array_equal(a.mag_body, b.mag_body)
    np.testing.assert_array_equal(a.truth.floor_xy, b.truth.floor_xy)


# --------------------------------------------------------------------------------------------------- CLI


@pytest.fixture
def magloc(monkeypatch):
    """magloc_cli.main with only the simulate subcommand registered (other packages may be in progress)."""
    import magloc_cli
    import sessions.cli

    monkeypatch.setattr(magloc_cli, "_PACKAGES", ("sessions",))
    monkeypatch.setattr(sessions.cli, "_MODULES", ("simulate_cli",))
    return magloc_cli.main


def test_cli_floor_survey_and_walks(tmp_path, magloc, capsys):
    f, w, h = tmp_path / "f.h5", tmp_path / "w.h5", tmp_path / "h.h5"
    assert (
        magloc(["simulate", "survey", "--floor", "grid", "--out", str(f), "--samples", "20", "--seed", "2"])
        == 0
    )
    out = capsys.readouterr().out
    assert "7 corridors, 300 cells of 1.495 m (448.50 m), 12 junctions" in out
    floor = load_floor(f)
    assert floor.names == ["H1", "H2", "H3", "V1", "V2", "V3", "V4"]
    argv = ["simulate", "walk", "--survey", str(f), "--out", str(w), "--route", "H1:1-20,V2:1-15,H2:20-40"]
    assert magloc([*argv, "--seed", "3"]) == 0
    assert "along H1:1-20,V2:1-15,H2:20-40 (2 junctions), person P belt" in capsys.readouterr().out
    walk = load_walk(w)
    assert (
        walk.truth is not None and walk.truth.corridor_index is not None and walk.truth.floor_xy is not None
    )
    assert set(np.unique(walk.truth.corridor_index)) == {0, 1, 4}
    assert (
        magloc(["simulate", "walk", "--survey", str(f), "--out", str(h), "--route", "random:4", "--handheld"])
        == 0
    )
    assert "(4 junctions), person P hand-held" in capsys.readouterr().out
    assert load_walk(h).labels["mounting"] == "handheld"


@pytest.mark.parametrize(
    ("command", "extra", "expected"),
    [
        (
            "walk",
            ["--route", "H1:1-20,V3:1-15"],
            "--route: route legs H1:1-20 and V3:1-15 do not meet at a junction",
        ),
        ("walk", ["--route", "random:x"], "--route: random:N needs a number of junctions"),
        ("walk", ["--route", "random:2", "--min-leg", "900"], "no route through 2 junctions"),
        ("survey", ["--floor", "grid", "--cells", "5"], "--cells is for a single corridor"),
        ("survey", ["--floor", "grid", "--rows", "0"], "--rows must be at least 1"),
        (
            "survey",
            ["--floor", "loop", "--rows", "3"],
            "--floor loop: a loop has no --rows (its sides are --row-cells and --col-cells)",
        ),
        ("survey", ["--floor", "nowhere.geojson"], "nowhere.geojson"),
        ("survey", ["--rows", "3"], "--rows needs --floor"),
        ("survey", ["--floor", "grid", "--grid-unit", "uT"], "--grid-unit needs --field-grid"),
    ],
)
def test_cli_bad_floor_options_give_one_line(tmp_path, magloc, capsys, command, extra, expected):
    f = tmp_path / "f.h5"
    if command == "survey":
        target = f
        code = magloc(["simulate", "survey", "--out", str(f), *extra])
    else:
        assert magloc(["simulate", "survey", "--floor", "grid", "--out", str(f), "--samples", "20"]) == 0
        capsys.readouterr()
        target = tmp_path / "w.h5"
        code = magloc(["simulate", "walk", "--survey", str(f), "--out", str(target), *extra])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("magloc simulate: error: ") and err.count("\n") == 1 and expected in err
    assert not target.exists()


def test_cli_handheld_on_a_single_corridor_is_refused(tmp_path, magloc, capsys):
    s = tmp_path / "s.h5"
    assert magloc(["simulate", "survey", "--out", str(s), "--cells", "10"]) == 0
    capsys.readouterr()
    code = magloc(["simulate", "walk", "--survey", str(s), "--out", str(tmp_path / "w.h5"), "--handheld"])
    err = capsys.readouterr().err
    assert code == 2 and "--handheld is for walks on a floor" in err and err.count("\n") == 1


# ---------------------------------------------------------------------------------------- the KAIST grid


@pytest.mark.skipif(not (KAIST / "floor-grid-0.5m.csv").exists(), reason="tests/data/kaist-n1-7f absent")
def test_kaist_grid_field_is_exact_at_its_points_and_continuous_between():
    grid = grid_field_from_csv(str(KAIST / "floor-grid-0.5m.csv"), unit="uT")
    raw = np.loadtxt(KAIST / "floor-grid-0.5m.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(grid.field_floor(raw[:, :2]), raw[:, 2:5], atol=1e-9)
    # halfway between two neighbours along the long corridor's row: their mean
    row = raw[np.isclose(raw[:, 1], 21.9)]
    row = row[np.argsort(row[:, 0])][:10]
    mid = 0.5 * (row[:-1, :2] + row[1:, :2])
    np.testing.assert_allclose(grid.field_floor(mid), 0.5 * (row[:-1, 2:5] + row[1:, 2:5]), atol=1e-9)
    again = floor_field_from_json(grid.to_json())
    assert isinstance(again, GridField) and again.unit == "uT"
    np.testing.assert_array_equal(again.field_floor(mid), grid.field_floor(mid))


@pytest.mark.skipif(not (KAIST / "floor-grid-0.5m.csv").exists(), reason="tests/data/kaist-n1-7f absent")
@pytest.mark.skipif(not KAIST_CORRIDORS.exists(), reason="docs/examples/kaist-n1-7f-corridors.geojson absent")
def test_walkers_on_the_real_kaist_field(tmp_path, magloc, capsys):
    f, w = tmp_path / "k.h5", tmp_path / "w.h5"
    argv = [
        "simulate",
        "survey",
        "--floor",
        str(KAIST_CORRIDORS),
        "--field-grid",
        str(KAIST / "floor-grid-0.5m.csv"),
    ]
    assert magloc([*argv, "--grid-unit", "uT", "--cell-length", "1", "--samples", "20", "--out", str(f)]) == 0
    assert (
        "6 corridors, 189 cells of 1.0 m" in capsys.readouterr().out
    )  # as import survey --floor counts them
    floor = load_floor(f)
    assert floor.unit == "uT" and len(floor.junctions) == 8
    assert (
        magloc(["simulate", "walk", "--survey", str(f), "--out", str(w), "--route", "random:3", "--handheld"])
        == 0
    )
    walk = load_walk(w)
    t = walk.truth
    assert walk.mag_unit == "uT" and t is not None
    field = floor_field_from_survey(floor)
    predicted = (
        Rotation.from_quat(t.attitude_quat_xyzw).apply(field.field_floor(t.floor_xy)) + t.hard_iron_body
    )
    # walk noise 0.005 a.u. = 0.25 uT on a uT floor
    np.testing.assert_allclose((walk.mag_body - predicted).std(axis=0), 0.25, rtol=0.05)
