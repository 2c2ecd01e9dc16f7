"""Importers on the real KAIST N1 7th-floor data (MIT licence; the copy in tests/data/kaist-n1-7f)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import magloc_cli
import sessions.cli
from sessions import Walk, load_survey, load_walk
from sessions.importers import ImportReport, import_survey_csv, import_walk_android

DATA = Path(__file__).resolve().parent / "data" / "kaist-n1-7f"  # tests/data/README.md

GRID_PATH = [8.4, 21.1, 71.4, 21.1]
MAP_PATH = [8.05, 20.65, 71.05, 20.65]
G = 9.80665


def _rows(name: str) -> np.ndarray:
    return np.loadtxt(DATA / name, delimiter=",", skiprows=1, ndmin=2)


def test_grid_corridor_cells() -> None:
    survey, report = import_survey_csv(
        DATA / "floor-grid-0.5m.csv", unit="uT", cell_length_m=1.0, path_xy=GRID_PATH
    )
    raw = _rows("floor-grid-0.5m.csv")
    assert survey.metadata["rows_read"] == str(raw.shape[0]) == "1043"
    assert survey.metadata["rows_skipped"] == "0"
    assert survey.n_cells == 63 and survey.unit == "uT"
    # Oracle: the row y = 21.1, x in [8.4 + m - 1, 8.4 + m) per cell; x = 71.4 (the path's end) in cell 63.
    row = raw[np.isclose(raw[:, 1], 21.1)]
    cell = np.minimum(np.floor(row[:, 0] - 8.4 + 1e-9).astype(int), 62)
    expected = np.array([row[cell == m, 2:].mean(axis=0) for m in range(63)])
    np.testing.assert_allclose(survey.signature_nav, expected, rtol=1e-12)
    assert survey.count.tolist() == [2] * 62 + [3]
    assert report.count("off_path") == raw.shape[0] - row.shape[0]
    # |B| of the corridor cells: close to the whole grid's 48.7 µT (the file's own mean).
    whole = np.linalg.norm(raw[:, 2:], axis=1).mean()
    corridor = np.linalg.norm(survey.signature_nav, axis=1).mean()
    assert abs(corridor - whole) < 0.1 * whole
    assert 40 < corridor < 55


def test_map_2017_one_point_per_cell() -> None:
    survey, report = import_survey_csv(
        DATA / "corridor-map-1m-2017.csv", unit="uT", cell_length_m=1.0, path_xy=MAP_PATH
    )
    raw = _rows("corridor-map-1m-2017.csv")
    assert raw.shape[0] == 63 and survey.n_cells == 63
    assert survey.count.tolist() == [1] * 63
    np.testing.assert_allclose(survey.signature_nav, raw[:, 2:], rtol=1e-12)  # in file order = along x
    np.testing.assert_allclose(survey.std_nav, 0.0)
    assert 20 < np.linalg.norm(survey.signature_nav, axis=1).mean() < 30  # about half the grid's field
    assert report.issues == []


def _timestamp_window_s(folder: Path) -> float:
    marks = np.loadtxt(folder / "Timestamp.csv", skiprows=1)
    return float(marks[-1] - marks[0]) / 1e3


@pytest.mark.parametrize(
    ("name", "start_at", "end_at"), [("walk-190107-east", 0.6, 62.3), ("walk-190107-west", 62.3, 0.6)]
)
def test_walks_alignment(name: str, start_at: float, end_at: float) -> None:
    folder = DATA / name
    walk, report = import_walk_android(folder, unit="uT", start_at=start_at, end_at=end_at)
    raw_acc = _rows(f"{name}/Accelerometer.csv")
    assert walk.n_samples <= raw_acc.shape[0]
    assert raw_acc.shape[0] - walk.n_samples == _trimmed(report, "accelerometer")
    assert np.all(np.diff(walk.time_s) > 0) and walk.time_s[0] == 0.0
    assert 45 < walk.sample_rate_hz < 55
    assert abs(walk.duration_s - _timestamp_window_s(folder)) < 1.0
    assert walk.gyr_body is not None and walk.mag_unit == "uT"
    assert walk.start_time.startswith("2019-01-07T")
    # At rest at the start: |acc| ≈ g; the magnetometer's |B| plausible for the earth field indoors.
    rest = walk.time_s < 0.5
    assert abs(np.linalg.norm(walk.acc_body[rest], axis=1).mean() - G) < 0.5
    mag_norm = np.median(np.linalg.norm(walk.mag_body, axis=1))
    assert 25 < mag_norm < 80
    truth = walk.truth
    assert truth is not None and truth.kind == "endpoints"
    assert truth.time_s is not None and truth.position_m is not None
    np.testing.assert_allclose(truth.time_s, np.array([0.0, walk.duration_s]))
    np.testing.assert_allclose(truth.position_m, np.array([start_at, end_at]))


def _trimmed(report: ImportReport, stream: str) -> int:
    return sum(i.count for i in report.issues if i.kind == "trimmed" and i.details.startswith(stream))


def _best_lag_s(walk: Walk, max_lag_s: float = 1.5) -> float:
    """The lag that best lines up step-rate wiggles of |acc| with the gyroscope (positive: gyro later)."""
    dt = 1.0 / walk.sample_rate_hz
    t = np.arange(walk.time_s[0] + 1, walk.time_s[-1] - 1, dt)
    acc = np.interp(t, walk.time_s, np.linalg.norm(walk.acc_body, axis=1))

    def highpass(x: np.ndarray) -> np.ndarray:
        return x - np.convolve(x, np.ones(25) / 25, mode="same")

    acc = highpass(acc)
    assert walk.gyr_body is not None
    best = (-1.0, 0.0)
    for lag in np.arange(-max_lag_s, max_lag_s + dt / 2, dt):
        for k in range(3):
            gyr = highpass(np.interp(t + lag, walk.time_s, walk.gyr_body[:, k]))
            c = abs(float(np.corrcoef(acc, gyr)[0, 1]))
            best = max(best, (c, float(lag)))
    return best[1]


def test_west_walk_accelerometer_clock_is_realigned() -> None:
    """The west walk's accelerometer timeNanos run ~1.03 s off the gyroscope's; after import they agree."""
    walk, report = import_walk_android(DATA / "walk-190107-west", unit="uT")
    offsets = [i for i in report.issues if i.kind == "clock_offset"]
    assert len(offsets) == 2 and all("+10" in i.details for i in offsets)
    east, east_report = import_walk_android(DATA / "walk-190107-east", unit="uT")
    assert "clock_offset" not in east_report.kinds()
    # Searching +-1.5 s, |acc| and the gyroscope line up within a few samples in both walks (on the raw
    # timeNanos the west walk's best lag is about -1.1 s).
    assert abs(_best_lag_s(walk)) < 0.15
    assert abs(_best_lag_s(east)) < 0.15


def test_cli_kaist_examples(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(magloc_cli, "_PACKAGES", ("sessions",))
    monkeypatch.setattr(sessions.cli, "_MODULES", ("import_cli", "session_cli"))
    grid, old, walk = tmp_path / "s.h5", tmp_path / "s17.h5", tmp_path / "w.h5"
    assert (
        magloc_cli.main(
            [
                "import",
                "survey",
                str(DATA / "floor-grid-0.5m.csv"),
                "--path",
                "8.4,21.1,71.4,21.1",
                "--cell-length",
                "1",
                "--unit",
                "uT",
                "--out",
                str(grid),
            ]
        )
        == 0
    )
    assert (
        magloc_cli.main(
            [
                "import",
                "survey",
                str(DATA / "corridor-map-1m-2017.csv"),
                "--path",
                "8.05,20.65,71.05,20.65",
                "--cell-length",
                "1",
                "--unit",
                "uT",
                "--out",
                str(old),
            ]
        )
        == 0
    )
    assert (
        magloc_cli.main(
            [
                "import",
                "walk",
                "--format",
                "android-csv",
                str(DATA / "walk-190107-east"),
                "--unit",
                "uT",
                "--start-at",
                "0.6",
                "--end-at",
                "62.3",
                "--out",
                str(walk),
            ]
        )
        == 0
    )
    assert load_survey(grid).n_cells == 63 and load_survey(old).count.tolist() == [1] * 63
    loaded = load_walk(walk)
    assert loaded.truth is not None and loaded.truth.kind == "endpoints"
    assert "trimmed" in loaded.labels["import_report"]
