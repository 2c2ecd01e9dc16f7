"""End to end over a real pty: ``magloc survey --floor`` of an emulated floor (``emulate --floor``).

The emulator's world is a simulated floor survey of three short corridors; the test moves its bar to each
(corridor, cell) before typing the line, as an operator would.  The file written must be a floor whose
every stored cell is the emulator's field at that cell, in the floor frame — also after the survey was
killed mid-way and resumed.
"""

from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest

from recorder.emulator import EmulatorSettings, MtiEmulator
from sessions import load_floor, save_floor
from sessions.floor import find_junctions
from sessions.floor_geojson import CorridorLine, write_corridor_lines
from sessions.sim.floor_field import make_floor_field
from sessions.sim.floor_layouts import LayoutLines, simulate_floor_survey
from tests.test_record_e2e import MAGLOC, ROOT

G = 1.5
LINES = {
    "A": np.array([[0.0, 0.0], [6.0, 0.0]]),
    "B": np.array([[3.0, 0.0], [3.0, 4.5]]),
    "C": np.array([[6.0, 0.0], [6.0, -3.0]]),
}
PLACES = [(name, cell) for name, n in (("A", 4), ("B", 3), ("C", 2)) for cell in range(1, n + 1)]
SAMPLES = 100
NOISE = 0.004
# the bar's slow drift bound (0.0005 a.u.) + 5 sigma of a 100-sample mean of white noise; Float32 wire
TOL = 0.0005 + 5 * NOISE / np.sqrt(SAMPLES) + 1e-6


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(the emulator's simulated floor survey, the corridors' GeoJSON)."""
    base = tmp_path_factory.mktemp("floor-world")
    arrays = tuple(LINES.values())
    field = make_floor_field(arrays, seed=5)
    floor = simulate_floor_survey(field, LayoutLines(tuple(LINES), arrays, "test"), cell_length_m=G, seed=1)
    save_floor(floor, base / "world.h5")
    write_corridor_lines([CorridorLine(n, xy, {}) for n, xy in LINES.items()], base / "corridors.geojson")
    return base / "world.h5", base / "corridors.geojson"


def start_survey(port: str, lines: Path, out: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [*MAGLOC, "survey", "--floor", str(lines), "--port", port, "--baud", "2000000", "--rate", "2000"]
        + ["--mag-max-hz", "2000", "--cell-length", str(G), "--samples", str(SAMPLES), "--out", str(out)]
        + list(extra),
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )


def measure(emu: MtiEmulator, proc: subprocess.Popen[str], place: tuple[str, int], line: str) -> str:
    """Carry the bar to ``place``, type ``line``, return the answer."""
    assert proc.stdin is not None and proc.stdout is not None
    emu.move_to_cell(place[1], place[0])
    proc.stdin.write(line + "\n")
    proc.stdin.flush()
    answer = proc.stdout.readline()
    assert answer, proc.stderr.read() if proc.stderr else ""
    return answer.strip()


def labels(places: list[tuple[str, int]]) -> list[str]:
    cells = {"A": 4, "B": 3, "C": 2}
    return [f"corridor {n} cell {c}/{cells[n]}" for n, c in places]


def emulator(world_path: Path) -> MtiEmulator:
    return MtiEmulator(EmulatorSettings(floor_path=str(world_path), carry_s=0.0, mag_max_hz=2000, seed=3))


def assert_every_stored_cell_is_its_own(out: Path, emu: MtiEmulator) -> list[tuple[str, int]]:
    floor = load_floor(out)
    stored = []
    for c in floor.corridors:
        expected = emu.field.field_floor(c.xy_at(c.cell_centres_s(G)))
        for cell in np.flatnonzero(c.count > 0) + 1:
            np.testing.assert_allclose(
                c.signature_floor[cell - 1], expected[cell - 1], atol=TOL, err_msg=f"{c.name} {cell}"
            )
            stored.append((c.name, int(cell)))
    return stored


def test_the_cells_differ_more_than_the_tolerance(world: tuple[Path, Path]) -> None:
    # otherwise "every stored cell is its own" could not tell a cell stored at another's place
    emu = emulator(world[0])
    z = np.concatenate(
        [emu.field.field_floor(xy[:-1] + 0.5 * G * np.diff(xy, axis=0)) for xy in LINES.values()]
    )
    gaps = np.abs(z[:, None, :] - z[None, :, :]).max(axis=2)
    assert np.min(gaps[~np.eye(len(z), dtype=bool)]) > 2 * TOL


def test_a_floor_survey_over_the_emulator(world: tuple[Path, Path], tmp_path: Path) -> None:
    out = tmp_path / "floor.h5"
    emu = emulator(world[0])
    port = emu.start()
    try:
        proc = start_survey(port, world[1], out)
        answers = [measure(emu, proc, place, "") for place in PLACES]  # Enter: the proposed cell
        proc.stdin.write("q\n")  # type: ignore[union-attr]
        proc.stdin.flush()  # type: ignore[union-attr]
        _, err = proc.communicate(timeout=60)
    finally:
        emu.stop()
    assert proc.returncode == 0, err
    assert [a.split(" mean ")[0] for a in answers] == labels(PLACES)
    assert all(a.endswith(" ok") for a in answers), answers
    assert assert_every_stored_cell_is_its_own(out, emu) == PLACES
    floor = load_floor(out)
    assert floor.name == "corridors" and floor.metadata["source"] == "magloc survey"
    assert np.all(np.concatenate([c.count for c in floor.corridors]) == SAMPLES)
    assert [j.members for j in floor.junctions] == [j.members for j in find_junctions(list(LINES.values()))]
    assert err.strip().splitlines()[-2:] == [
        "survey: junction 1 at (3.00, 0.00): 'A' at 3.00 m, 'B' at 0.00 m",
        "survey: junction 2 at (6.00, 0.00): 'A' at 6.00 m, 'C' at 0.00 m",
    ]


def test_a_floor_survey_killed_mid_way_resumes_where_it_was_cut(
    world: tuple[Path, Path], tmp_path: Path
) -> None:
    out = tmp_path / "floor.h5"
    emu = emulator(world[0])
    port = emu.start()
    try:
        proc = start_survey(port, world[1], out)
        for place in PLACES[:5]:  # all of A, B 1
            assert measure(emu, proc, place, "").endswith(" ok")
        emu.move_to_cell(2, "B")
        proc.stdin.write("\n")  # type: ignore[union-attr]
        proc.stdin.flush()  # type: ignore[union-attr]
        os.kill(proc.pid, signal.SIGKILL)  # while cell B 2 is measured (or just after)
        proc.wait(timeout=30)
    finally:
        emu.stop()
    cut = assert_every_stored_cell_is_its_own(out, emu)
    assert cut in (PLACES[:5], PLACES[:6])
    # the same command again, on a device powered up again: it goes on at the first missing cell
    emu = emulator(world[0])
    port = emu.start()
    try:
        proc = start_survey(port, world[1], out)
        rest = PLACES[len(cut) :]
        answers = [measure(emu, proc, place, "") for place in rest]
        proc.stdin.write("q\n")  # type: ignore[union-attr]
        proc.stdin.flush()  # type: ignore[union-attr]
        _, err = proc.communicate(timeout=60)
    finally:
        emu.stop()
    assert proc.returncode == 0, err
    assert [a.split(" mean ")[0] for a in answers] == labels(rest)
    assert f"corridors, {len(cut)}/9 cells done" in err
    assert assert_every_stored_cell_is_its_own(out, emu) == PLACES


def test_a_floor_survey_ending_with_gaps_names_them_per_corridor(
    world: tuple[Path, Path], tmp_path: Path
) -> None:
    out = tmp_path / "floor.h5"
    emu = emulator(world[0])
    port = emu.start()
    try:
        proc = start_survey(port, world[1], out)
        assert measure(emu, proc, ("B", 2), "B 2").startswith("corridor B cell 2/3 ")
        _, err = proc.communicate("q\n", timeout=60)
    finally:
        emu.stop()
    assert proc.returncode == 2
    assert err.strip().splitlines()[-1] == (
        "magloc survey: error: 8 of 9 cells missing (A 1-4; B 1,3; C 1-2); the 1 recorded are kept in "
        f"{out}: run again with the same --out to measure the rest (or --allow-gaps to accept the gaps)"
    )
    assert assert_every_stored_cell_is_its_own(out, emu) == [("B", 2)]
