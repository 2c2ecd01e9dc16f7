"""MCAP walk files: round trip, device clock and counter rules, crash recovery, damaged files."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from sessions import SessionError, load_walk
from sessions.mcap_walk import (
    STF_WRAP_DAY,
    STF_WRAP_U32,
    McapWalkWriter,
    PacketGapTracker,
    SampleTimeUnwrapper,
    mcap_is_finished,
    read_walk_mcap,
    recover_mcap,
)

ROOT = Path(__file__).resolve().parents[1]


def _batch(rng: np.random.Generator, n: int, start: int = 0, stf0: int = 0, step: int = 100):
    counter = (np.arange(n) + start) % 65536
    stf = stf0 + np.arange(n, dtype=np.int64) * step
    return counter, stf, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3))


def test_round_trip_keeps_values_labels_and_time(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    counter, stf, acc, gyr, mag = _batch(rng, 500, stf0=12345)
    path = tmp_path / "w.mcap"
    with McapWalkWriter(path, device="MTi-30 0360048E", labels={"person": "p1"}, sample_rate_hz=100) as w:
        w.add_samples(counter[:200], stf[:200], acc[:200], gyr[:200], mag[:200])
        w.log("warning", "something happened")
        w.add_samples(counter[200:], stf[200:], acc[200:], gyr[200:], mag[200:])
    assert mcap_is_finished(path)
    walk = load_walk(path)
    assert walk.n_samples == 500
    np.testing.assert_allclose(walk.acc_body, acc, rtol=0, atol=1e-12)
    assert walk.gyr_body is not None
    np.testing.assert_allclose(walk.gyr_body, gyr, rtol=0, atol=1e-12)
    np.testing.assert_allclose(walk.mag_body, mag, rtol=0, atol=1e-12)
    np.testing.assert_allclose(walk.time_s, np.arange(500) * 0.01, atol=1e-9)
    assert walk.labels == {"person": "p1"}
    assert walk.device == "MTi-30 0360048E"
    assert walk.gaps.shape == (0, 2)


def test_file_follows_foxglove_conventions(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    rng = np.random.default_rng(2)
    path = tmp_path / "w.mcap"
    with McapWalkWriter(path, device="d", labels={}, sample_rate_hz=100) as w:
        w.add_samples(*_batch(rng, 10))
        w.log("error", "boom")
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None
        topics = {ch.topic: ch for ch in summary.channels.values()}
        assert set(topics) == {"/imu", "/log"}
        schemas = {s.name: s for s in summary.schemas.values()}
        assert {"magloc.ImuSample", "foxglove.Log"} <= set(schemas)
        for schema in schemas.values():
            assert schema.encoding == "jsonschema"
            assert "$ref" not in schema.data.decode()
        assert all(ch.message_encoding == "json" for ch in topics.values())
        assert summary.chunk_indexes and all(ci.message_index_offsets for ci in summary.chunk_indexes)
        messages = list(reader.iter_messages(topics=["/log"]))
        assert json.loads(messages[0][2].data)["level"] == 4
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert meta["magloc.walk"]["format_version"] == "1"
    assert meta["magloc.walk"]["mag_unit"] == "a.u."


def test_sample_time_fine_wraps_after_one_day_and_at_2_32() -> None:
    day = SampleTimeUnwrapper()
    raw = (STF_WRAP_DAY - 250 + np.arange(6) * 100) % STF_WRAP_DAY
    out = day.unwrap(raw)
    np.testing.assert_array_equal(np.diff(out), 100)
    big = SampleTimeUnwrapper()
    first = big.unwrap(np.array([STF_WRAP_U32 - 150, STF_WRAP_U32 - 50]))
    second = big.unwrap(np.array([50, 150]))  # the wrap falls between two batches
    np.testing.assert_array_equal(np.diff(np.concatenate([first, second])), 100)
    assert big.wrap == STF_WRAP_U32


def test_small_backward_step_is_not_a_wrap() -> None:
    out = SampleTimeUnwrapper().unwrap(np.array([10_000, 10_100, 9_600, 10_200]))
    np.testing.assert_array_equal(out, [10_000, 10_100, 9_600, 10_200])


def test_packet_gaps_with_16_bit_wrap_across_batches() -> None:
    tracker = PacketGapTracker()
    a = tracker.update(np.array([65533, 65534, 65535]))
    b = tracker.update(np.array([2, 3, 3, 4]))  # 0 and 1 missing, then a duplicate
    assert a.shape == (0, 2)
    np.testing.assert_array_equal(b, [[3, 2]])
    assert tracker.missing == 2 and tracker.duplicates == 1


def test_walk_gaps_and_clock_from_a_device_across_the_day_wrap(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    counter, stf, acc, gyr, mag = _batch(rng, 300, start=65500, stf0=STF_WRAP_DAY - 10_000)
    stf %= STF_WRAP_DAY
    keep = np.ones(300, dtype=bool)
    keep[[35, 36, 37, 150]] = False  # dropped packets: counters 65535, 0, 1 (across the wrap) and 114
    path = tmp_path / "w.mcap"
    with McapWalkWriter(path, device="d", labels={}, sample_rate_hz=100) as w:
        w.add_samples(counter[keep], stf[keep], acc[keep], gyr[keep], mag[keep])
    walk = read_walk_mcap(path)
    np.testing.assert_array_equal(walk.gaps, [[35, 3], [147, 1]])
    np.testing.assert_allclose(walk.time_s, (np.flatnonzero(keep)) * 0.01, atol=1e-9)


def test_missing_mag_rows_are_interpolated(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    counter, stf, acc, gyr, _ = _batch(rng, 40, step=25)  # 400 Hz
    mag = np.full((40, 3), np.nan)
    mag[::4] = np.arange(10)[:, None] * np.array([1.0, 2.0, 3.0])  # 100 Hz, linear in time
    path = tmp_path / "w.mcap"
    with McapWalkWriter(path, device="d", labels={}, sample_rate_hz=400) as w:
        w.add_samples(counter, stf, acc, gyr, mag)
    walk = read_walk_mcap(path)
    expected = np.minimum(np.arange(40) / 4, 9)[:, None] * np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(walk.mag_body, expected, atol=1e-12)


_KILLED_WRITER = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from sessions.mcap_walk import McapWalkWriter
    rate, batch = 200, 10
    rng = np.random.default_rng(5)
    w = McapWalkWriter(sys.argv[1], device="d", labels={}, sample_rate_hz=rate)
    sent, t0 = 0, time.monotonic()
    while True:
        c = np.arange(sent, sent + batch)
        w.add_samples(c % 65536, c * 50, rng.normal(size=(batch, 3)), rng.normal(size=(batch, 3)),
                      rng.normal(size=(batch, 3)))
        sent += batch
        print(sent, flush=True)
        time.sleep(max(0.0, t0 + sent / rate - time.monotonic()))
    """
)


def _run_and_kill(path: Path, min_samples: int) -> int:
    proc = subprocess.Popen(
        [sys.executable, "-c", _KILLED_WRITER, str(path)], stdout=subprocess.PIPE, text=True, cwd=ROOT
    )
    assert proc.stdout is not None
    sent = 0
    for line in proc.stdout:
        sent = int(line)
        if sent >= min_samples:
            break
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    return sent


def test_sigkilled_writer_loses_at_most_about_one_second(tmp_path: Path, caplog) -> None:
    path = tmp_path / "killed.mcap"
    sent = _run_and_kill(path, min_samples=500)  # 2.5 s at 200 Hz
    assert not mcap_is_finished(path)
    with caplog.at_level("WARNING"):
        walk = read_walk_mcap(path)
    assert "recovered" in caplog.text
    # At most one flush interval (1 s = 200 samples) plus the batch in flight can be lost.
    assert sent - 200 - 10 <= walk.n_samples <= sent
    np.testing.assert_allclose(np.diff(walk.time_s), 0.005, atol=1e-9)
    fixed = tmp_path / "fixed.mcap"
    kept = recover_mcap(path, fixed)
    assert kept == walk.n_samples
    assert mcap_is_finished(fixed)
    again = read_walk_mcap(fixed)
    np.testing.assert_array_equal(again.acc_body, walk.acc_body)
    from mcap.reader import make_reader

    with open(fixed, "rb") as fh:  # the seeking (indexed) reader sees every message of the fixed file
        assert sum(1 for _ in make_reader(fh).iter_messages(topics=["/imu"])) == walk.n_samples


def test_truncated_copies_recover_up_to_the_last_chunk(tmp_path: Path) -> None:
    rng = np.random.default_rng(6)
    path = tmp_path / "w.mcap"
    w = McapWalkWriter(path, device="d", labels={}, sample_rate_hz=100)
    for k in range(5):
        w.add_samples(*_batch(rng, 100, start=100 * k, stf0=10_000 * k))
        w.flush()
    w.close()
    data = path.read_bytes()
    for cut in (len(data) - 5, len(data) // 2, len(data) * 3 // 4):
        damaged = tmp_path / f"cut{cut}.mcap"
        damaged.write_bytes(data[:cut])
        walk = read_walk_mcap(damaged)
        assert walk.n_samples % 100 == 0 and 0 < walk.n_samples <= 500


@pytest.mark.parametrize(
    "content",
    [
        b"",
        b"\x89MCAP0\r\n",
        b"\x89MCAP0\r\n" + b"\x01" * 5,
        b"garbage, not an MCAP file at all" * 10,
        b"\x89MCAP0\r\n" + os.urandom(2000),
    ],
    ids=["empty", "magic-only", "cut-header", "text", "random-after-magic"],
)
def test_garbage_is_a_session_error(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    with pytest.raises(SessionError) as info:
        read_walk_mcap(path)
    assert str(path) in str(info.value)


def test_missing_file_is_a_session_error(tmp_path: Path) -> None:
    with pytest.raises(SessionError, match="no such file"):
        read_walk_mcap(tmp_path / "nope.mcap")


def test_a_file_of_the_other_format_or_cut_inside_the_magic_is_named_as_such(tmp_path: Path) -> None:
    from sessions import load_survey, save_survey, session_kind
    from sessions.mcap_walk import recover_mcap
    from sessions.synthetic import make_corridor, simulate_survey

    rng = np.random.default_rng(2)
    counter, stf, acc, gyr, mag = _batch(rng, 100, stf0=0)
    walk = tmp_path / "w.mcap"
    with McapWalkWriter(walk, device="d", labels={}, sample_rate_hz=100) as w:
        w.add_samples(counter, stf, acc, gyr, mag)
    with pytest.raises(SessionError, match="is an MCAP walk, expected an HDF5 magloc survey"):
        load_survey(walk)
    survey = tmp_path / "s.h5"
    save_survey(simulate_survey(make_corridor(5.0, seed=1), n_cells=5, cell_length_m=1.0, seed=1), survey)
    with pytest.raises(SessionError, match="is an HDF5 file .* not an MCAP walk"):
        recover_mcap(survey, tmp_path / "r.mcap")
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(walk.read_bytes()[:5])
    assert session_kind(cut) == "walk"
    with pytest.raises(SessionError, match="not a readable MCAP"):
        load_walk(cut)  # read as the MCAP it starts as, not as 'not an HDF5 file'
