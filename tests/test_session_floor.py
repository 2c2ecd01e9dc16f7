"""``magloc session info`` and ``session check`` on a floor survey (format version 2)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from sessions import Corridor, Floor, save_floor

CLI = [sys.executable, "-c", "import sys, magloc_cli; sys.exit(magloc_cli.main())"]


def _floor(tmp_path: Path) -> Path:
    rng = np.random.default_rng(1)
    a = Corridor(
        "A", np.array([[0.0, 0.0], [10.0, 0.0]]), rng.normal(size=(10, 3)), np.zeros((10, 3)), np.ones(10)
    )
    count = np.ones(6)
    count[2] = 0
    b = Corridor("B", np.array([[10.0, 0.0], [10.0, 6.0]]), rng.normal(size=(6, 3)), np.zeros((6, 3)), count)
    path = tmp_path / "floor.h5"
    save_floor(Floor("two", 1.0, (a, b)).with_junctions(), path)
    return path


def test_info_lists_corridors_and_junctions(tmp_path: Path) -> None:
    path = _floor(tmp_path)
    out = subprocess.run([*CLI, "session", "info", "--json", str(path)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout)
    assert info["kind"] == "floor survey" and info["n_cells"] == 16
    assert [(c["name"], c["n_cells"], c["missing_cells"]) for c in info["corridors"]] == [
        ("A", 10, []),
        ("B", 6, [3]),
    ]
    assert info["junctions"] == [
        {"xy": [10.0, 0.0], "corridors": [{"name": "A", "at_m": 10.0}, {"name": "B", "at_m": 0.0}]}
    ]
    text = subprocess.run([*CLI, "session", "info", str(path)], capture_output=True, text=True)
    assert "B: 6 cells, line 6 m, missing cells [3]" in text.stdout


def test_check_reads_a_floor_and_finds_its_damage(tmp_path: Path) -> None:
    path = _floor(tmp_path)
    ok = subprocess.run([*CLI, "session", "check", str(path)], capture_output=True, text=True)
    assert ok.returncode == 0 and "reads as a magloc survey" in ok.stdout
    import h5py

    with h5py.File(path, "r+") as f:  # a corridor's line made to repeat a vertex: valid HDF5, bad floor
        f["corridors/001/polyline_xy"][1] = f["corridors/001/polyline_xy"][0]
    bad = subprocess.run([*CLI, "session", "check", str(path)], capture_output=True, text=True)
    assert bad.returncode != 0 and "DAMAGED" in bad.stdout
