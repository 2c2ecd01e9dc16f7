"""End to end over a real pseudo-terminal: the recorder surveys the emulator's corridor and records a walk,
then ``magloc localize`` finds the right cells (issue: the recorder's end-to-end test)."""

from __future__ import annotations

import json
import subprocess

import pytest
from test_record_e2e import MAGLOC, ROOT, record_survey_and_walk


@pytest.fixture(scope="module")
def walked_corridor(tmp_path_factory: pytest.TempPathFactory):
    # 20 cells of 1.495 m walked 1 -> 20 (29.9 m): about 25 s of real-time streaming at 100 Hz.
    return record_survey_and_walk(tmp_path_factory.mktemp("walked"), cells=20, samples=200, route="1-20")


@pytest.mark.parametrize("walk_attr", ["walk_path", "walk_h5_path"])
def test_localize_finds_the_right_cells(walked_corridor, walk_attr: str) -> None:
    walk = getattr(walked_corridor, walk_attr)
    done = subprocess.run(
        [
            *MAGLOC,
            "localize",
            "--survey",
            str(walked_corridor.survey_path),
            str(walk),
            "--json",
            "--segment-length",
            "12",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    located = [s for s in result["segments"] if s["located"]]
    assert len(located) >= 2, result["segments"]
    assert all(s["direction"] == "right" for s in located)
    first = result["segments"][0]
    if first["located"]:
        assert first["start_cell"] <= 2
    # The walk went from the edge of cell 1 to the end of cell 20; the fixes must progress along it and
    # agree with the distance walked before them (within 2 cells).
    cum = 0.0
    for s in result["segments"]:
        if s["located"]:
            expected_cell = int(cum / 1.495) + 1
            assert abs(s["start_cell"] - expected_cell) <= 2, (s, expected_cell)
        cum += s["distance_m"]
    assert abs(result["total_distance_m"] - 20 * 1.495) < 0.05 * 20 * 1.495
