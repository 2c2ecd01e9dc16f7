"""The codec against the five real MTi-G-710 captures (einride/xsens-go testdata, copied into tests/data/xbus)
and broken copies."""

from __future__ import annotations

import math
import re
from decimal import Decimal
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from xbus_oracle import oracle_decode_stream, oracle_frames

from recorder import codec
from recorder.bench_codec import naive_decode_stream
from recorder.codec import ErrorPolicy, FrameSplitter, decode_mtdata2, iter_packets, split_stream
from recorder.errors import ChecksumError, FrameError
from recorder.protocol import COORDINATE_SYSTEMS, DATA_IDS, MAX_FRAME, PRECISIONS, ValueKind

DATA = Path(__file__).resolve().parent / "data" / "xbus" / "einride-mti-g-710"  # tests/data/README.md
SETS = (1, 2, 3, 4, 5)

# Golden-file spellings that differ from the Xsens SDK names used by the codec.
GOLDEN_NAME = {"UtcTime": "UTCTime", "PositionEcef": "PositionECEF", "GnssPvtData": "GNSSPVTData"}
GOLDEN_NAME["GnssSatInfo"] = "GNSSSatInfo"
GOLDEN_PRECISION = {"Float32": "Float32", "Fp1220": "FP1220", "Fp1632": "FP1632", "Float64": "Float64"}
GOLDEN_COORD = {"ENU": "EastNorthUp", "NED": "NorthEastDown", "NWU": "NorthWestUp"}


def _bin(k: int, name: str = "output.bin") -> bytes:
    return (DATA / str(k) / name).read_bytes()


def golden_name(data_id: int) -> str:
    """How output.golden / outputconfig.golden spell a data id, e.g. ``EulerAngles(EastNorthUp,Float32)``."""
    dtype = DATA_IDS[data_id & 0xFFF0]
    name = GOLDEN_NAME.get(dtype.name, dtype.name)
    parts = []
    if dtype.coordinate_system:
        parts.append(GOLDEN_COORD[COORDINATE_SYSTEMS[data_id & 0xC]])
    if dtype.kind is ValueKind.REAL:
        parts.append(GOLDEN_PRECISION[PRECISIONS[data_id & 0x3].name])
    return f"{name}({','.join(parts)})" if parts else name


def parse_golden(text: str) -> list[dict[str, list[str]]]:
    """output.golden: blocks separated by blank lines; ``Name(Format):`` then indented value lines."""
    blocks: list[dict[str, list[str]]] = []
    for chunk in text.strip("\n").split("\n\n"):
        block: dict[str, list[str]] = {}
        current: list[str] = []
        for line in chunk.splitlines():
            if not line.startswith(" "):
                current = block.setdefault(line.rstrip(":"), [])
            else:
                current.append(line.strip())
        blocks.append(block)
    return blocks


def _tol(printed: str) -> float:
    """Half a unit of the last printed digit, plus float64 rounding."""
    d = Decimal(printed)
    return 0.5 * 10.0 ** d.as_tuple().exponent + 1e-15 * abs(float(d))  # type: ignore[operator]


def _check_reals(values: object, lines: list[str], labels: tuple[str, ...]) -> None:
    comps = (values,) if isinstance(values, float) else tuple(values)  # type: ignore[arg-type]
    if len(lines) == 1 and ":" not in lines[0]:
        printed = [lines[0]]
    else:
        pairs = [line.split(":", 1) for line in lines]
        assert tuple(p[0] for p in pairs) == labels
        printed = [p[1] for p in pairs]
    assert len(comps) == len(printed)
    for got, want in zip(comps, printed, strict=True):
        assert abs(got - float(want)) <= _tol(want), (got, want)


def _check_record(value: dict[str, object], lines: list[str]) -> None:
    for line in lines:
        key, printed = line.split(":", 1)
        assert value[key] == int(printed), (key, value[key], printed)


_UTC = re.compile(r"(\d{4})-(\d\d)-(\d\d)T(\d\d):(\d\d):(\d\d)(?:\.(\d+))?Z")


def _check_utc(value: dict[str, object], printed: str) -> None:
    m = _UTC.fullmatch(printed)
    assert m, printed
    year, month, day, hour, minute, second = (int(g) for g in m.groups()[:6])
    ns = int((m.group(7) or "0").ljust(9, "0"))
    got = tuple(value[k] for k in ("Year", "Month", "Day", "Hour", "Minute", "Second", "Nanoseconds"))
    assert got == (year, month, day, hour, minute, second, ns)


@pytest.mark.parametrize("k", SETS)
def test_every_golden_value_is_reproduced(k: int) -> None:
    frames, stats = split_stream(_bin(k), ErrorPolicy.RAISE)
    golden = parse_golden((DATA / str(k) / "output.golden").read_text())
    assert stats.frames == len(frames) == len(golden) == 100
    assert stats.bytes_skipped == stats.checksum_errors == 0
    for frame, block in zip(frames, golden, strict=True):
        decoded = decode_mtdata2(frame.payload)
        ids = [data_id for data_id, _ in iter_packets(frame.payload)]
        assert sorted(golden_name(i) for i in ids) == sorted(block), "same fields, same formats"
        for data_id in ids:
            dtype = DATA_IDS[data_id & 0xFFF0]
            value = decoded[dtype.name]
            lines = block[golden_name(data_id)]
            if dtype.name == "UtcTime":
                _check_utc(value, lines[0])  # type: ignore[arg-type]
            elif dtype.name in ("StatusWord", "StatusByte"):
                assert len(lines[0]) == (32 if dtype.name == "StatusWord" else 8)
                assert value == int(lines[0], 2)
            elif dtype.kind is ValueKind.INTEGER:
                assert value == int(lines[0])
            elif dtype.kind is ValueKind.REAL:
                _check_reals(value, lines, dtype.fields)
            else:
                _check_record(value, lines)  # type: ignore[arg-type]
                if dtype.items_key:
                    assert len(value[dtype.items_key]) == value["NumSVS"]  # type: ignore[index]


def test_all_four_precisions_are_present() -> None:
    precisions = set()
    for k in SETS:
        for frame in split_stream(_bin(k))[0]:
            for data_id, _ in iter_packets(frame.payload):
                if DATA_IDS[data_id & 0xFFF0].kind is ValueKind.REAL:
                    precisions.add(data_id & 0x3)
    assert precisions == {0, 1, 2, 3}


@pytest.mark.parametrize("k", SETS)
def test_outputconfig_decodes_to_golden(k: int) -> None:
    entries = codec.parse_output_configuration(_bin(k, "outputconfig.bin"))
    golden = parse_golden((DATA / str(k) / "outputconfig.golden").read_text())[0]
    assert [golden_name(i) for i, _ in entries] == list(golden)
    for data_id, freq in entries:
        assert golden[golden_name(data_id)] == ["Max" if freq == 0xFFFF else f"{freq} Hz"]
    # and it is what SetOutputConfiguration sends
    assert codec.parse_frame(codec.set_output_configuration(entries)).payload == _bin(k, "outputconfig.bin")


@pytest.mark.parametrize("k", SETS)
def test_encode_of_decoded_reproduces_the_payload(k: int) -> None:
    for frame in split_stream(_bin(k))[0]:
        ids = [data_id for data_id, _ in iter_packets(frame.payload)]
        decoded = decode_mtdata2(frame.payload)
        assert len(decoded) == len(ids)
        assert codec.encode_mtdata2(list(zip(ids, decoded.values(), strict=True))) == frame.payload


@pytest.mark.parametrize("k", SETS)
def test_fast_decoder_matches_the_reference_parser(k: int) -> None:
    data = _bin(k)
    reference = oracle_decode_stream(data)
    assert naive_decode_stream(data) == reference  # the benchmark's baseline decodes what the oracle does
    assert [decode_mtdata2(f.payload) for f in split_stream(data)[0]] == reference
    batch, stats = codec.decode_mtdata2_stream(data)
    assert batch.n_frames == len(reference) == stats.frames
    for name, column in batch.fields.items():
        for row, frame in enumerate(reference):
            if name in frame:
                assert batch.present[name][row]
                want = np.asarray(frame[name], dtype=float)
                np.testing.assert_array_equal(column[row], want)
            else:
                assert not batch.present[name][row]
                assert column[row] == -1 if column.dtype.kind == "i" else np.isnan(column[row]).all()


def test_unknown_ids_are_skipped_by_size() -> None:
    frame = split_stream(_bin(5))[0][1]
    packets = list(iter_packets(frame.payload))
    odd = b"\x7f\x10\x05abcde"  # 0x7F10: not in the table
    cut = sum(3 + len(d) for _, d in packets[:2])  # after PacketCounter and SampleTimeFine
    payload = frame.payload[:cut] + odd + frame.payload[cut:]
    assert [i for i, _ in packets[:2]] == [0x1020, 0x1060]
    decoded = decode_mtdata2(payload)
    assert decoded.pop("0x7F10") == b"abcde"
    assert decoded == decode_mtdata2(frame.payload)


def test_gnss_frames_go_back_in_sample_time() -> None:
    frames = split_stream(_bin(5))[0]
    decoded: list[dict[str, Any]] = [decode_mtdata2(f.payload) for f in frames]
    counters = [d["PacketCounter"] for d in decoded]
    assert counters == list(range(counters[0], counters[0] + 100))
    gnss = [i for i, d in enumerate(decoded) if "GnssPvtData" in d or "GnssSatInfo" in d]
    assert (
        sum("GnssPvtData" in decoded[i] for i in gnss) == 3 == sum("GnssSatInfo" in decoded[i] for i in gnss)
    )
    for i in gnss:
        imu = max(j for j in range(i) if j not in gnss)  # the last IMU frame before it
        back = decoded[imu]["SampleTimeFine"] - decoded[i]["SampleTimeFine"]
        assert 0 < back < 1000  # the PVT time lags: about 500 ticks (reference §1.4)
    mags = [d["MagneticField"] for d in decoded if "MagneticField" in d]
    norms = [math.sqrt(sum(c * c for c in m)) for m in mags]
    assert len(mags) == 93 and 0.24 < min(norms) and max(norms) < 0.27


# ---------------------------------------------------------------------------------- broken copies


def _frames_and_offsets(data: bytes) -> list[tuple[int, bytes]]:
    out = []
    i = 0
    for f in split_stream(data, ErrorPolicy.RAISE)[0]:
        raw = f.to_bytes()
        assert data[i : i + len(raw)] == raw
        out.append((i, raw))
        i += len(raw)
    return out


def _both(data: bytes) -> tuple[list[codec.Frame], codec.StreamStats]:
    """split_stream, checked against the splitter fed in 97-byte chunks and the fast framing."""
    frames, stats = split_stream(data)
    assert oracle_frames(data) == ([(f.bid, f.mid, f.payload) for f in frames], stats.bytes_skipped)
    splitter = FrameSplitter()
    fed = []
    for k in range(0, len(data), 97):
        fed += splitter.feed(data[k : k + 97])
        assert splitter.pending <= MAX_FRAME
    fed += splitter.close()
    assert fed == frames and splitter.stats == stats
    batch, fast_stats = codec.decode_mtdata2_stream(data)
    assert fast_stats == stats and batch.n_frames == sum(f.mid == 0x36 for f in frames)
    return frames, stats


@pytest.mark.parametrize("k", SETS)
def test_junk_before_the_first_preamble(k: int) -> None:
    data = _bin(k)
    junk = bytes(range(0x10, 0x60))  # no 0xFA
    frames, stats = _both(junk + data)
    assert (stats.frames, stats.bytes_skipped, stats.resyncs, stats.checksum_errors) == (100, len(junk), 1, 0)
    with pytest.raises(FrameError, match="80 bytes without a preamble at stream offset 0"):
        split_stream(junk + data, ErrorPolicy.RAISE)


@pytest.mark.parametrize("k", SETS)
def test_false_preamble_with_huge_extended_length(k: int) -> None:
    data = _bin(k)
    cut = _frames_and_offsets(data)[40][0]
    false = b"\xfa\xff\x36\xff\xff\xf0"  # extended length 0xFFF0 > 2048
    frames, stats = _both(data[:cut] + false + data[cut:])
    assert frames == split_stream(data)[0]
    assert (stats.frames, stats.length_errors, stats.bytes_skipped, stats.resyncs) == (100, 1, 6, 1)
    with pytest.raises(FrameError, match="extended length 65520 > 2048"):
        split_stream(data[:cut] + false + data[cut:], ErrorPolicy.RAISE)


@pytest.mark.parametrize("k", SETS)
def test_bad_checksum_in_the_middle(k: int) -> None:
    data = _bin(k)
    offsets = _frames_and_offsets(data)
    # a frame whose only 0xFA is its preamble, so exactly one candidate fails
    j = next(j for j, (_, raw) in enumerate(offsets[30:], 30) if raw.count(0xFA) == 1)
    start, raw = offsets[j]
    broken = bytearray(data)
    broken[start + len(raw) - 1] ^= 0x01
    frames, stats = _both(bytes(broken))
    original = split_stream(data)[0]
    assert frames == original[:j] + original[j + 1 :]
    assert (stats.frames, stats.checksum_errors, stats.bytes_skipped, stats.resyncs) == (99, 1, len(raw), 1)
    with pytest.raises(ChecksumError) as err:
        split_stream(bytes(broken), ErrorPolicy.RAISE)
    assert (err.value.expected, err.value.actual) == (raw[-1], raw[-1] ^ 0x01)


@pytest.mark.parametrize("k", SETS)
def test_truncated_tail(k: int) -> None:
    data = _bin(k)
    start, raw = _frames_and_offsets(data)[-1]
    cut = data[: start + len(raw) // 2]
    frames, stats = _both(cut)
    assert frames == split_stream(data)[0][:-1]
    assert stats.frames == 99 and stats.bytes_skipped == len(raw) // 2 and stats.truncated >= 1
    splitter = FrameSplitter()
    assert len(splitter.feed(cut)) == 99 and splitter.pending == len(raw) // 2 and splitter.bytes_skipped == 0
    with pytest.raises(FrameError, match="truncated frame"):
        split_stream(cut, ErrorPolicy.RAISE)


@pytest.mark.parametrize("k", SETS)
def test_every_single_bit_flip_loses_exactly_one_frame(k: int) -> None:
    data = _bin(k)
    original = split_stream(data)[0]
    start, raw = _frames_and_offsets(data)[50]
    for byte in range(len(raw)):
        for bit in range(8):
            broken = bytearray(data)
            broken[start + byte] ^= 1 << bit
            frames, stats = split_stream(bytes(broken))
            assert frames == original[:50] + original[51:], (byte, bit)
            assert stats.bytes_skipped == len(raw) and stats.resyncs == 1
            with pytest.raises((ChecksumError, FrameError)):
                split_stream(bytes(broken), ErrorPolicy.RAISE)
