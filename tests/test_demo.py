"""``magloc demo --fast`` end to end: emulator, recorder, localizer, summary, viewer started and stopped."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

from magloc_app.demo import FAST
from sessions import load_survey, load_walk, session_kind

ROOT = Path(__file__).resolve().parents[1]


def test_demo_fast_records_localizes_and_summarizes(tmp_path: Path) -> None:
    out = tmp_path / "recordings"
    env = dict(os.environ, MAGLOC_RECORDINGS=str(tmp_path / "not-this-one"))
    done = subprocess.run(
        [sys.executable, "-m", "magloc_cli", "demo", "--fast", "--out", str(out), "--port", "0"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=240,
    )
    assert done.returncode == 0, done.stderr
    stdout = done.stdout
    assert "virtual MTi emulator + the real recorder" in stdout
    assert "$ magloc survey --port" in stdout and "$ magloc walk --port" in stdout
    assert "start cells est/true" in stdout
    assert "magloc demo: serving http://127.0.0.1:" in stdout  # the viewer was started (and stopped)
    assert not (tmp_path / "not-this-one").exists()  # --out wins over $MAGLOC_RECORDINGS
    survey = load_survey(out / "demo-survey.h5")
    assert survey.n_cells == FAST.cells and survey.missing_cells == []
    assert np.all(survey.count == FAST.samples)
    table = stdout.split("start cells est/true", 1)[1].splitlines()[1 : 1 + len(FAST.persons)]
    for person, row in zip(FAST.persons, table, strict=True):
        assert row.startswith(person.label)
        mcap = out / f"demo-walk-{person.label}.mcap"
        h5 = out / f"demo-walk-{person.label}.h5"
        assert session_kind(mcap) == "walk" and session_kind(h5) == "walk"
        raw, walk = load_walk(mcap), load_walk(h5)
        assert walk.truth is not None and raw.truth is None
        np.testing.assert_array_equal(walk.mag_body, raw.mag_body)
        assert walk.labels["person"] == person.label and walk.labels["route"] == person.route
    located = sum(int(row.split()[2].split("/")[0]) for row in table)
    assert located >= 1  # at least one segment placed across the three short walks
    segments = sum(int(row.split()[2].split("/")[1]) for row in table)
    if located < segments:  # every '?' of the table is explained, counted by reason
        legend = [ln for ln in stdout.splitlines() if ln.startswith("? = not located: ")]
        assert len(legend) == 1
        counts = [int(n) for n in re.findall(r"(\d+) (?:too short|doubtful|with no fit)", legend[0])]
        assert sum(counts) == segments - located, legend


def test_unlocated_legend_counts_each_reason() -> None:
    from magloc_app.demo import unlocated_legend

    text = unlocated_legend(
        ["too short: 2 points < min_points 6", "g = 1.6 > gamma4 = 1.5", "no candidate fits"], 6
    )
    assert text.startswith("? = not located: 1 too short (fewer than 6 points")
    assert "1 doubtful" in text and "1 with no fit" in text
