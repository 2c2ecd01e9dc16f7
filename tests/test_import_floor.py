"""``magloc import survey --floor``: corridor lines from GeoJSON, cells along each from a 2-D grid,
junctions where they meet, and the KAIST N1 7th floor (tests/data/kaist-n1-7f, MIT licence)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import magloc_cli
from sessions import load_floor
from sessions.errors import SessionError
from sessions.floor_geojson import CorridorLine, read_corridor_lines, write_corridor_lines
from sessions.importers import import_floor_csv, import_survey_csv

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "kaist-n1-7f"  # tests/data/README.md
GRID = DATA / "floor-grid-0.5m.csv"
KAIST_LINES = ROOT / "docs" / "examples" / "kaist-n1-7f-corridors.geojson"
GRID_PATH = [8.4, 21.1, 71.4, 21.1]  # the single-corridor KAIST import (localizer/experiments/kaist.py)


def _feature(name: object, coords: object, gtype: str = "LineString") -> dict[str, object]:
    props = {} if name is None else {"name": name}
    return {"type": "Feature", "properties": props, "geometry": {"type": gtype, "coordinates": coords}}


def _write(tmp_path: Path, doc: object, name: str = "c.geojson") -> Path:
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


def _lines(**named: list[list[float]]) -> list[CorridorLine]:
    return [CorridorLine(n, np.array(xy, dtype=float), {}) for n, xy in named.items()]


# -------------------------------------------------------------------------------------------- the reader


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        ('{"type": "FeatureCollection", "features": [', "is not JSON"),
        ("[1, 2]", "expected a GeoJSON FeatureCollection of LineStrings, got 'list'"),
        ({"type": "FeatureCollection", "features": []}, "has no features"),
        ({"type": "FeatureCollection", "features": [_feature("a", [0, 0], "Point")]}, "got Point"),
        (
            {"type": "FeatureCollection", "features": [_feature("a", [[[0, 0], [1, 0]]], "MultiLineString")]},
            "geometry must be a LineString, got MultiLineString",
        ),
        ({"type": "FeatureCollection", "features": [_feature(None, [[0, 0], [1, 0]])]}, 'no "name"'),
        ({"type": "FeatureCollection", "features": [_feature("  ", [[0, 0], [1, 0]])]}, 'no "name"'),
        (
            {
                "type": "FeatureCollection",
                "features": [_feature("a", [[0, 0], [1, 0]]), _feature("a", [[0, 1], [1, 1]])],
            },
            "feature 2 ('a'): the name 'a' is used by feature 1 too",
        ),
        ({"type": "FeatureCollection", "features": [_feature("a", [[0, 0]])]}, "at least 2 points, got 1"),
        ({"type": "FeatureCollection", "features": [_feature("a", [[0, 0], [0, 0]])]}, "repeats position 1"),
        ({"type": "FeatureCollection", "features": [_feature("a", [[0, 0], [1, 0, 2]])]}, "got 3 values"),
        ({"type": "FeatureCollection", "features": [_feature("a", [[0, 0], ["1", 0]])]}, "non-numeric"),
    ],
)
def test_bad_corridor_files_are_one_clear_error(tmp_path: Path, doc: object, message: str) -> None:
    path = _write(tmp_path, doc)
    with pytest.raises(SessionError, match=re.escape(message)) as err:
        read_corridor_lines(path)
    assert str(err.value).startswith(str(path)) and "\n" not in str(err.value)


def test_a_directory_is_not_a_corridor_file(tmp_path: Path) -> None:
    with pytest.raises(SessionError, match="is a directory"):
        read_corridor_lines(tmp_path)


def test_corridor_lines_round_trip(tmp_path: Path) -> None:
    lines = [CorridorLine("a", np.array([[0.0, 0.0], [10.5, 0.0], [10.5, 3.25]]), {"width_m": 2})]
    back = read_corridor_lines(write_corridor_lines(lines, tmp_path / "r.geojson"))
    assert [b.name for b in back] == ["a"] and back[0].properties == {"width_m": 2}
    np.testing.assert_array_equal(back[0].xy, lines[0].xy)
    assert back[0].length_m == pytest.approx(13.75)


# ----------------------------------------------------------------------------------- a synthetic grid


def _grid_csv(tmp_path: Path, step: float = 0.5, size: float = 20.0) -> Path:
    """A square grid 0 … size at ``step`` with a smooth field (µT) that differs in every cell."""
    v = np.arange(0.0, size + 1e-9, step)
    x, y = (a.ravel() for a in np.meshgrid(v, v))
    bx, by, bz = 20 + 3 * np.sin(x / 2) + y / 4, -5 + 2 * np.cos(y / 3) + x / 5, -40 + np.sin((x + y) / 4)
    p = tmp_path / "grid.csv"
    np.savetxt(
        p, np.column_stack([x, y, bx, by, bz]), delimiter=",", header="x,y,mag_x,mag_y,mag_z", comments=""
    )
    return p


def test_a_straight_line_along_x_gives_the_numbers_of_path(tmp_path: Path) -> None:
    grid = _grid_csv(tmp_path)
    floor, _ = import_floor_csv(grid, _lines(a=[[2.0, 5.0], [17.0, 5.0]]), unit="uT", cell_length_m=1.0)
    single, _ = import_survey_csv(grid, unit="uT", cell_length_m=1.0, path_xy=[2.0, 5.0, 17.0, 5.0])
    corridor = floor.survey(0)
    np.testing.assert_array_equal(floor.corridors[0].signature_floor, single.signature_nav)
    np.testing.assert_array_equal(corridor.signature_nav, single.signature_nav)
    np.testing.assert_array_equal(corridor.std_nav, single.std_nav)
    np.testing.assert_array_equal(corridor.count, single.count)


def test_the_grid_axes_are_the_floor_frame_and_a_line_along_minus_x_turns_them(tmp_path: Path) -> None:
    grid = _grid_csv(tmp_path)
    floor, _ = import_floor_csv(grid, _lines(back=[[17.0, 5.0], [2.0, 5.0]]), unit="uT", cell_length_m=1.0)
    single, _ = import_survey_csv(grid, unit="uT", cell_length_m=1.0, path_xy=[17.0, 5.0, 2.0, 5.0])
    np.testing.assert_array_equal(floor.corridors[0].signature_floor, single.signature_nav)  # as read
    # the corridor frame of a line along -x: x and y turned by pi
    np.testing.assert_allclose(floor.survey(0).signature_nav, single.signature_nav * [-1, -1, 1], atol=1e-12)


@pytest.mark.parametrize(
    ("lines", "expected"),
    [
        # an L: a's end is b's start
        (dict(a=[[2.0, 5.0], [12.0, 5.0]], b=[[12.0, 5.0], [12.0, 15.0]]), [((12, 5), {0: 10.0, 1: 0.0})]),
        # a T: b stops on a's middle
        (dict(a=[[2.0, 5.0], [18.0, 5.0]], b=[[10.0, 5.0], [10.0, 15.0]]), [((10, 5), {0: 8.0, 1: 0.0})]),
        # a cross
        (dict(a=[[2.0, 8.0], [18.0, 8.0]], b=[[10.0, 2.0], [10.0, 18.0]]), [((10, 8), {0: 8.0, 1: 6.0})]),
        # apart: no junction
        (dict(a=[[2.0, 5.0], [8.0, 5.0]], b=[[12.0, 5.0], [12.0, 15.0]]), []),
    ],
    ids=["L", "T", "cross", "apart"],
)
def test_junctions_where_lines_meet(tmp_path: Path, lines: dict, expected: list) -> None:
    floor, _ = import_floor_csv(_grid_csv(tmp_path), _lines(**lines), unit="uT", cell_length_m=1.0)
    got = [(j.xy, dict(j.members)) for j in floor.junctions]
    assert len(got) == len(expected)
    for (xy, members), (exy, emembers) in zip(got, expected, strict=True):
        np.testing.assert_allclose(xy, exy, atol=1e-9)
        assert members.keys() == emembers.keys()
        np.testing.assert_allclose(
            [members[k] for k in sorted(members)], [emembers[k] for k in sorted(members)]
        )


def test_a_gap_within_the_tolerance_is_a_junction(tmp_path: Path) -> None:
    lines = _lines(a=[[2.0, 5.0], [18.0, 5.0]], b=[[10.0, 5.8], [10.0, 15.0]])  # stops 0.8 m short of a
    grid = _grid_csv(tmp_path)
    assert len(import_floor_csv(grid, lines, unit="uT", cell_length_m=1.0)[0].junctions) == 1
    tight, _ = import_floor_csv(grid, lines, unit="uT", cell_length_m=1.0, junction_tolerance_m=0.5)
    assert tight.junctions == ()


def test_a_line_outside_the_grid_is_refused_naming_its_corridor(tmp_path: Path) -> None:
    lines = _lines(ok=[[2.0, 5.0], [12.0, 5.0]], wander=[[12.0, 5.0], [12.0, 25.0]])
    with pytest.raises(
        SessionError, match=r"corridor 'wander' runs outside the grid \(x 0 .. 20, y 0 .. 20\)"
    ):
        import_floor_csv(_grid_csv(tmp_path), lines, unit="uT", cell_length_m=1.0)


def test_points_on_no_corridor_and_empty_cells_are_reported(tmp_path: Path) -> None:
    grid = _grid_csv(tmp_path, step=2.0)  # points 2 m apart: 1 m cells along a line alternate empty
    floor, report = import_floor_csv(grid, _lines(a=[[0.0, 4.0], [10.0, 4.0]]), unit="uT", cell_length_m=1.0)
    assert floor.corridors[0].count.tolist() == [1, 0] * 4 + [1, 1]  # x = 10, the line's end: the last cell
    assert (
        report.count("empty_cells") == 4
        and "corridor 'a': cells 2, 4, 6, 8 have no point" in report.lines()[-2]
    )
    assert report.count("off_floor") == 121 - 6


# ---------------------------------------------------------------------------------------------- the CLI


def _cli(*argv: str) -> int:
    return magloc_cli.main(["import", "survey", *argv])


def test_cli_floor_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    grid = _grid_csv(tmp_path)
    lines = _write(
        tmp_path,
        {
            "type": "FeatureCollection",
            "features": [_feature("a", [[2, 5], [18, 5]]), _feature("b", [[10, 5], [10, 15]])],
        },
    )
    out = tmp_path / "f.h5"
    assert (
        _cli(
            str(grid),
            "--floor",
            str(lines),
            "--cell-length",
            "1",
            "--unit",
            "uT",
            "--name",
            "t",
            "--out",
            str(out),
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "corridor 'a': 16 cells, 0 missing" in text and "corridor 'b': 10 cells, 0 missing" in text
    assert "junction 1 at (10.00, 5.00): 'a' at 8.00 m, 'b' at 0.00 m" in text
    floor = load_floor(out)
    assert floor.name == "t" and floor.names == ["a", "b"] and len(floor.junctions) == 1
    assert "floor=c.geojson" in floor.metadata["importer_options"]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--path", "0,0,1,0"], "--path is for one corridor"),
        (["--corridor", "x"], "--corridor is for one corridor"),
        (["--origin", "2"], "--origin is for 1-D"),
    ],
)
def test_cli_floor_refuses_single_corridor_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    grid = _grid_csv(tmp_path)
    lines = _write(tmp_path, {"type": "FeatureCollection", "features": [_feature("a", [[2, 5], [18, 5]])]})
    code = _cli(
        str(grid),
        "--floor",
        str(lines),
        "--cell-length",
        "1",
        "--unit",
        "uT",
        "--out",
        str(tmp_path / "f.h5"),
        *extra,
    )
    err = capsys.readouterr().err
    assert code == 2 and message in err and "Traceback" not in err and not (tmp_path / "f.h5").exists()


def test_cli_junction_tolerance_needs_floor(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    grid = _grid_csv(tmp_path)
    code = _cli(
        str(grid),
        "--path",
        "2,5,18,5",
        "--junction-tolerance",
        "2",
        "--cell-length",
        "1",
        "--unit",
        "uT",
        "--out",
        str(tmp_path / "s.h5"),
    )
    assert code == 2 and "--junction-tolerance is an option of --floor" in capsys.readouterr().err


def test_cli_bad_geojson_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    grid = _grid_csv(tmp_path)
    lines = _write(tmp_path, {"type": "FeatureCollection", "features": [_feature("a", [[2, 5]])]})
    assert (
        _cli(
            str(grid),
            "--floor",
            str(lines),
            "--cell-length",
            "1",
            "--unit",
            "uT",
            "--out",
            str(tmp_path / "f.h5"),
        )
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"magloc import: error: {lines}: feature 1 ('a'): a corridor line needs at least 2 points, got 1"
    ]


# ------------------------------------------------------------------------------------ the KAIST 7th floor


needs_kaist = pytest.mark.skipif(not GRID.is_file(), reason=f"{GRID} is absent (tests/data/README.md)")


@needs_kaist
def test_kaist_floor_its_walk_corridor_is_the_single_corridor_import(tmp_path: Path) -> None:
    floor, report = import_floor_csv(GRID, read_corridor_lines(KAIST_LINES), unit="uT", cell_length_m=1.0)
    single, _ = import_survey_csv(GRID, unit="uT", cell_length_m=1.0, path_xy=GRID_PATH)
    assert floor.names == ["north", "south", "link-22", "link-38", "link-54", "link-71"]
    north = floor.survey("north")
    np.testing.assert_array_equal(north.signature_nav, single.signature_nav)
    np.testing.assert_array_equal(north.count, single.count)
    assert [c.n_cells for c in floor.corridors] == [63, 70, 14, 14, 14, 14]
    assert all((c.count > 0).all() for c in floor.corridors)  # no missing cell anywhere
    # each link meets north at its start and south at its end: eight T junctions
    assert len(floor.junctions) == 8
    for k in range(2, 6):
        ends = sorted(
            (dict(j.members)[k], min(dict(j.members))) for j in floor.junctions if k in dict(j.members)
        )
        assert [e[1] for e in ends] == [0, 1] and ends[0][0] == 0.0 and ends[1][0] == pytest.approx(13.1)
    assert report.count("off_floor") == 628 and report.count("empty_cells") == 0


@needs_kaist
def test_kaist_floor_helper_and_file(tmp_path: Path) -> None:
    from localizer.experiments.kaist import KAIST_WALK_CORRIDOR, kaist_floor, kaist_maps

    floor = kaist_floor(DATA)
    grid = kaist_maps(DATA)["grid 0.5 m"][0]
    i = floor.index(KAIST_WALK_CORRIDOR)
    assert i == 0 and floor.name == "kaist-n1-7f"
    np.testing.assert_array_equal(floor.survey(i).signature_nav, grid.signature_nav)
    out = tmp_path / "k.h5"
    argv = [
        str(GRID),
        "--floor",
        str(KAIST_LINES),
        "--cell-length",
        "1",
        "--unit",
        "uT",
        "--name",
        "kaist-n1-7f",
    ]
    assert _cli(*argv, "--out", str(out)) == 0
    back = load_floor(out)
    assert back.names == floor.names and len(back.junctions) == len(floor.junctions)
    for a, b in zip(back.corridors, floor.corridors, strict=True):
        np.testing.assert_array_equal(a.signature_floor, b.signature_floor)
        np.testing.assert_array_equal(a.polyline_xy, b.polyline_xy)
