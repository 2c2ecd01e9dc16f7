"""Round trips and bad inputs for the HDF5 session format."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from sessions import (
    SessionError,
    Survey,
    SurveyWriter,
    Walk,
    WalkTruth,
    load_survey,
    load_walk,
    save_survey,
    save_walk,
    session_kind,
)


def _survey(n: int = 5) -> Survey:
    rng = np.random.default_rng(1)
    return Survey(
        corridor="test",
        cell_length_m=1.5,
        signature_nav=rng.normal(size=(n, 3)),
        std_nav=np.abs(rng.normal(size=(n, 3))) * 0.01,
        count=np.full(n, 1000),
        unit="a.u.",
        device="MTi",
        created="2026-12-14",
        metadata={"operator": "me"},
    )


def _walk(with_truth: bool = True) -> Walk:
    rng = np.random.default_rng(2)
    n = 50
    truth = WalkTruth(
        time_s=np.arange(n) * 0.01,
        position_m=np.linspace(0, 1, n),
        alpha=0.04,
        hard_iron_body=np.array([0.1, -0.2, 0.3]),
        R_body_nav=np.eye(3),
        mounting="belt",
    )
    return Walk(
        time_s=np.arange(n) * 0.01,
        acc_body=rng.normal(size=(n, 3)),
        mag_body=rng.normal(size=(n, 3)),
        gyr_body=rng.normal(size=(n, 3)),
        gaps=np.array([[10, 2]]),
        labels={"person": "A"},
        truth=truth if with_truth else None,
    )


def test_survey_round_trip(tmp_path):
    s = _survey()
    save_survey(s, tmp_path / "s.h5")
    r = load_survey(tmp_path / "s.h5")
    np.testing.assert_array_equal(r.signature_nav, s.signature_nav)
    np.testing.assert_array_equal(r.std_nav, s.std_nav)
    np.testing.assert_array_equal(r.count, s.count)
    assert (r.corridor, r.cell_length_m, r.unit, r.metadata) == ("test", 1.5, "a.u.", {"operator": "me"})
    assert session_kind(tmp_path / "s.h5") == "survey"


def test_walk_round_trip(tmp_path):
    w = _walk()
    save_walk(w, tmp_path / "w.h5")
    r = load_walk(tmp_path / "w.h5")
    np.testing.assert_array_equal(r.acc_body, w.acc_body)
    np.testing.assert_array_equal(r.gyr_body, w.gyr_body)
    np.testing.assert_array_equal(r.gaps, [[10, 2]])
    assert r.labels == {"person": "A"}
    assert r.truth is not None and r.truth.alpha == 0.04
    np.testing.assert_array_equal(r.truth.hard_iron_body, [0.1, -0.2, 0.3])
    assert session_kind(tmp_path / "w.h5") == "walk"


def test_walk_without_gyro_or_truth(tmp_path):
    w = _walk(with_truth=False)
    w = Walk(time_s=w.time_s, acc_body=w.acc_body, mag_body=w.mag_body, mag_unit="uT")
    save_walk(w, tmp_path / "w.h5")
    r = load_walk(tmp_path / "w.h5")
    assert r.gyr_body is None and r.truth is None and r.mag_unit == "uT"


def test_missing_file(tmp_path):
    with pytest.raises(SessionError, match="no such file"):
        load_survey(tmp_path / "nope.h5")


def test_not_hdf5(tmp_path):
    (tmp_path / "x.h5").write_bytes(b"hello world, not hdf5")
    with pytest.raises(SessionError, match="not an HDF5 file"):
        load_survey(tmp_path / "x.h5")


def test_truncated(tmp_path):
    save_survey(_survey(2000), tmp_path / "s.h5")
    data = (tmp_path / "s.h5").read_bytes()
    (tmp_path / "t.h5").write_bytes(data[: len(data) // 2])
    with pytest.raises(SessionError, match="t.h5"):
        load_survey(tmp_path / "t.h5")
    with pytest.raises(SessionError, match=r"t.h5: unreadable HDF5 \(truncated or damaged\?\)"):
        session_kind(tmp_path / "t.h5")  # what `magloc session info` calls first
    (tmp_path / "x.bin").write_bytes(b"hello world, not hdf5")
    with pytest.raises(SessionError, match="neither an HDF5 nor an MCAP session file"):
        session_kind(tmp_path / "x.bin")


def test_wrong_kind_and_version(tmp_path):
    save_walk(_walk(), tmp_path / "w.h5")
    with pytest.raises(SessionError, match="is a magloc walk, expected a survey"):
        load_survey(tmp_path / "w.h5")
    save_survey(_survey(), tmp_path / "s.h5")
    with h5py.File(tmp_path / "s.h5", "r+") as f:
        f.attrs["format_version"] = 99
    with pytest.raises(SessionError, match="format version 99"):
        load_survey(tmp_path / "s.h5")


def test_missing_field(tmp_path):
    save_survey(_survey(), tmp_path / "s.h5")
    with h5py.File(tmp_path / "s.h5", "r+") as f:
        del f["std_nav"]
    with pytest.raises(SessionError, match="missing dataset 'std_nav'"):
        load_survey(tmp_path / "s.h5")


def test_shape_mismatch_is_session_error(tmp_path):
    save_survey(_survey(), tmp_path / "s.h5")
    with h5py.File(tmp_path / "s.h5", "r+") as f:
        del f["count"]
        f["count"] = np.ones(3, dtype=np.int64)
    with pytest.raises(SessionError, match="count"):
        load_survey(tmp_path / "s.h5")


def test_survey_writer_resumes(tmp_path):
    path = tmp_path / "s.h5"
    with SurveyWriter(path, n_cells=4, cell_length_m=1.0) as w:
        w.write_cell(1, [1, 2, 3], [0.1, 0.1, 0.1], 1000)
        w.write_cell(3, [4, 5, 6], [0.1, 0.1, 0.1], 990)
        assert w.missing == [2, 4]
    s = load_survey(path)
    assert s.missing_cells == [2, 4]
    np.testing.assert_array_equal(s.signature_nav[2], [4, 5, 6])
    with SurveyWriter(path, n_cells=4, cell_length_m=1.0) as w:
        assert w.missing == [2, 4]
    with pytest.raises(SessionError, match="cannot resume"):
        SurveyWriter(path, n_cells=5, cell_length_m=1.0)


def test_without_cells_marks_them_unsurveyed() -> None:
    from sessions.synthetic import make_corridor, simulate_survey

    survey = simulate_survey(make_corridor(15.0, seed=1), n_cells=10, cell_length_m=1.5, samples=20, seed=1)
    holed = survey.without_cells([3, 7])
    assert holed.missing_cells == [3, 7]
    assert survey.missing_cells == []  # the original is untouched
    assert np.isnan(holed.signature_nav[[2, 6]]).all() and (holed.count[[2, 6]] == 0).all()
    np.testing.assert_array_equal(holed.signature_nav[[0, 1, 3]], survey.signature_nav[[0, 1, 3]])


def test_survey_writer_works_in_the_1_8_format_and_finishes_checksummed(tmp_path):
    path = tmp_path / "s.h5"
    with SurveyWriter(path, n_cells=3, cell_length_m=1.5) as w:
        w.write_cell(1, np.ones(3), np.zeros(3), 10)
        with h5py.File(path, "r") as f:  # a crash now leaves a file that opens without h5clear
            assert f.id.get_create_plist().get_version()[0] == 2
            assert "crc32" not in f["count"].attrs and f["count"].fletcher32
    with h5py.File(path, "r") as f:
        assert f.id.get_create_plist().get_version()[0] == 3
        assert "crc32" in f["count"].attrs and "strings_crc32" in f.attrs
    assert load_survey(path).missing_cells == [2, 3]
