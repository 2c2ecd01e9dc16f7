"""End to end over a real pty: survey the emulator's corridor, record a walk, convert it.

``record_survey_and_walk`` (and the ``emulator_recording`` fixture) produce a (survey path, walk path)
pair recorded from the emulator through the ``magloc`` commands, for tests of later stages (the
localizer): the walk's truth is the emulator's ``simulate_walk`` with the returned settings.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from recorder.emulator import EmulatorSettings, MtiEmulator
from sessions import load_survey, load_walk

ROOT = Path(__file__).resolve().parents[1]

# The real dispatcher, over the packages whose subcommands exist in this checkout.
MAGLOC = [
    sys.executable,
    "-c",
    "import importlib.util, sys, magloc_cli\n"
    "magloc_cli._PACKAGES = tuple(p for p in magloc_cli._PACKAGES if importlib.util.find_spec(p + '.cli'))\n"
    "sys.exit(magloc_cli.main())",
]


@dataclass(frozen=True)
class Recording:
    """What :func:`record_survey_and_walk` produced."""

    survey_path: Path
    walk_path: Path
    walk_h5_path: Path
    settings: EmulatorSettings
    survey_stdout: list[str]
    walk_stdout: str


def survey_emulator(
    tmp_path: Path,
    settings: EmulatorSettings,
    out: Path,
    cells: list[int],
    *,
    samples: int,
    rate: int = 2000,
    baud: int = 2_000_000,
    extra: tuple[str, ...] = (),
) -> list[str]:
    """Run ``magloc survey`` on an in-process emulator, moving its bar before each Enter."""
    emu = MtiEmulator(settings)
    path = emu.start()
    try:
        proc = subprocess.Popen(
            [
                *MAGLOC,
                "survey",
                "--port",
                path,
                "--baud",
                str(baud),
                "--rate",
                str(rate),
                "--cells",
                str(settings.cells),
                "--cell-length",
                str(settings.cell_length_m),
                "--samples",
                str(samples),
                "--out",
                str(out),
                "--mag-max-hz",
                str(rate),
                *extra,
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        assert proc.stdin is not None and proc.stdout is not None
        lines = []
        for cell in cells:
            emu.move_to_cell(cell)
            proc.stdin.write(f"{cell}\n")
            proc.stdin.flush()
            line = proc.stdout.readline()
            assert line, proc.stderr.read() if proc.stderr else ""
            lines.append(line.strip())
        proc.stdin.write("q\n")
        proc.stdin.flush()
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, err
        return lines
    finally:
        emu.stop()


def walk_emulator(settings: EmulatorSettings, out: Path, *, rate: int = 100, margin_s: float = 0.3) -> str:
    """Run ``magloc walk`` on an in-process walking emulator for the whole simulated walk."""
    emu = MtiEmulator(settings)
    duration = emu.prepare_walk()
    path = emu.start()
    try:
        done = subprocess.run(
            [
                *MAGLOC,
                "walk",
                "--port",
                path,
                "--rate",
                str(rate),
                "--out",
                str(out),
                "--duration",
                f"{duration + margin_s:.2f}",
                "--label",
                "person=emulated",
            ],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=duration + 60,
        )
        assert done.returncode == 0, done.stderr
        return done.stdout
    finally:
        emu.stop()


def record_survey_and_walk(
    tmp_path: Path,
    *,
    cells: int = 20,
    samples: int = 200,
    route: str = "1-3",
    corridor_seed: int = 11,
    person_seed: int = 5,
) -> Recording:
    """Survey all ``cells`` of the emulator's corridor, then record the walk ``route`` on it."""
    base = EmulatorSettings(cells=cells, corridor_seed=corridor_seed, carry_s=0.0, mag_max_hz=2000)
    survey_path = tmp_path / "survey.h5"
    lines = survey_emulator(tmp_path, base, survey_path, list(range(1, cells + 1)), samples=samples)
    walking = EmulatorSettings(
        cells=cells, corridor_seed=corridor_seed, walk=True, route=route, person_seed=person_seed
    )
    walk_path = tmp_path / "walk.mcap"
    stdout = walk_emulator(walking, walk_path)
    h5 = tmp_path / "walk.h5"
    done = subprocess.run(
        [*MAGLOC, "convert", str(walk_path), "--out", str(h5)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    return Recording(survey_path, walk_path, h5, walking, lines, stdout)


@pytest.fixture(scope="module")
def emulator_recording(tmp_path_factory: pytest.TempPathFactory) -> Recording:
    return record_survey_and_walk(tmp_path_factory.mktemp("recording"))


def test_survey_matches_the_simulated_field_at_the_cell_centres(emulator_recording: Recording) -> None:
    from sessions import synthetic

    survey = load_survey(emulator_recording.survey_path)
    s = emulator_recording.settings
    assert survey.n_cells == s.cells and survey.missing_cells == []
    assert np.all(survey.count == 200)
    field = synthetic.make_corridor(
        s.cells * s.cell_length_m, seed=s.corridor_seed, earth_magnitude=s.earth_magnitude
    )
    expected = field.field_nav(survey.cell_centres_m())
    # the bar's slow drift bound (0.0005 a.u.) + 5 sigma of a 200-sample mean of white noise; Float32 wire
    tol = 0.0005 + 5 * s.noise_au / np.sqrt(200) + 1e-6
    np.testing.assert_allclose(survey.signature_nav, expected, atol=tol)
    np.testing.assert_allclose(survey.std_nav, s.noise_au, rtol=0.35)
    assert survey.metadata["device_id"] == "03600A3E" and survey.metadata["samples"] == "200"
    assert len(emulator_recording.survey_stdout) == s.cells
    assert all(line.endswith(" ok") for line in emulator_recording.survey_stdout)


def test_walk_is_the_simulated_walk_sample_for_sample(emulator_recording: Recording) -> None:
    from sessions import synthetic

    s = emulator_recording.settings
    walk = load_walk(emulator_recording.walk_path)
    converted = load_walk(emulator_recording.walk_h5_path)
    np.testing.assert_array_equal(converted.mag_body, walk.mag_body)
    field = synthetic.make_corridor(
        s.cells * s.cell_length_m, seed=s.corridor_seed, earth_magnitude=s.earth_magnitude
    )
    person = synthetic.random_person(s.person_seed, f"person-{s.person_seed}")
    sim = synthetic.simulate_walk(
        field,
        person,
        route=synthetic.parse_route(s.route),
        cell_length_m=s.cell_length_m,
        rate_hz=100,
        seed=s.person_seed,
    )
    n = min(walk.n_samples, sim.n_samples)
    assert n >= sim.n_samples - 5  # the whole walk was recorded
    np.testing.assert_allclose(walk.mag_body[:n], sim.mag_body[:n], atol=1e-6)
    np.testing.assert_allclose(walk.acc_body[:n], sim.acc_body[:n], atol=1e-4)
    np.testing.assert_allclose(walk.time_s, np.arange(walk.n_samples) * 0.01, atol=1e-9)
    assert walk.gaps.shape == (0, 2)
    assert walk.labels["person"] == "emulated"
    summary = dict(line.split(None, 1) for line in emulator_recording.walk_stdout.strip().splitlines())
    assert summary["gaps"].startswith("0 ") and summary["stalls"].startswith("0 ")
