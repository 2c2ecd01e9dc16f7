"""Importers on small synthetic files: every kind of bad row, clock problem and CLI error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import magloc_cli
import sessions.cli
from sessions import SessionError, load_survey, load_walk, save_walk
from sessions.importers import (
    ImportReport,
    import_survey_csv,
    import_walk_android,
    import_walk_csv,
    import_walk_getsensordata,
)

NOISE_UT = 0.2  # per-axis std of the noise added to synthetic fields


def _field(s_m: np.ndarray) -> np.ndarray:
    """A smooth synthetic field (µT) along the corridor, shape (N, 3)."""
    s = np.asarray(s_m, dtype=float)
    return np.column_stack([20 + 5 * np.sin(s / 3), -30 + 4 * np.cos(s / 5), 10 + 0.5 * s])


def _write(path: Path, lines: list[str]) -> Path:
    path.write_text("\n".join(lines) + "\n")
    return path


# ------------------------------------------------------------------------------------------- survey


def _survey_1d(tmp_path: Path, n_cells: int = 6, per_cell: int = 8, seed: int = 1) -> tuple[Path, np.ndarray]:
    rng = np.random.default_rng(seed)
    rows = ["position_m,mag_x,mag_y,mag_z"]
    positions = np.concatenate([m + rng.uniform(0.05, 0.95, per_cell) for m in range(n_cells)])
    values = _field(np.floor(positions) + 0.5) + rng.normal(0, NOISE_UT, (positions.size, 3))
    for p, v in zip(positions, values, strict=True):
        rows.append(f"{p:.4f},{v[0]:.5f},{v[1]:.5f},{v[2]:.5f}")
    return _write(tmp_path / "line.csv", rows), values


def test_survey_1d_means_counts_and_std(tmp_path: Path) -> None:
    path, values = _survey_1d(tmp_path)
    survey, report = import_survey_csv(path, unit="uT", cell_length_m=1.0)
    assert survey.n_cells == 6
    assert survey.count.tolist() == [8] * 6
    truth = _field(np.arange(6) + 0.5)
    tol = 5 * NOISE_UT / np.sqrt(8)
    assert np.all(np.abs(survey.signature_nav - truth) < tol)
    assert np.all(np.abs(survey.std_nav - NOISE_UT) < 3 * NOISE_UT)
    assert survey.corridor == "line"
    assert survey.metadata["rows_read"] == "48" and survey.metadata["rows_skipped"] == "0"
    assert report.issues == []


def test_survey_rows_order_does_not_matter(tmp_path: Path) -> None:
    path, _ = _survey_1d(tmp_path)
    lines = path.read_text().splitlines()
    rng = np.random.default_rng(7)
    shuffled = [lines[0]] + [lines[1:][i] for i in rng.permutation(len(lines) - 1)]
    other = _write(tmp_path / "shuffled.csv", shuffled)
    a, _ = import_survey_csv(path, unit="uT", cell_length_m=1.0)
    b, _ = import_survey_csv(other, unit="uT", cell_length_m=1.0)
    np.testing.assert_allclose(a.signature_nav, b.signature_nav, rtol=1e-12)
    np.testing.assert_allclose(a.std_nav, b.std_nav, rtol=1e-9, atol=1e-12)


def test_survey_bad_rows_are_skipped_and_reported(tmp_path: Path) -> None:
    lines = [
        "distance,mx,my,mz",  # line 1
        "0.5,1,2,3",
        "0.6,abc,2,3",  # 3: non-numeric
        "",  # 4: blank
        "1.5,1,2",  # 5: short
        "1.6,1,2,3,4",  # 6: long
        "1.7,nan,2,3",  # 7: NaN
        "2.5,4,5,6",
        "# a comment",  # 9
    ]
    survey, report = import_survey_csv(_write(tmp_path / "bad.csv", lines), unit="uT", cell_length_m=1.0)
    assert report.count("non_numeric") == 1
    assert report.count("blank_line") == 1
    assert report.count("wrong_field_count") == 2
    assert report.count("nan") == 1
    assert report.count("comment_lines") == 1
    assert "lines 5, 6" in " ".join(report.lines())
    assert survey.count.tolist() == [1, 0, 1]
    assert survey.metadata["rows_read"] == "6" and survey.metadata["rows_skipped"] == "4"
    assert "3" in survey.metadata["skipped_lines"] and "7" in survey.metadata["skipped_lines"]
    assert "non_numeric" in survey.metadata["import_report"]


def test_survey_empty_cells_kept_as_nan_and_reported(tmp_path: Path) -> None:
    lines = ["s,bx,by,bz", "0.5,1,2,3", "3.5,1,2,3"]
    survey, report = import_survey_csv(_write(tmp_path / "holes.csv", lines), unit="uT", cell_length_m=1.0)
    assert survey.n_cells == 4
    assert survey.missing_cells == [2, 3]
    assert np.all(np.isnan(survey.signature_nav[1:3]))
    assert report.count("empty_cells") == 2
    assert "cells 2, 3 have no point" in report.lines()[0]
    one, _ = import_survey_csv(
        _write(tmp_path / "hole.csv", ["s,bx,by,bz", "0.5,1,2,3", "2.5,1,2,3"]), unit="uT", cell_length_m=1.0
    )
    assert one.missing_cells == [2]
    assert "cell 2 has no point" in one.metadata["import_report"]


def test_survey_origin_and_points_before_it(tmp_path: Path) -> None:
    lines = ["along,magx,magy,magz", "9.0,1,1,1", "10.2,2,2,2", "11.7,3,3,3"]
    survey, report = import_survey_csv(
        _write(tmp_path / "o.csv", lines), unit="uT", cell_length_m=1.0, origin_m=10.0
    )
    assert report.count("before_origin") == 1
    assert survey.count.tolist() == [1, 1]
    np.testing.assert_allclose(survey.signature_nav[:, 0], [2, 3])


def _survey_2d_lines(rng: np.random.Generator) -> tuple[list[str], int]:
    """Points along an L-shaped path (0,0)→(4,0)→(4,3), each 0.1 m off it, plus points far away."""
    rows = ["X , Y , magnet_x , magnet_y , magnet_z"]  # spaces as in the KAIST grid
    along = np.arange(0.25, 7.0, 0.5)  # 14 points, 2 per 1 m cell
    for s in along:
        x, y = (s, 0.1) if s < 4 else (3.9, s - 4)
        v = _field(np.array([np.floor(s) + 0.5]))[0] + rng.normal(0, NOISE_UT, 3)
        rows.append(f" {x:.3f} , {y:.3f} , {v[0]:.5f} , {v[1]:.5f} , {v[2]:.5f}")
    far = 0
    for x, y in [(1.0, 2.0), (2.0, -1.0), (-0.3, 0.0), (4.0, 3.4)]:
        rows.append(f"{x},{y},1,1,1")
        far += 1
    return rows, far


def test_survey_2d_projection_onto_a_polyline(tmp_path: Path) -> None:
    rows, _ = _survey_2d_lines(np.random.default_rng(3))
    survey, report = import_survey_csv(
        _write(tmp_path / "grid.csv", rows), unit="uT", cell_length_m=1.0, path_xy=[0, 0, 4, 0, 4, 3]
    )
    assert survey.n_cells == 7
    assert survey.count.tolist() == [2] * 7
    tol = 5 * NOISE_UT / np.sqrt(2)
    assert np.all(np.abs(survey.signature_nav - _field(np.arange(7) + 0.5)) < tol)
    assert report.count("off_path") == 2  # (1, 2) and (2, -1)
    assert report.count("beyond_path_ends") == 2  # (-0.3, 0) and (4, 3.4): past the two ends
    assert "path=0,0,4,0,4,3" in survey.metadata["importer_options"]


def test_survey_2d_max_offset(tmp_path: Path) -> None:
    rows, _ = _survey_2d_lines(np.random.default_rng(3))
    path = _write(tmp_path / "grid.csv", rows)
    with pytest.raises(SessionError, match="no point lies on the corridor"):
        import_survey_csv(path, unit="uT", cell_length_m=1.0, path_xy=[0, 0, 4, 0, 4, 3], max_offset_m=0.05)


def test_survey_2d_without_path_is_a_clear_error(tmp_path: Path) -> None:
    rows, _ = _survey_2d_lines(np.random.default_rng(3))
    with pytest.raises(SessionError, match="pass --path"):
        import_survey_csv(_write(tmp_path / "grid.csv", rows), unit="uT", cell_length_m=1.0)


def test_survey_bad_path(tmp_path: Path) -> None:
    rows, _ = _survey_2d_lines(np.random.default_rng(3))
    path = _write(tmp_path / "grid.csv", rows)
    with pytest.raises(SessionError, match="even count"):
        import_survey_csv(path, unit="uT", cell_length_m=1.0, path_xy=[0, 0, 4])
    with pytest.raises(SessionError, match="zero-length"):
        import_survey_csv(path, unit="uT", cell_length_m=1.0, path_xy=[0, 0, 0, 0])


def test_survey_missing_and_ambiguous_columns_name_what_was_found(tmp_path: Path) -> None:
    missing = _write(tmp_path / "m.csv", ["distance,mag_x,mag_y,temperature", "0.5,1,2,3"])
    with pytest.raises(SessionError, match=r"no mag_z column.*columns found: 'distance', 'mag_x'"):
        import_survey_csv(missing, unit="uT", cell_length_m=1.0)
    ambiguous = _write(tmp_path / "a.csv", ["distance,s,mx,my,mz", "0.5,0.5,1,2,3"])
    with pytest.raises(SessionError, match=r"distance is ambiguous \('distance', 's'\)"):
        import_survey_csv(ambiguous, unit="uT", cell_length_m=1.0)
    unknown = _write(tmp_path / "u.csv", ["where,what1,what2,what3", "0.5,1,2,3"])
    with pytest.raises(SessionError, match="columns found: 'where', 'what1'"):
        import_survey_csv(unknown, unit="uT", cell_length_m=1.0)


def test_survey_named_columns(tmp_path: Path) -> None:
    path = _write(tmp_path / "n.csv", ["where,what1,what2,what3", "0.5,1,2,3", "1.5,4,5,6"])
    survey, _ = import_survey_csv(
        path, unit="uT", cell_length_m=1.0, columns=["where", "what1", "what2", "what3"]
    )
    np.testing.assert_allclose(survey.signature_nav, [[1, 2, 3], [4, 5, 6]])
    with pytest.raises(SessionError, match="no column named 'nope'"):
        import_survey_csv(path, unit="uT", cell_length_m=1.0, columns=["nope", "what1", "what2", "what3"])
    with pytest.raises(SessionError, match="needs 4 names"):
        import_survey_csv(path, unit="uT", cell_length_m=1.0, columns=["where", "what1"])


def test_survey_unit_from_column_names_and_contradictions(tmp_path: Path) -> None:
    path = _write(tmp_path / "u.csv", ["s,Bx (nT),By (nT),Bz (nT)", "0.5,20000,-30000,10000"])
    survey, _ = import_survey_csv(path, unit=None, cell_length_m=1.0)
    assert survey.unit == "nT"
    with pytest.raises(SessionError, match="contradicts the column names, which say nT"):
        import_survey_csv(path, unit="uT", cell_length_m=1.0)
    plain = _write(tmp_path / "p.csv", ["s,bx,by,bz", "0.5,20,-30,10"])
    with pytest.raises(SessionError, match="pass --unit"):
        import_survey_csv(plain, unit=None, cell_length_m=1.0)
    with pytest.raises(SessionError, match="unknown magnetic unit 'mT'"):
        import_survey_csv(plain, unit="mT", cell_length_m=1.0)
    with pytest.raises(SessionError, match=r"median \|B\| is 37.42, implausible in nT.*looks like uT"):
        import_survey_csv(plain, unit="nT", cell_length_m=1.0)
    assert import_survey_csv(plain, unit="µT", cell_length_m=1.0)[0].unit == "uT"


def test_survey_errors_for_missing_and_empty_files(tmp_path: Path) -> None:
    with pytest.raises(SessionError, match="no such survey file"):
        import_survey_csv(tmp_path / "none.csv", unit="uT", cell_length_m=1.0)
    with pytest.raises(SessionError, match="is empty"):
        import_survey_csv(_write(tmp_path / "e.csv", [""]), unit="uT", cell_length_m=1.0)
    with pytest.raises(SessionError, match="no valid rows"):
        import_survey_csv(_write(tmp_path / "j.csv", ["s,mx,my,mz", "a,b,c,d"]), unit="uT", cell_length_m=1.0)
    with pytest.raises(SessionError, match="must be positive"):
        import_survey_csv(_write(tmp_path / "k.csv", ["s,mx,my,mz", "1,2,3,4"]), unit="uT", cell_length_m=0)


# --------------------------------------------------------------------------------------- walk (csv)


def _acc(t: np.ndarray) -> np.ndarray:
    return np.column_stack([0.5 * np.sin(2 * np.pi * 2 * t), 0.2 * t, 9.81 + 0 * t])


def _mag(t: np.ndarray) -> np.ndarray:
    """Linear in time, so linear interpolation reproduces it exactly."""
    return np.column_stack([20 + 0.5 * t, -30 + 0.1 * t, 15 - 0.2 * t])


def _gyr(t: np.ndarray) -> np.ndarray:
    return np.column_stack([0.01 * t, -0.02 * t, 0.03 + 0 * t])


def _sensor_csv(
    path: Path,
    t: np.ndarray,
    v: np.ndarray,
    header: str = "time_ms,x,y,z",
    scale: float = 1e3,
    extra: list[tuple[int, str]] | None = None,
) -> Path:
    rows = [header] + [
        f"{ti * scale:.6f},{a:.9f},{b:.9f},{c:.9f}" for ti, (a, b, c) in zip(t, v, strict=True)
    ]
    for index, line in extra or []:
        rows.insert(index, line)
    return _write(path, rows)


def test_walk_csv_mixed_rates_unsorted_duplicates_gap_and_bad_rows(tmp_path: Path) -> None:
    t_acc = 1000.0 + np.arange(0, 10, 0.01)  # 100 Hz, 10 s
    t_acc = np.delete(t_acc, np.arange(400, 450))  # a 0.5 s gap (50 samples) in the accelerometer
    t_mag = 999.9 + np.arange(0, 10.3, 0.02)  # 50 Hz, starts earlier, ends later
    acc_lines = [
        f"{t * 1e3:.3f},{a:.9f},{b:.9f},{c:.9f}" for t, (a, b, c) in zip(t_acc, _acc(t_acc), strict=True)
    ]
    acc_lines[10], acc_lines[11] = acc_lines[11], acc_lines[10]  # one swap: unsorted
    acc_lines.insert(20, acc_lines[20])  # a duplicated timestamp
    acc_lines.insert(30, "1000300.0,x,1,2")  # non-numeric
    acc_lines.insert(40, "1000400.0,1,2")  # short
    acc = _write(tmp_path / "acc.csv", ["time_ms,x,y,z", *acc_lines])
    mag = _sensor_csv(tmp_path / "mag.csv", t_mag, _mag(t_mag), header="time_ms,mag_x,mag_y,mag_z")
    gyr = _sensor_csv(tmp_path / "gyr.csv", t_acc, _gyr(t_acc), header="time_ms,gx,gy,gz")
    walk, report = import_walk_csv(acc, mag, gyr, unit="uT", start_at=1.0, end_at=9.0, label="P1")

    assert report.count("unsorted") == 1
    assert report.count("duplicate_time") == 1
    assert report.count("non_numeric") == 1 and report.count("wrong_field_count") == 1
    assert "mixed_rates" in report.kinds()
    assert report.count("trimmed") > 0  # the magnetometer's extra head and tail
    gaps = [i for i in report.issues if i.kind == "gap"]
    assert len(gaps) == 2  # the accelerometer's and the gyroscope's (same files' times)
    assert all(g.count == 50 for g in gaps)

    assert walk.n_samples == t_acc.size
    assert np.all(np.diff(walk.time_s) > 0)
    np.testing.assert_allclose(walk.time_s, t_acc - t_acc[0], atol=1e-6)
    np.testing.assert_allclose(walk.acc_body, _acc(t_acc), atol=1e-6)
    np.testing.assert_allclose(walk.mag_body, _mag(t_acc), atol=1e-6)
    assert walk.gyr_body is not None
    np.testing.assert_allclose(walk.gyr_body, _gyr(t_acc), atol=1e-6)
    assert walk.gaps.tolist() == [[400, 100]]  # acc 50 + gyr 50, at the first sample after the gap
    assert walk.sample_rate_hz == pytest.approx(100.0, rel=1e-6)
    assert walk.labels["person"] == "P1" and walk.labels["label"] == "P1"
    assert "duplicate_time" in walk.labels["import_report"]
    assert walk.start_time == ""  # 1000 s is not an epoch time
    truth = walk.truth
    assert truth is not None and truth.kind == "endpoints"
    assert truth.time_s is not None and truth.position_m is not None
    np.testing.assert_allclose(truth.time_s, np.array([0.0, walk.duration_s]))
    np.testing.assert_allclose(truth.position_m, np.array([1.0, 9.0]))


def test_walk_csv_uniform_rate_and_time_units(tmp_path: Path) -> None:
    t = np.arange(0, 5, 0.01)
    acc = _sensor_csv(tmp_path / "acc.csv", t, _acc(t), header="t,x,y,z", scale=1e9)
    mag = _sensor_csv(tmp_path / "mag.csv", t, _mag(t), header="t,x,y,z", scale=1e9)
    with pytest.raises(SessionError, match="pass --time-unit"):
        import_walk_csv(acc, mag, unit="uT")
    walk, _ = import_walk_csv(acc, mag, unit="uT", time_unit="ns", rate_hz=40.0)
    assert walk.sample_rate_hz == 40.0
    np.testing.assert_allclose(np.diff(walk.time_s), 1 / 40, atol=1e-9)
    np.testing.assert_allclose(walk.mag_body, _mag(walk.time_s), atol=1e-6)
    assert walk.gyr_body is None and walk.start_time == ""  # not an epoch clock
    auto, _ = import_walk_csv(acc, mag, unit="uT", time_unit="ns", rate_hz="auto")
    assert auto.sample_rate_hz == pytest.approx(100.0, rel=1e-6)


def test_walk_csv_time_unit_contradiction_and_implausible_rates(tmp_path: Path) -> None:
    t = np.arange(0, 5, 0.01)
    acc = _sensor_csv(tmp_path / "acc.csv", t, _acc(t))  # time_ms
    mag = _sensor_csv(tmp_path / "mag.csv", t, _mag(t))
    with pytest.raises(SessionError, match="--time-unit s contradicts column 'time_ms'"):
        import_walk_csv(acc, mag, unit="uT", time_unit="s")
    assert import_walk_csv(acc, mag, unit="uT", time_unit="ms")[0].n_samples == t.size
    with pytest.raises(SessionError, match="above 20 kHz"):
        import_walk_csv(acc, mag, unit="uT", rate_hz=1e9)
    slow_acc = _sensor_csv(tmp_path / "sa.csv", t, _acc(t), header="t,x,y,z", scale=1e3)  # ms as s
    slow_mag = _sensor_csv(tmp_path / "sm.csv", t, _mag(t), header="t,x,y,z", scale=1e3)
    with pytest.raises(SessionError, match=r"implausible sample rate \(accelerometer 0.1 Hz.*--time-unit"):
        import_walk_csv(slow_acc, slow_mag, unit="uT", time_unit="s")
    with pytest.raises(SessionError, match="implausible sample rate.*1e\\+05 Hz"):
        import_walk_csv(slow_acc, slow_mag, unit="uT", time_unit="us")


def test_repeated_column_names_and_too_many_cells_are_errors(tmp_path: Path) -> None:
    rows, _ = _survey_2d_lines(np.random.default_rng(3))
    grid = _write(tmp_path / "grid.csv", rows)
    with pytest.raises(SessionError, match="--columns names 'x' more than once"):
        import_survey_csv(
            grid, unit="uT", cell_length_m=1.0, path_xy=[0, 0, 4, 0], columns=["x", "X", "mx", "my", "mz"]
        )
    far = _write(tmp_path / "far.csv", ["position_m,mag_x,mag_y,mag_z", "1e9,1,2,3"])
    with pytest.raises(SessionError, match="more than 1000000: check --cell-length"):
        import_survey_csv(far, unit="uT", cell_length_m=0.001)
    with pytest.raises(SessionError, match="more than 1000000"):
        import_survey_csv(grid, unit="uT", cell_length_m=1.0, path_xy=[0, 0, 4, 0], n_cells=10**12)


def test_cli_walk_options_of_another_format_are_errors(
    tmp_path: Path, cli, capsys: pytest.CaptureFixture[str]
) -> None:
    _android_folder(tmp_path / "w")
    out = tmp_path / "o.h5"
    base = [
        "import",
        "walk",
        "--format",
        "android-csv",
        str(tmp_path / "w"),
        "--unit",
        "uT",
        "--out",
        str(out),
    ]
    for extra, message in (
        (["--acc", "a.csv"], "--acc is an option of --format csv, not of --format android-csv"),
        (["--time-unit", "ms"], "--time-unit is an option of --format csv"),
        (["--fix-positions", "1,2"], "--fix-positions is an option of --format getsensordata"),
    ):
        assert cli(base + extra) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [f"magloc import: error: {message}"] or (len(err) == 1 and message in err[0])
    assert not out.exists()
    assert (
        cli(["import", "walk", "--format", "csv", "--mag", "m.csv", "--unit", "uT", "--out", str(out)]) == 2
    )
    assert (
        capsys.readouterr().err.strip()
        == "magloc import: error: --format csv needs --acc A.csv --mag M.csv and --unit"
    )
    assert cli(base + ["--no-trim"]) == 0


def test_walk_csv_column_errors(tmp_path: Path) -> None:
    t = np.arange(0, 2, 0.01)
    acc = _sensor_csv(tmp_path / "acc.csv", t, _acc(t), header="stamp,a1,a2,a3")
    mag = _sensor_csv(tmp_path / "mag.csv", t, _mag(t), header="stamp,a1,a2,a3")
    with pytest.raises(SessionError, match="no time column.*'stamp', 'a1'"):
        import_walk_csv(acc, mag, unit="uT")
    with pytest.raises(SessionError, match="no x column"):
        import_walk_csv(acc, mag, unit="uT", time_column="stamp", time_unit="ms")
    columns = ["a1", "a2", "a3"]
    walk, _ = import_walk_csv(acc, mag, unit="uT", time_column="stamp", time_unit="ms", columns=columns)
    assert walk.n_samples == t.size
    with pytest.raises(SessionError, match="no such magnetometer file"):
        import_walk_csv(
            acc, tmp_path / "none.csv", unit="uT", time_column="stamp", time_unit="ms", columns=columns
        )


def test_walk_without_common_span_or_with_wrong_unit(tmp_path: Path) -> None:
    t = np.arange(0, 2, 0.01)
    acc = _sensor_csv(tmp_path / "acc.csv", t, _acc(t))
    late = _sensor_csv(tmp_path / "mag.csv", t + 10, _mag(t))
    with pytest.raises(SessionError, match="no common time span"):
        import_walk_csv(acc, late, unit="uT")
    mag_nt = _sensor_csv(tmp_path / "mag2.csv", t, 1000 * _mag(t))
    with pytest.raises(
        SessionError, match=r"magnetometer median \|B\| is [\d.e+]+, implausible in uT.*like nT"
    ):
        import_walk_csv(acc, mag_nt, unit="uT")
    mag = _sensor_csv(tmp_path / "mag3.csv", t, _mag(t))
    with pytest.raises(SessionError, match="--start-at and --end-at go together"):
        import_walk_csv(acc, mag, unit="uT", start_at=1.0)


# ----------------------------------------------------------------------------------- android folder


def _android_folder(folder: Path, *, acc_clock_offset_s: float = 0.0, gyroscope: bool = True) -> Path:
    """Acc at 50 Hz (with warm-up), mag/gyr at 50 Hz; event clock = boot time, wall clock = epoch ms."""
    folder.mkdir()
    boot_epoch_ms = 1_546_846_000_000.0
    t = 100.0 + np.arange(0, 6, 0.02)  # event time, s since boot
    rng = np.random.default_rng(5)
    latency_ms = rng.uniform(1, 5, t.size)
    for name, values, offset in [
        ("Accelerometer", _acc(t), acc_clock_offset_s),
        ("MagneticField", _mag(t), 0.0),
        ("Gyroscope", _gyr(t), 0.0),
    ]:
        if name == "Gyroscope" and not gyroscope:
            continue
        rows = ["timeMillis,timeNanos,x,y,z"]
        for ti, lat, (a, b, c) in zip(t, latency_ms, values, strict=True):
            rows.append(
                f"{boot_epoch_ms + ti * 1e3 + lat:.0f},{(ti + offset) * 1e9:.0f},{a:.9f},{b:.9f},{c:.9f}"
            )
        _write(folder / f"{name}.csv", rows)
    start, end = boot_epoch_ms + 100.5e3, boot_epoch_ms + 105.5e3
    _write(folder / "Timestamp.csv", ["timestamp", f"{start:.0f}", f"{end:.0f}"])
    return folder


def test_android_folder_trim_and_clock_offset(tmp_path: Path) -> None:
    folder = _android_folder(tmp_path / "w", acc_clock_offset_s=1.0)
    walk, report = import_walk_android(folder, unit="uT", start_at=0.6, end_at=62.3)
    offsets = [i for i in report.issues if i.kind == "clock_offset"]
    assert len(offsets) == 2 and "+1000 ms" in offsets[0].details
    assert walk.duration_s == pytest.approx(5.0, abs=0.03)  # the Timestamp.csv window
    # The event clocks disagree by 1 s, but aligned on the wall clock the magnetometer matches the
    # accelerometer's times to within the delivery latency jitter (1-5 ms): check the mag's time value.
    t_event = 100.5 + walk.time_s  # approximately the true event time of each accelerometer sample
    recovered_t = (walk.mag_body[:, 0] - 20) / 0.5
    assert np.all(np.abs(recovered_t - t_event) < 0.03)
    assert walk.start_time.startswith("2019-01-07T")
    assert report.count("trimmed") > 0
    assert walk.labels["timestamp_window_ms"].count(",") == 1


def test_android_folder_without_trim_and_without_gyroscope(tmp_path: Path) -> None:
    folder = _android_folder(tmp_path / "w", gyroscope=False)
    walk, report = import_walk_android(folder, unit="uT", trim_to_timestamps=False)
    assert walk.gyr_body is None
    assert walk.duration_s == pytest.approx(5.98, abs=1e-6)
    assert "clock_offset" not in report.kinds()


def test_android_folder_errors(tmp_path: Path) -> None:
    with pytest.raises(SessionError, match="no such folder"):
        import_walk_android(tmp_path / "none", unit="uT")
    folder = _android_folder(tmp_path / "w")
    (folder / "Accelerometer.csv").unlink()
    with pytest.raises(
        SessionError, match=r"Accelerometer.csv: no such file \(the accelerometer is required\)"
    ):
        import_walk_android(folder, unit="uT")
    _write(folder / "Accelerometer.csv", ["timeMillis,timeNanos,x,y,z", "a,b,c,d,e", ""])
    with pytest.raises(SessionError, match="Accelerometer.csv: no valid rows"):
        import_walk_android(folder, unit="uT")
    _write(folder / "Accelerometer.csv", ["time,x,y,z", "1,2,3,4"])
    with pytest.raises(SessionError, match="no column named 'timeMillis', 'timeNanos'"):
        import_walk_android(folder, unit="uT")


# ------------------------------------------------------------------------------------ GetSensorData


def _gsd_file(path: Path) -> Path:
    lines = [
        "% GetSensorData synthetic log",
        "% ACCE;AppTimestamp(s);SensorTimestamp(s);Acc_X;Acc_Y;Acc_Z;Accuracy",
    ]
    t = np.arange(0, 4, 0.02)  # app time, 50 Hz
    for ti in t:
        a, m, g = _acc(np.array([ti]))[0], _mag(np.array([ti]))[0], _gyr(np.array([ti]))[0]
        lines.append(f"ACCE;{ti:.3f};{ti + 5000:.6f};{a[0]:.6f};{a[1]:.6f};{a[2]:.6f};3")
        lines.append(f"MAGN;{ti + 0.004:.3f};{ti + 80000.5:.6f};{m[0]:.6f};{m[1]:.6f};{m[2]:.6f};3")
        lines.append(f"GYRO;{ti + 0.002:.3f};{ti + 5000:.6f};{g[0]:.6f};{g[1]:.6f};{g[2]:.6f};3")
        if round(ti * 50) % 25 == 0:
            lines.append(f"PRES;{ti:.3f};{ti + 5000:.6f};1013.2;0")
    lines.insert(40, "WIFI;1.000;aa:bb:cc:dd:ee:ff;-60;2412")
    lines.insert(50, "ACCE;1.234;x;1;2;3;3")  # bad
    lines.insert(60, "MAGN;1.3;1.3")  # short
    lines.append("POSI;0.5;1;40.3138;-3.4836;0;0")
    lines.append("POSI;3.5;2;40.3139;-3.4830;0;0")
    lines.append("")
    return _write(path, lines)


def test_getsensordata(tmp_path: Path) -> None:
    walk, report = import_walk_getsensordata(_gsd_file(tmp_path / "log.txt"), fix_positions_m=[2.0, 12.0])
    assert report.count("bad_row") == 2
    assert report.count("ignored_lines") == 9  # 8 PRES + 1 WIFI
    assert "PRES 8, WIFI 1" in " ".join(report.lines())
    assert report.count("comment_lines") == 2
    assert report.count("clock_offset") == 1  # the MAGN sensor clock is far off the others'
    assert walk.mag_unit == "uT" and walk.start_time == ""
    assert walk.sample_rate_hz == pytest.approx(50.0, rel=1e-3)
    # On the app clock the common span starts at the first MAGN (0.004 s): the first kept ACCE is at 0.02 s.
    t_first = 0.02
    app_t = t_first + walk.time_s
    np.testing.assert_allclose(walk.mag_body, _mag(app_t - 0.004), atol=1e-5)
    assert walk.gyr_body is not None
    np.testing.assert_allclose(walk.gyr_body, _gyr(app_t - 0.002), atol=1e-5)
    truth = walk.truth
    assert truth is not None and truth.kind == "fixes"
    assert truth.time_s is not None and truth.position_m is not None
    np.testing.assert_allclose(truth.time_s, [0.5 - t_first, 3.5 - t_first], atol=1e-9)
    np.testing.assert_allclose(truth.position_m, [2.0, 12.0])
    np.testing.assert_allclose(truth.fix_latitude_deg, [40.3138, 40.3139])
    np.testing.assert_allclose(truth.fix_counter, [1, 2])


def test_getsensordata_with_endpoints_and_errors(tmp_path: Path) -> None:
    path = _gsd_file(tmp_path / "log.txt")
    walk, _ = import_walk_getsensordata(path, start_at=0.0, end_at=20.0)
    truth = walk.truth
    assert truth is not None and truth.position_m is not None
    assert truth.kind == "fixes" and truth.position_m.size == 4
    assert truth.position_m[0] == 0.0 and truth.position_m[-1] == 20.0
    assert np.isnan(truth.position_m[1:3]).all()
    assert truth.fix_is_endpoint.tolist() == [True, False, False, True]
    assert truth.fix_latitude_deg is not None and np.isnan(truth.fix_latitude_deg[[0, 3]]).all()
    # Saved and read back: the same arrays (the file keeps its /truth/extra layout, endpoint as 1.0/0.0).
    save_walk(walk, tmp_path / "w.h5")
    back = load_walk(tmp_path / "w.h5").truth
    assert back is not None and back.fix_is_endpoint is not None
    assert back.fix_is_endpoint.tolist() == [True, False, False, True]
    for name in ("fix_counter", "fix_latitude_deg", "fix_longitude_deg", "fix_floor", "fix_building"):
        np.testing.assert_array_equal(getattr(back, name), getattr(truth, name))
    with pytest.raises(SessionError, match="2 POSI fixes"):
        import_walk_getsensordata(path, fix_positions_m=[1.0])
    no_acc = _write(tmp_path / "n.txt", ["MAGN;0;0;1;2;3;3", "MAGN;1;1;1;2;3;3"])
    with pytest.raises(SessionError, match="no valid ACCE"):
        import_walk_getsensordata(no_acc)
    with pytest.raises(SessionError, match="no such file"):
        import_walk_getsensordata(tmp_path / "none.txt")


def test_report_lines_and_summary() -> None:
    report = ImportReport("x")
    assert report.summary() == "no issues" and report.lines() == []
    report.add("gap", 3, "acc: somewhere")
    report.add("gap", 2, "mag: elsewhere")
    assert report.count("gap") == 5 and report.count("nan") == 0
    assert report.lines() == ["gap: 3 — acc: somewhere", "gap: 2 — mag: elsewhere"]


# ---------------------------------------------------------------------------------------------- CLI


@pytest.fixture
def cli(monkeypatch: pytest.MonkeyPatch):
    """``magloc_cli.main`` with only the sessions import/session commands (others' modules left out)."""
    monkeypatch.setattr(magloc_cli, "_PACKAGES", ("sessions",))
    monkeypatch.setattr(sessions.cli, "_MODULES", ("import_cli", "session_cli"))
    return magloc_cli.main


def test_cli_survey_and_walk(tmp_path: Path, cli, capsys: pytest.CaptureFixture[str]) -> None:
    path, _ = _survey_1d(tmp_path)
    out = tmp_path / "s.h5"
    assert (
        cli(
            [
                "import",
                "survey",
                str(path),
                "--cell-length",
                "1",
                "--unit",
                "uT",
                "--out",
                str(out),
                "--corridor",
                "hall",
            ]
        )
        == 0
    )
    survey = load_survey(out)
    assert survey.corridor == "hall" and survey.n_cells == 6
    assert "wrote" in capsys.readouterr().out

    folder = _android_folder(tmp_path / "w")
    walk_out = tmp_path / "w.h5"
    assert (
        cli(
            [
                "import",
                "walk",
                "--format",
                "android-csv",
                str(folder),
                "--unit",
                "uT",
                "--start-at",
                "1",
                "--end-at",
                "5",
                "--label",
                "A",
                "--out",
                str(walk_out),
            ]
        )
        == 0
    )
    walk = load_walk(walk_out)
    assert walk.truth is not None and walk.truth.kind == "endpoints" and walk.labels["person"] == "A"
    err = capsys.readouterr().err
    assert all(line.startswith("magloc import: ") for line in err.splitlines())

    gsd_out = tmp_path / "g.h5"
    assert (
        cli(
            [
                "import",
                "walk",
                "--format",
                "getsensordata",
                str(_gsd_file(tmp_path / "l.txt")),
                "--rate",
                "auto",
                "--out",
                str(gsd_out),
            ]
        )
        == 0
    )
    assert load_walk(gsd_out).truth is not None


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["import", "walk", "--format", "android-csv", "{tmp}/none", "--unit", "uT"], "no such folder"),
        (["import", "walk", "--format", "android-csv", "{tmp}/w"], "needs the folder and --unit"),
        (
            ["import", "walk", "--format", "csv", "--acc", "{tmp}/w/Accelerometer.csv", "--unit", "uT"],
            "--mag",
        ),
        (["import", "walk", "--format", "getsensordata", "{tmp}/none.txt"], "no such file"),
        (["import", "walk", "--format", "android-csv", "{tmp}/w", "--unit", "mT"], "unknown magnetic unit"),
        (["import", "survey", "{tmp}/none.csv", "--cell-length", "1", "--unit", "uT"], "no such survey file"),
    ],
)
def test_cli_errors_are_one_line(
    tmp_path: Path, cli, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    _android_folder(tmp_path / "w")
    _survey_1d(tmp_path)
    (tmp_path / "line.csv").rename(tmp_path / "s.csv")
    args = [a.replace("{tmp}", str(tmp_path)) for a in argv] + ["--out", str(tmp_path / "o.h5")]
    assert cli(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("magloc import: error: ")
    assert message in err[0]
    assert not (tmp_path / "o.h5").exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["import", "walk", "--format", "android-csv", "{tmp}/w", "--unit", "uT", "--rate", "fast"],
            "magloc import walk: error: argument --rate: expected a number (Hz) or 'auto', got 'fast'",
        ),
        (
            ["import", "walk", "--format", "getsensordata", "{tmp}/g.txt", "--fix-positions", "1,x"],
            "magloc import walk: error: argument --fix-positions: "
            "expected comma-separated numbers, got '1,x'",
        ),
        (
            ["import", "survey", "{tmp}/s.csv", "--cell-length", "1", "--unit", "uT", "--path", "0,a"],
            "magloc import survey: error: argument --path: expected comma-separated numbers, got '0,a'",
        ),
    ],
)
def test_cli_malformed_values_are_one_usage_line(
    tmp_path: Path, cli, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    args = [a.replace("{tmp}", str(tmp_path)) for a in argv] + ["--out", str(tmp_path / "o.h5")]
    with pytest.raises(SystemExit) as exc:
        cli(args)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(message + " (see magloc import ")
    assert not (tmp_path / "o.h5").exists()


def test_cli_negative_path_follows_its_option(tmp_path: Path, cli) -> None:
    """``--path -1,0,4,0`` as two words: a value may start with a minus sign."""
    rows, _ = _survey_2d_lines(np.random.default_rng(3))
    grid = _write(tmp_path / "grid.csv", rows)
    out = tmp_path / "o.h5"
    argv = ["import", "survey", str(grid), "--cell-length", "1", "--unit", "uT", "--out", str(out)]
    assert cli([*argv, "--path", "-1,0,4,0"]) == 0
    expected, _ = import_survey_csv(grid, unit="uT", cell_length_m=1.0, path_xy=[-1, 0, 4, 0])
    got = load_survey(out)
    assert got.n_cells == expected.n_cells == 5
    np.testing.assert_array_equal(got.signature_nav, expected.signature_nav)


def test_cli_unknown_format_is_rejected(tmp_path: Path, cli) -> None:
    with pytest.raises(SystemExit) as exc:
        cli(["import", "walk", "--format", "xml", str(tmp_path), "--out", str(tmp_path / "o.h5")])
    assert exc.value.code == 2


def test_survey_option_conflicts(tmp_path: Path) -> None:
    path, _ = _survey_1d(tmp_path)
    with pytest.raises(SessionError, match="--max-offset needs --path"):
        import_survey_csv(path, unit="uT", cell_length_m=1.0, max_offset_m=0.3)
    rows, _ = _survey_2d_lines(np.random.default_rng(3))
    grid = _write(tmp_path / "grid.csv", rows)
    with pytest.raises(SessionError, match="--origin is for 1-D"):
        import_survey_csv(grid, unit="uT", cell_length_m=1.0, path_xy=[0, 0, 4, 0], origin_m=2.0)
    with pytest.raises(SessionError, match="--max-offset must be >= 0"):
        import_survey_csv(grid, unit="uT", cell_length_m=1.0, path_xy=[0, 0, 4, 0], max_offset_m=-1)


def test_walk_csv_time_unit_in_brackets(tmp_path: Path) -> None:
    t = np.arange(0, 2, 0.01)
    acc = _sensor_csv(tmp_path / "acc.csv", t, _acc(t), header="Time (s),x,y,z", scale=1.0)
    mag = _sensor_csv(tmp_path / "mag.csv", t, _mag(t), header="Time (s),x,y,z", scale=1.0)
    walk, report = import_walk_csv(acc, mag, unit="uT")
    assert walk.n_samples == t.size and report.issues == []


def test_the_importers_facade_re_exports_the_modules_names() -> None:
    import sessions.importers as facade
    from sessions.import_tables import SURVEY_COLUMNS
    from sessions.survey_import import import_survey_csv as survey_importer
    from sessions.walk_formats.android import import_walk_android as android_importer

    assert all(hasattr(facade, name) for name in facade.__all__)
    assert facade.import_survey_csv is survey_importer and facade.import_walk_android is android_importer
    assert facade.SURVEY_COLUMNS is SURVEY_COLUMNS
