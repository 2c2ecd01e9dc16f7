"""The bar survey of a floor without a device: a fake bar on a floor feeds ``run_floor_survey``.

Each (corridor, cell) has its own field; the bar reads it in the corridor's frame at the cell (x along the
line), so the floor frame's value is that rotated by the line's heading.  A script is a list of (what the
operator does to the bar, the line it types), as in ``tests/test_survey_protocol.py``.
"""

from __future__ import annotations

import io
import subprocess
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from recorder.survey import run_floor_survey
from sessions import SessionError, load_floor
from sessions.floor import find_junctions, rotation_z
from sessions.floor_geojson import CorridorLine, write_corridor_lines
from sessions.floor_writer import FloorSurveyWriter

ROOT = Path(__file__).resolve().parents[1]
G = 1.5
LINES = {  # A along +x, B up from A's middle, C down from A's end: 4 + 3 + 2 cells
    "A": np.array([[0.0, 0.0], [6.0, 0.0]]),
    "B": np.array([[3.0, 0.0], [3.0, 4.5]]),
    "C": np.array([[6.0, 0.0], [6.0, -3.0]]),
}
NAMES = list(LINES)
CELLS = {"A": 4, "B": 3, "C": 2}


def corridor_lines() -> list[CorridorLine]:
    return [CorridorLine(name, xy, {}) for name, xy in LINES.items()]


def floor_field(corridor: int, cell: int) -> np.ndarray:
    """The field at a cell, floor frame: unlike every other cell's (a.u.)."""
    return np.array([0.1 * cell + 0.03 * corridor, 0.3 - 0.02 * cell - 0.05 * corridor, -0.5 + 0.01 * cell])


def heading(corridor: int) -> float:
    d = np.diff(LINES[NAMES[corridor]], axis=0)[0]
    return float(np.arctan2(d[1], d[0]))


def bar_field(corridor: int, cell: int) -> np.ndarray:
    """What the bar reads there: the floor field in the corridor's frame (Rᵀ z)."""
    return rotation_z(heading(corridor)).T @ floor_field(corridor, cell)


@dataclass
class FakeFloorBar:
    corridor: int = 0
    cell: int = 1
    moving: bool = False
    port: str = "fake"
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))

    def discard_input(self) -> None:
        pass

    def read_batches(self, *, batch_s: float = 0.05) -> Iterator[object]:
        while True:
            n = 50
            mag = bar_field(self.corridor, self.cell) + 0.001 * self.rng.standard_normal((n, 3))
            shake = 1.0 if self.moving else 0.01
            acc = np.array([0.0, 0.0, 9.81]) + shake * self.rng.standard_normal((n, 3))
            gyr = (0.3 if self.moving else 0.001) * self.rng.standard_normal((n, 3))
            self.moving = False
            yield _Batch(n, mag, acc, gyr)


@dataclass
class _Batch:
    n: int
    mag: np.ndarray
    acc: np.ndarray
    gyr: np.ndarray


class ScriptedInput(io.StringIO):
    def __init__(self, steps: list[tuple[Callable[[], None], str]]) -> None:
        super().__init__()
        self.steps = list(steps)

    def readline(self, size: int | None = -1) -> str:  # type: ignore[override]
        if not self.steps:
            return ""
        action, line = self.steps.pop(0)
        action()
        return line + "\n"


def place_at(name: str, cell: int, *, moving: bool = False) -> Callable[[FakeFloorBar], None]:
    def act(bar: FakeFloorBar) -> None:
        bar.corridor, bar.cell, bar.moving = NAMES.index(name), cell, moving

    return act


def stays(bar: FakeFloorBar) -> None:
    bar.moving = False


def survey(path: Path, steps, *, interactive: bool = False) -> tuple[list[str], str]:
    bar = FakeFloorBar()
    bound = [(lambda a=a: a(bar), line) for a, line in steps]
    out, err = io.StringIO(), io.StringIO()
    with FloorSurveyWriter(path, name="test floor", cell_length_m=G, lines=corridor_lines()) as writer:
        run_floor_survey(
            bar,  # type: ignore[arg-type]
            writer,
            n_samples=100,
            input=ScriptedInput(bound),
            output=out,
            err=err,
            interactive=interactive,
        )
    return out.getvalue().splitlines(), err.getvalue()


def stored_places(path: Path) -> list[tuple[str, int]]:
    """Every stored cell, checked to hold its own place's field (floor frame)."""
    floor = load_floor(path)
    stored = []
    for i, c in enumerate(floor.corridors):
        for cell in np.flatnonzero(c.count > 0) + 1:
            np.testing.assert_allclose(
                c.signature_floor[cell - 1], floor_field(i, int(cell)), atol=0.002, err_msg=f"{c.name} {cell}"
            )
            stored.append((c.name, int(cell)))
    return stored


def every_place() -> list[tuple[str, int]]:
    return [(name, cell) for name in NAMES for cell in range(1, CELLS[name] + 1)]


def test_a_floor_is_surveyed_corridor_by_corridor_into_the_floor_frame(tmp_path: Path) -> None:
    path = tmp_path / "floor.h5"
    lines, err = survey(path, [(place_at(n, c), "") for n, c in every_place()])
    assert [line.split(" mean ")[0] for line in lines] == [
        f"corridor {n} cell {c}/{CELLS[n]}" for n, c in every_place()
    ]
    assert all(line.endswith(" ok") for line in lines)
    assert stored_places(path) == every_place()  # B and C turned from their frames into the floor's
    floor = load_floor(path)
    assert floor.name == "test floor" and floor.cell_length_m == G
    assert [c.n_cells for c in floor.corridors] == list(CELLS.values())
    want = find_junctions(list(LINES.values()))
    assert [(j.xy, j.members) for j in floor.junctions] == [(j.xy, j.members) for j in want]
    assert "survey: corridor B: 3 cells of 1.5 m from (3.00, 0.00) to (3.00, 4.50) m, 3 missing" in err
    assert err.strip().splitlines()[-1] == "survey: 9 cell(s) recorded this run, 9/9 done"


def test_the_interactive_prompt_names_corridor_and_cell(tmp_path: Path) -> None:
    steps = [(place_at("A", c), "") for c in range(1, 5)] + [(place_at("B", 1), "")]
    _, err = survey(tmp_path / "floor.h5", steps, interactive=True)
    assert "corridor A, cell 1 of 4 (centre 0.750 m along A, at x 0.75 y 0.00 m): place the bar" in err
    assert "corridor B, cell 1 of 3 (centre 0.750 m along B, at x 3.00 y 0.75 m): place the bar" in err
    assert "corridor B, cell 2 of 3" in err  # proposed next, then the input ended


def test_a_rejected_cell_is_measured_again_at_its_own_place_and_nothing_else_is_taken(tmp_path: Path) -> None:
    steps = [
        (place_at("A", 1, moving=True), ""),  # rejected: the bar still moves
        (place_at("A", 2), ""),  # Enter after a rejected cell: refused
        (place_at("B", 1), "B 1"),  # another cell: refused
        (place_at("A", 1), "r"),  # the pending cell at its place
        (place_at("A", 2), "A 2"),
        (place_at("B", 1), "b 1"),  # names are matched without case when unambiguous
        (stays, "X 1"),
        (stays, "B 9"),
    ]
    lines, _ = survey(tmp_path / "floor.h5", steps)
    assert len(lines) == len(steps)  # one answer per line
    assert lines[0].startswith("corridor A cell 1/4 mean ") and "rejected: sensor moved" in lines[0]
    assert "measure corridor A cell 1 again: r or A 1 with the bar there, s skips it" in lines[0]
    assert (
        lines[1]
        == lines[2]
        == (
            "refused: corridor A cell 1/4 was not stored; measure corridor A cell 1 again: r or A 1 with the "
            "bar there, s skips it"
        )
    )
    assert lines[3].startswith("corridor A cell 1/4 ") and lines[3].endswith(" ok")
    assert lines[4].startswith("corridor A cell 2/4 ") and lines[5].startswith("corridor B cell 1/3 ")
    assert lines[6] == "refused: no corridor 'X' on this floor (A, B, C)"
    assert lines[7] == "refused: cell 9 is outside 1..3 of corridor B"
    assert stored_places(tmp_path / "floor.h5") == [("A", 1), ("A", 2), ("B", 1)]


def test_a_skipped_cell_is_named_by_corridor_and_the_gaps_are_listed_per_corridor(tmp_path: Path) -> None:
    steps = [(place_at("A", 1), ""), (stays, "s"), (place_at("A", 3), ""), (stays, "C 2")]
    lines, err = survey(tmp_path / "floor.h5", steps)
    assert lines[1] == "corridor A cell 2/4 skipped"
    assert lines[2].startswith("corridor A cell 3/4 ") and lines[3].startswith("corridor C cell 2/2 ")
    assert err.strip().splitlines()[-1] == (
        "survey: 3 cell(s) recorded this run, 3/9 done, missing: A 2,4; B 1-3; C 1"
    )


def test_a_resumed_floor_continues_at_the_first_missing_cell_of_the_first_unfinished_corridor(
    tmp_path: Path,
) -> None:
    path = tmp_path / "floor.h5"
    first = [(place_at("A", c), "") for c in range(1, 5)] + [
        (place_at("B", 1), ""),
        (place_at("C", 1), "C 1"),
    ]
    survey(path, first)
    lines, err = survey(path, [(place_at("B", 2), ""), (place_at("B", 3), ""), (place_at("C", 2), "")])
    assert [line.split(" mean ")[0] for line in lines] == [
        "corridor B cell 2/3",
        "corridor B cell 3/3",
        "corridor C cell 2/2",
    ]
    assert stored_places(path) == every_place()
    assert err.strip().splitlines()[-1] == "survey: 3 cell(s) recorded this run, 9/9 done"


def test_a_floor_survey_with_another_layout_is_refused_on_resume(tmp_path: Path) -> None:
    path = tmp_path / "floor.h5"
    survey(path, [(place_at("A", 1), "")])
    moved = [CorridorLine("A", LINES["A"], {}), CorridorLine("B", LINES["B"] + [0.5, 0.0], {})]
    with pytest.raises(SessionError) as info:
        FloorSurveyWriter(path, name="test floor", cell_length_m=G, lines=moved)
    assert str(info.value) == (
        f"{path}: holds a floor of 3 corridor(s) A (4), B (3), C (2) of 1.5 m cells; cannot resume it as "
        "2 corridor(s) A (4), B (3) of 1.5 m cells"
    )
    with pytest.raises(SessionError, match="same names, other lines"):
        lines = corridor_lines()
        lines[1] = CorridorLine("B", LINES["B"] + [0.5, 0.0], {})
        FloorSurveyWriter(path, name="test floor", cell_length_m=G, lines=lines)
    with pytest.raises(SessionError, match="of 1 m cells"):
        FloorSurveyWriter(path, name="test floor", cell_length_m=1.0, lines=corridor_lines())
    assert stored_places(path) == [("A", 1)]  # the file is untouched


def test_the_cli_refuses_another_layout_in_one_line_before_opening_the_port(tmp_path: Path) -> None:
    path = tmp_path / "floor.h5"
    survey(path, [(place_at("A", 1), "")])
    other = tmp_path / "other.geojson"
    write_corridor_lines(corridor_lines()[:2], other)
    done = subprocess.run(
        [sys.executable, "-m", "magloc_cli", "survey", "--floor", str(other), "--port", "/dev/no-such-mti"]
        + ["--cell-length", str(G), "--out", str(path)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"magloc survey: error: {path}: holds a floor of 3 corridor(s) A (4), B (3), C (2) of 1.5 m cells; "
        "cannot resume it as 2 corridor(s) A (4), B (3) of 1.5 m cells"
    ]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--cells", "4"], "--cells is for one corridor"),
        (["--corridor", "A"], "--corridor is for one corridor"),
    ],
)
def test_single_corridor_options_with_floor_are_refused(
    tmp_path: Path, extra: list[str], message: str
) -> None:
    lines = tmp_path / "c.geojson"
    write_corridor_lines(corridor_lines(), lines)
    done = subprocess.run(
        [sys.executable, "-m", "magloc_cli", "survey", "--floor", str(lines), "--port", "/dev/no-such-mti"]
        + ["--cell-length", str(G), "--out", str(tmp_path / "f.h5"), *extra],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert done.returncode == 2 and message in done.stderr and len(done.stderr.strip().splitlines()) == 1
