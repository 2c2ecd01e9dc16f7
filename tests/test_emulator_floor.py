"""The emulator on a floor world (``emulate --floor``): the bar on the floor's corridors, the walker along a
floor route, and the floor walk recorded through ``magloc walk``."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from recorder.emulator import EmulatorError, EmulatorSettings, MtiEmulator
from recorder.emulator_world import World
from sessions import SessionError, load_walk, save_floor
from sessions.floor import rotation_z
from sessions.sim.floor_field import make_floor_field
from sessions.sim.floor_layouts import LayoutLines, simulate_floor_survey
from tests.test_record_e2e import MAGLOC, ROOT, walk_emulator
from tests.test_survey_floor_e2e import LINES

G = 1.5
ROUTE = "A:1-2,B:1-3"  # along A to its junction with B, turn left, up B


@pytest.fixture(scope="module")
def world_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    arrays = tuple(LINES.values())
    floor = simulate_floor_survey(
        make_floor_field(arrays, seed=5), LayoutLines(tuple(LINES), arrays, "test"), cell_length_m=G, seed=1
    )
    path = tmp_path_factory.mktemp("floor-world") / "world.h5"
    save_floor(floor, path)
    return path


def test_the_bar_reads_the_floor_field_in_its_corridors_frame(world_path: Path) -> None:
    world = World(EmulatorSettings(floor_path=str(world_path), carry_s=0.0, noise_au=1e-9, seed=1))
    world.move_to_x(2.25, 100.0, world.corridor_index("B"))  # cell 2 of B, which runs along +y
    _, _, mag = world.samples(50, 100.0)
    z_floor = world.field.field_floor(np.array([[3.0, 2.25]]))[0]
    np.testing.assert_allclose(mag.mean(axis=0), rotation_z(np.pi / 2).T @ z_floor, atol=1e-3)
    assert abs(mag.mean(axis=0)[0] - z_floor[1]) < 1e-3  # the bar's x is the floor's y on B


def test_the_control_names_a_corridor_and_bad_names_are_one_line(world_path: Path, tmp_path: Path) -> None:
    emu = MtiEmulator(EmulatorSettings(floor_path=str(world_path), carry_s=0.0))
    emu._apply_control("cell C 2")
    assert emu.bar_corridor == "C" and emu.bar_x_m == pytest.approx(2.25)
    emu._apply_control("cell 1")  # a bare cell: on the corridor the bar is on
    assert emu.bar_corridor == "C" and emu.bar_x_m == pytest.approx(0.75)
    with pytest.raises(EmulatorError, match=r"no corridor 'D' on floor 'simulated floor' \(it has A, B, C\)"):
        emu.move_to_cell(1, "D")
    with pytest.raises(EmulatorError, match="cell 4 is outside 1..3 of corridor 'B'"):
        emu.move_to_cell(4, "B")


def test_emulating_a_floor_that_was_not_simulated_is_one_line(tmp_path: Path) -> None:
    from sessions import Corridor, Floor

    plain = Floor("real", G, (Corridor("A", LINES["A"], np.zeros((4, 3)), np.zeros((4, 3)), np.ones(4)),))
    save_floor(plain, tmp_path / "real.h5")
    with pytest.raises(SessionError, match="was not made by the simulator"):
        World(EmulatorSettings(floor_path=str(tmp_path / "real.h5")))
    done = subprocess.run(
        [*MAGLOC, "emulate", "--floor", str(tmp_path / "real.h5")],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "was not made by the simulator" in done.stderr


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--cells", "10"], "--cells is for the single corridor"),
        (["--walk"], "--route: a walk on a --floor needs a floor route"),
        (["--walk", "--route", "B:1-3,C:1-2"], "do not meet at a junction"),
    ],
)
def test_bad_floor_options_are_one_line(world_path: Path, extra: list[str], message: str) -> None:
    done = subprocess.run(
        [*MAGLOC, "emulate", "--floor", str(world_path), *extra],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and message in done.stderr, done.stderr


def test_a_floor_walk_recorded_from_the_emulator_has_the_routes_field(
    world_path: Path, tmp_path: Path
) -> None:
    settings = EmulatorSettings(floor_path=str(world_path), walk=True, route=ROUTE, person_seed=2)
    out = tmp_path / "walk.mcap"
    walk_emulator(settings, out)
    recorded = load_walk(out)
    sim = MtiEmulator(settings)
    sim.prepare_walk()
    truth = sim.walk.truth
    # the walk went along A, then B (the route's corridors in order) ...
    corridors = truth.corridor_index[np.r_[True, np.diff(truth.corridor_index) != 0]]
    assert corridors.tolist() == [0, 1]
    # ... and the field the MTi reported is the floor's field where the truth puts the walker, seen
    # through the truth's attitude, plus its hard iron (within 6 sigma of the 0.005 a.u. noise)
    n = min(recorded.n_samples, sim.walk.n_samples)
    assert n >= sim.walk.n_samples - 5  # the whole walk was recorded
    at = np.searchsorted(sim.walk.time_s, truth.time_s)
    keep = at < n
    z_floor = sim.field.field_floor(truth.floor_xy[keep])
    expected = Rotation.from_quat(truth.attitude_quat_xyzw[keep]).apply(z_floor) + truth.hard_iron_body
    np.testing.assert_allclose(recorded.mag_body[at[keep]], expected, atol=6 * 0.005 + 1e-6)
    np.testing.assert_allclose(recorded.mag_body[:n], sim.walk.mag_body[:n], atol=1e-6)  # sample for sample


def test_the_emulate_command_names_the_floor_and_the_walk(world_path: Path) -> None:
    proc = subprocess.Popen(
        [*MAGLOC, "emulate", "--floor", str(world_path), "--walk", "--route", ROUTE],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        assert proc.stdout is not None and proc.stdout.readline().startswith("/dev/")
        time.sleep(0.2)
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=30)
    lines = err.strip().splitlines()
    assert lines[0] == (
        f"emulate: floor 'simulated floor' from {world_path}: 3 corridors (cells: A 4, B 3, C 2) of 1.5 m; "
        "the bar stands at corridor A cell 1"
    )
    assert lines[1].startswith("emulate: the walker walks ") and "(route A:1-2,B:1-3)" in lines[1]
