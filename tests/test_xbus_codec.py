"""Xbus codec: documented example frames, builders and parsers by round trip, splitter properties."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from xbus_oracle import oracle_decode_mtdata2, oracle_frames

from recorder import codec
from recorder.codec import (
    Configuration,
    ErrorPolicy,
    ErrorReport,
    FirmwareRevision,
    Frame,
    FrameSplitter,
    HardwareVersion,
    LegacyLayout,
    Message,
    MessageType,
    Sender,
    build_frame,
    message_type,
    parse_frame,
    parse_message,
    split_stream,
)
from recorder.errors import ChecksumError, DeviceError, FrameError, RecorderError, XbusError
from recorder.messages import Record, Unsigned
from recorder.protocol import (
    BAUD_CODES,
    BAUD_RATES,
    DATA_IDS,
    ERROR_CODES,
    MAX_FRAME,
    MID,
    PRECISIONS,
    ErrorCode,
    ValueKind,
)
from sessions.errors import MaglocError

H = bytes.fromhex

# ---------------------------------------------------------- documented frames (reference §1.3, §1.4, §2)

LLCP_OUTPUT_CONFIG = H(
    "1020FFFF 1060FFFF 20100064 40200190 80200190 C0200064 E020FFFF 50420064 50220064 D0120064".replace(
        " ", ""
    )
)


@pytest.mark.parametrize(
    ("built", "wire"),
    [
        (codec.goto_config(), "FA FF 30 00 D1"),
        (codec.ack(MID.GOTO_CONFIG), "FA FF 31 00 D0"),
        (codec.goto_measurement(), "FA FF 10 00 F1"),
        (codec.req_device_id(), "FA FF 00 00 01"),
        (codec.req_baudrate(), "FA FF 18 00 E9"),
        (codec.set_baudrate(921_600), "FA FF 18 01 80 68"),
        (codec.ack(MID.REQ_BAUDRATE), "FA FF 19 00 E8"),
        (codec.set_string_output_type(0), "FA FF 8E 02 00 00 71"),
        (codec.reset(), "FA FF 40 00 C1"),
        (codec.set_output_configuration(codec.parse_output_configuration(LLCP_OUTPUT_CONFIG)), None),
    ],
)
def test_documented_frames(built: bytes, wire: str | None) -> None:
    if wire is not None:
        assert built == H(wire.replace(" ", ""))
    assert parse_frame(built).to_bytes() == built


def test_documented_output_configuration_and_its_ack() -> None:
    entries = codec.parse_output_configuration(LLCP_OUTPUT_CONFIG)
    assert entries[:4] == [(0x1020, 0xFFFF), (0x1060, 0xFFFF), (0x2010, 100), (0x4020, 400)]
    assert len(entries) == 10
    frame = codec.set_output_configuration(entries)
    assert frame[:4] == H("FAFFC028") and frame[-1] == 0x73
    echo = codec.output_configuration_reply(entries)
    assert echo[2] == 0xC1 and echo[-1] == 0x72 and echo[4:-1] == frame[4:-1]


def test_documented_mtdata2_frame() -> None:
    wire = H(
        "FAFF3631 102002DFC5 106004 00459DA0 40200C BEDC9AFA3F549F37411CBB70 80200C BBAA5C803B8C5501BB813300"
        " E02004 00000081 45".replace(" ", "")
    )
    frame = parse_frame(wire)
    assert (frame.bid, frame.mid, len(frame.payload)) == (0xFF, MID.MTDATA2, 0x31)
    d = codec.decode_mtdata2(frame.payload)
    assert (d["PacketCounter"], d["SampleTimeFine"], d["StatusWord"]) == (57285, 4562336, 0x81)
    np.testing.assert_allclose(
        np.asarray(d["Acceleration"]), (-0.4309, 0.8306, 9.7958), atol=5e-5
    )  # 4 decimals
    np.testing.assert_allclose(np.asarray(d["RateOfTurn"]), (-0.00520, 0.00428, -0.00394), atol=5e-6)
    assert (
        codec.mtdata2_frame(list(zip([0x1020, 0x1060, 0x4020, 0x8020, 0xE020], d.values(), strict=True)))
        == wire
    )


# ------------------------------------------------------------------------------------------ frames


@given(st.binary(min_size=0, max_size=2048), st.integers(0, 255), st.integers(0, 255))
@settings(max_examples=200, deadline=None)
def test_frame_round_trip(payload: bytes, mid: int, bid: int) -> None:
    wire = build_frame(mid, payload, bid)
    assert len(wire) == len(payload) + (5 if len(payload) <= 254 else 7)
    assert sum(wire[1:]) % 256 == 0
    assert parse_frame(wire) == Frame(bid, mid, payload)
    assert Frame(bid, mid, payload).to_bytes() == wire


def test_extended_length_boundaries() -> None:
    assert build_frame(0x36, bytes(254))[3] == 254
    assert build_frame(0x36, bytes(255))[3:6] == H("FF00FF")
    assert build_frame(0x36, bytes(2048))[3:6] == H("FF0800")
    with pytest.raises(XbusError, match="2049 bytes exceeds the Xbus maximum of 2048"):
        build_frame(0x36, bytes(2049))
    with pytest.raises(XbusError, match="MID 256"):
        build_frame(256)


def test_parse_frame_errors_carry_values() -> None:
    good = codec.goto_config()
    with pytest.raises(ChecksumError) as err:
        parse_frame(good[:-1] + b"\x00")
    assert (err.value.expected, err.value.actual, err.value.mid) == (0xD1, 0x00, 0x30)
    assert "expected 0xD1, got 0x00" in str(err.value)
    with pytest.raises(FrameError, match="truncated"):
        parse_frame(good[:-1])
    with pytest.raises(FrameError, match="1 bytes after the end"):
        parse_frame(good + b"\x00")
    with pytest.raises(FrameError, match="preamble"):
        parse_frame(b"\xfb" + good[1:])
    with pytest.raises(FrameError, match="extended length 4096"):
        parse_frame(H("FAFF36FF1000") + bytes(4097))


def test_exception_hierarchy() -> None:
    assert issubclass(ChecksumError, XbusError) and issubclass(FrameError, XbusError)
    assert issubclass(XbusError, RecorderError) and issubclass(DeviceError, RecorderError)
    assert issubclass(RecorderError, MaglocError)
    err = DeviceError(0x28, ERROR_CODES[0x28], b"\x00\x00\x00\x06")
    assert (err.code, err.extra) == (0x28, b"\x00\x00\x00\x06") and "0x28" in str(err)


# ---------------------------------------------------------------------------------------- splitter


def _stream(seed: int, n: int = 40) -> tuple[bytes, list[Frame]]:
    rng = np.random.default_rng(seed)
    frames = [
        Frame(0xFF, int(rng.integers(0, 256)), rng.bytes(int(rng.choice([0, 3, 60, 254, 255, 700]))))
        for _ in range(n)
    ]
    return b"".join(f.to_bytes() for f in frames), frames


@given(st.integers(0, 2**32 - 1), st.lists(st.integers(1, 3000), min_size=1, max_size=40))
@settings(max_examples=60, deadline=None)
def test_splitter_is_chunking_invariant(seed: int, cuts: list[int]) -> None:
    data, frames = _stream(seed)
    rng = np.random.default_rng(seed)
    broken = bytearray(data)
    for pos in rng.integers(0, len(data), 3):  # corrupt three bytes: the result must not depend on chunking
        broken[int(pos)] ^= 0x5A
    for stream in (data, bytes(broken)):
        whole, stats = split_stream(stream)
        assert oracle_frames(stream) == ([(f.bid, f.mid, f.payload) for f in whole], stats.bytes_skipped)
        splitter = FrameSplitter()
        got: list[Frame] = []
        i = 0
        for c in cuts * (len(stream) // sum(cuts) + 1):
            got += splitter.feed(stream[i : i + c])
            assert splitter.pending <= MAX_FRAME
            i += c
            if i >= len(stream):
                break
        got += splitter.close()
        assert got == whole and splitter.stats == stats
        _, fast = codec.decode_mtdata2_stream(stream)
        assert fast == stats
    assert split_stream(data, ErrorPolicy.RAISE)[0] == frames


@given(st.binary(min_size=0, max_size=6000))
@settings(max_examples=100, deadline=None)
def test_random_bytes_bounded_and_only_documented_errors(junk: bytes) -> None:
    splitter = FrameSplitter()
    for k in range(0, len(junk), 500):
        splitter.feed(junk[k : k + 500])
        assert splitter.pending <= MAX_FRAME
    splitter.close()
    s = splitter.stats
    assert s.bytes_skipped + sum(len(f.to_bytes()) for f in split_stream(junk)[0]) == len(junk)
    assert oracle_frames(junk) == (
        [(f.bid, f.mid, f.payload) for f in split_stream(junk)[0]],
        s.bytes_skipped,
    )
    try:
        split_stream(junk, ErrorPolicy.RAISE)
    except (ChecksumError, FrameError):
        pass


def test_pathological_preamble_runs_stay_bounded() -> None:
    for junk in (b"\xfa" * 10_000, H("FAFF36FF0800") * 2000, H("FAFF36FE") * 3000):
        splitter = FrameSplitter()
        for k in range(0, len(junk), 64):
            splitter.feed(junk[k : k + 64])
            assert splitter.pending <= MAX_FRAME
        got = splitter.feed(codec.goto_config() * 3)
        assert splitter.pending <= MAX_FRAME
        got += splitter.close()
        assert got == [Frame(0xFF, 0x30, b"")] * 3
        assert splitter.bytes_skipped == len(junk)


def test_resync_after_false_preamble_inside_a_frame() -> None:
    a = build_frame(0x36, b"\x01\xfa\x02\x03")  # an 0xFA inside the payload
    b = codec.goto_config()
    frames, stats = split_stream(b"\xfa\xff" + a + b)  # a false start just before a real one
    assert [f.mid for f in frames] == [0x36, 0x30]
    assert stats.bytes_skipped == 2 and stats.resyncs == 1


def _false_frame_swallowing(real: bytes, bid: int) -> bytes:
    """Junk ``FA bid 36 LEN ...`` whose LEN and checksum make it a valid frame that ends with ``real``."""
    junk = bytearray([0xFA, bid, 0x36, 0, 0x11, 0x22, 0])
    junk[3] = len(junk) - 4 + len(real) - 1  # the candidate's last byte is real's checksum
    junk[-1] = (-(sum(junk[1:-1]) + 0xFA)) & 0xFF  # real[1:] sums to 0; its preamble 0xFA is payload here
    assert sum(junk[1:]) + sum(real) & 0xFF == 0
    return bytes(junk)


@pytest.mark.parametrize("bid", [0x37, 0xFA, 0x00])
def test_junk_with_a_foreign_bid_does_not_swallow_the_next_frame(bid: int) -> None:
    real = build_frame(0x36, b"\x10\x20\x02\x00\x07")
    stream = codec.goto_config() + _false_frame_swallowing(real, bid) + real
    for frames, stats in (split_stream(stream), codec.decode_mtdata2_stream(stream)):
        if isinstance(frames, list):
            assert [(f.bid, f.mid) for f in frames] == [(0xFF, 0x30), (0xFF, 0x36)]
        else:
            assert frames.packet_counter.tolist() == [7]
        assert stats.bid_errors >= 1 and stats.bytes_skipped == 7


def test_frames_with_bid_01_are_accepted_as_a_stand_alone_mt_sends_them() -> None:
    real = build_frame(0x36, b"\x10\x20\x02\x00\x07")
    swallowed = _false_frame_swallowing(real, 0x01)
    frames, stats = split_stream(swallowed + real)  # the Xbus checksum cannot tell this one from a frame
    assert [(f.bid, len(f.payload)) for f in frames] == [(0x01, len(swallowed) - 5 + len(real))]
    assert stats.bid_errors == 0
    with pytest.raises(FrameError, match="BID 0x37"):
        split_stream(_false_frame_swallowing(real, 0x37) + real, ErrorPolicy.RAISE)


def test_raise_policy_stops_at_first_bad_byte() -> None:
    splitter = FrameSplitter(ErrorPolicy.RAISE)
    assert splitter.feed(codec.goto_config()) == [Frame(0xFF, 0x30, b"")]
    with pytest.raises(ChecksumError):
        splitter.feed(codec.goto_config()[:-1] + b"\x00")
    with pytest.raises(FrameError, match="without a preamble"):
        FrameSplitter(ErrorPolicy.RAISE).feed(b"\x00" + codec.goto_config())


# --------------------------------------------------------------------------------------- MTData2


def _value_strategy(data_id: int) -> st.SearchStrategy[object]:
    dtype = DATA_IDS[data_id & 0xFFF0]
    if dtype.kind is ValueKind.INTEGER:
        bits = 8 * struct.calcsize(">" + dtype.fmt)
        return st.integers(0, 2**bits - 1)
    if dtype.kind is ValueKind.RECORD:
        return st.just(None)
    bound = {0: 1e6, 1: 2000.0, 2: 30000.0, 3: 1e12}[data_id & 3]
    comp = st.floats(-bound, bound, allow_nan=False, width=32 if data_id & 3 == 0 else 64)
    return comp if dtype.count == 1 else st.tuples(*[comp] * dtype.count)


_IDS = sorted(
    base | (p if t.kind is ValueKind.REAL else 0)
    for base, t in DATA_IDS.items()
    for p in PRECISIONS
    if t.kind is not ValueKind.RECORD
)


@given(
    st.lists(
        st.sampled_from(_IDS), min_size=0, max_size=12, unique_by=lambda i: DATA_IDS[i & 0xFFF0].name
    ).flatmap(lambda ids: st.tuples(st.just(ids), st.tuples(*[_value_strategy(i) for i in ids])))
)
@settings(max_examples=200, deadline=None)
def test_mtdata2_round_trip_within_precision(case: tuple[list[int], tuple[object, ...]]) -> None:
    ids, values = case
    payload = codec.encode_mtdata2(list(zip(ids, values, strict=True)))
    decoded = codec.decode_mtdata2(payload)
    assert oracle_decode_mtdata2(payload) == decoded
    assert (
        codec.decode_mtdata2(codec.encode_mtdata2(list(zip(ids, decoded.values(), strict=True)))) == decoded
    )
    for data_id, value in zip(ids, values, strict=True):
        got = decoded[DATA_IDS[data_id & 0xFFF0].name]
        if isinstance(value, int):
            assert got == value
            continue
        tol = {0: 0.0, 1: 2.0**-21, 2: 2.0**-33, 3: 0.0}[data_id & 3]
        np.testing.assert_allclose(np.asarray(got), np.asarray(value), rtol=0, atol=tol)


def test_fixed_point_encodings() -> None:
    assert codec.encode_packet(0x4021, (1.0, -1.0, 0.5)) == H("40210C") + struct.pack(
        ">3i", 1 << 20, -(1 << 20), 1 << 19
    )
    # Fp16.32: 4 fraction bytes then the 2-byte integer part, two's complement over 48 bits
    assert codec.encode_packet(0x0812, -1.5)[3:] == H("80000000FFFE")
    assert codec.decode_mtdata2(H("081206") + H("80000000FFFE")) == {"Temperature": -1.5}
    with pytest.raises(XbusError, match="Fp1220"):
        codec.encode_packet(0x4021, (5000.0, 0.0, 0.0))
    with pytest.raises(XbusError, match="3 components"):
        codec.encode_packet(0x4020, (1.0, 2.0))


def test_odd_sizes_and_truncated_packets() -> None:
    assert codec.decode_mtdata2(H("40200401020304")) == {"0x4020": H("01020304")}  # wrong size: raw
    assert codec.decode_mtdata2(b"") == {}
    with pytest.raises(FrameError, match="runs past"):
        codec.decode_mtdata2(H("4020 0C 0102".replace(" ", "")))
    with pytest.raises(FrameError, match="header truncated"):
        codec.decode_mtdata2(H("4020"))


def test_describe_data_id() -> None:
    assert codec.describe_data_id(0x2034) == "EulerAngles(NED,Float32)"
    assert codec.describe_data_id(0x4022) == "Acceleration(Fp1632)"
    assert codec.describe_data_id(0x1020) == "PacketCounter"
    assert codec.describe_data_id(0x7F10) == "0x7F10"


def test_batch_arrays_and_absent_fields() -> None:
    frames = [
        codec.mtdata2_frame([(0x1020, k), (0x1060, 100 * k), (0x4020, (k, 0.0, 9.8)), (0xE020, 3)])
        + (codec.mtdata2_frame([(0x1020, 50 + k), (0xC020, (0.1, 0.2, 0.3))]) if k % 2 else b"")
        for k in range(6)
    ]
    batch, stats = codec.decode_mtdata2_stream(b"".join(frames) + codec.goto_config())
    assert stats.frames == 10 and batch.n_frames == 9
    assert batch.packet_counter.tolist() == [0, 1, 51, 2, 3, 53, 4, 5, 55]
    assert batch.present["MagneticField"].tolist() == [False, False, True] * 3
    assert np.isnan(batch.acc[2]).all() and batch.acc[3].tolist() == [2.0, 0.0, np.float32(9.8)]
    assert batch.sample_time_fine[2] == -1 and batch.status[0] == 3
    with pytest.raises(KeyError, match="RateOfTurn"):
        _ = batch.gyr


# ---------------------------------------------------------------------------------- legacy MTData


def test_legacy_layout_size_example() -> None:
    assert LegacyLayout(0x0002, 0x00000001).size == 38  # reference §1.10: 9 floats + U2
    assert [f.name for f in LegacyLayout(0x0806, 0x00000005).fields] == [
        "Acceleration", "RateOfTurn", "MagneticField", "EulerAngles", "Status", "SampleCounter"
    ]  # fmt: skip
    assert [f.name for f in LegacyLayout(0x0002, 0x00000030).fields] == ["MagneticField"]  # CalibMode_Mag
    assert [f.name for f in LegacyLayout(0x0002, 0x00000050).fields] == ["RateOfTurn"]  # CalibMode_Gyr


@pytest.mark.parametrize(
    ("mode", "settings"), [(0x0002, 1), (0x0006, 0x0101), (0x0807, 0x0009), (0x4000, 0x2)]
)
def test_legacy_round_trip(mode: int, settings: int) -> None:
    layout = LegacyLayout(mode, settings)
    rng = np.random.default_rng(mode + settings)
    values: dict[str, object] = {}
    for f in layout.fields:
        if f.kind is ValueKind.REAL:
            comps = tuple(float(np.float32(x)) for x in rng.uniform(-100, 100, f.count))
            values[f.name] = comps[0] if f.count == 1 else comps
        elif f.name == "UtcTime":
            values[f.name] = {
                "Nanoseconds": 5,
                "Year": 2008,
                "Month": 1,
                "Day": 2,
                "Hour": 3,
                "Minute": 4,
                "Second": 5,
                "Flags": 7,
            }
        else:
            ints = tuple(int(x) for x in rng.integers(0, 200, f.count))
            values[f.name] = ints[0] if f.count == 1 else ints
    payload = codec.encode_mtdata(values, layout)
    assert len(payload) == layout.size
    decoded = codec.decode_mtdata(payload, layout)
    tol = 2.0**-21 if layout.precision == 1 else 0.0
    for name, value in values.items():
        np.testing.assert_allclose(
            np.asarray(decoded[name] if not isinstance(value, dict) else 0),
            np.asarray(value if not isinstance(value, dict) else 0),
            atol=tol,
        )
        if isinstance(value, dict):
            assert decoded[name] == value
    frame = parse_frame(codec.mtdata_frame(values, layout))
    assert frame.mid == MID.MTDATA
    with pytest.raises(FrameError, match="needs"):
        codec.decode_mtdata(payload + b"\x00", layout)


# ---------------------------------------------------------------------------------- configuration


def test_configuration_offsets_and_round_trip() -> None:
    cfg = Configuration(
        master_device_id=0x036008A6, sampling_period=576, output_skip_factor=1, device_id=0x036008A6,
        mtdata2_length=888, output_mode=0x0006, output_settings=0x80000001, date=b"20190120",
    )  # fmt: skip
    payload = cfg.to_payload()
    assert len(payload) == 118
    assert payload[0:4] == H("036008A6") and payload[4:6] == struct.pack(">H", 576)
    assert payload[96:98] == H("0001") and payload[98:102] == H("036008A6")
    assert payload[102:104] == struct.pack(">H", 888) and payload[104:106] == H("0006")
    assert payload[106:110] == H("80000001")
    assert Configuration.from_payload(payload) == cfg
    assert parse_frame(codec.configuration_reply(cfg)).payload == payload
    assert cfg.output_rate_hz == 100.0
    assert LegacyLayout.from_configuration(cfg) == LegacyLayout(0x0006, 0x80000001)
    with pytest.raises(FrameError, match="117 bytes, expected 118"):
        Configuration.from_payload(payload[:-1])


# --------------------------------------------------------------------------------- builders / parsers


@given(st.integers(0, 2**32 - 1), st.sampled_from([4, 8]))
def test_device_id_round_trip(did: int, size: int) -> None:
    assert codec.parse_device_id(parse_frame(codec.device_id_reply(did, size)).payload) == did


@given(st.text(alphabet="ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-", min_size=1, max_size=20))
def test_product_code_round_trip(code: str) -> None:
    payload = parse_frame(codec.product_code_reply(code)).payload
    assert len(payload) == 20 and codec.parse_product_code(payload) == code


@given(
    st.integers(0, 255),
    st.integers(0, 255),
    st.integers(0, 255),
    st.one_of(st.none(), st.integers(0, 2**32 - 1)),
)
def test_firmware_rev_round_trip_both_lengths(major: int, minor: int, rev: int, build: int | None) -> None:
    fw = FirmwareRevision(major, minor, rev, build, None if build is None else 12345)
    payload = parse_frame(codec.firmware_rev_reply(fw)).payload
    assert len(payload) == (3 if build is None else 11)
    assert codec.parse_firmware_rev(payload) == fw


def test_hardware_version_and_requests() -> None:
    hw = HardwareVersion(2, 5)
    assert codec.parse_hardware_version(parse_frame(codec.hardware_version_reply(hw)).payload) == hw
    for builder, mid in [
        (codec.wakeup_ack, MID.WAKEUP_ACK),
        (codec.wakeup, MID.WAKEUP),
        (codec.req_product_code, MID.REQ_PRODUCT_CODE),
        (codec.req_firmware_rev, MID.REQ_FW_REV),
        (codec.req_hardware_version, MID.REQ_HARDWARE_VERSION),
        (codec.req_configuration, MID.REQ_CONFIGURATION),
        (codec.req_data, MID.REQ_DATA),
        (codec.req_output_configuration, MID.SET_OUTPUT_CONFIGURATION),
        (codec.restore_factory_defaults, MID.RESTORE_FACTORY_DEF),
    ]:
        assert parse_frame(builder()) == Frame(0xFF, mid, b"")


@pytest.mark.parametrize("rate", sorted(BAUD_CODES))
def test_baudrate_round_trip(rate: int) -> None:
    assert codec.parse_baudrate(parse_frame(codec.set_baudrate(rate)).payload) == rate
    assert codec.parse_baudrate(parse_frame(codec.baudrate_reply(rate)).payload) == rate


def test_baud_tables() -> None:
    assert BAUD_RATES[0x0A] == BAUD_RATES[0x80] == 921_600 and BAUD_CODES[115_200] == 0x02
    with pytest.raises(XbusError, match="961200"):
        codec.set_baudrate(961_200)
    with pytest.raises(XbusError, match="0x7F"):
        codec.parse_baudrate(b"\x7f")


@given(st.lists(st.tuples(st.integers(0, 0xFFFF), st.integers(0, 0xFFFF)), min_size=1, max_size=32))
def test_output_configuration_round_trip(entries: list[tuple[int, int]]) -> None:
    assert (
        codec.parse_output_configuration(parse_frame(codec.set_output_configuration(entries)).payload)
        == entries
    )
    assert (
        codec.parse_output_configuration(parse_frame(codec.output_configuration_reply(entries)).payload)
        == entries
    )


def test_output_configuration_limits() -> None:
    with pytest.raises(XbusError, match="at most 32"):
        codec.set_output_configuration([(0x1020, 0xFFFF)] * 33)
    with pytest.raises(XbusError, match="at least one"):
        codec.set_output_configuration([])


@given(st.integers(0, 0xFFFF))
def test_legacy_setters_round_trip(value: int) -> None:
    for builder, mid in [
        (codec.set_period, MID.SET_PERIOD),
        (codec.set_output_mode, MID.SET_OUTPUT_MODE),
        (codec.set_output_skip_factor, MID.SET_OUTPUT_SKIP_FACTOR),
        (codec.set_string_output_type, MID.SET_STRING_OUTPUT_TYPE),
    ]:
        frame = parse_frame(builder(value))
        assert frame.mid == mid and codec.parse_u16(frame.payload) == value
    frame = parse_frame(codec.set_output_settings(value << 16 | value))
    assert frame.mid == MID.SET_OUTPUT_SETTINGS and codec.parse_u32(frame.payload) == value << 16 | value


def test_setter_ranges() -> None:
    with pytest.raises(XbusError, match="period must be 0..65535, got 70000"):
        codec.set_period(70000)


@given(st.integers(0, 255), st.binary(max_size=8))
def test_error_round_trip(code: int, extra: bytes) -> None:
    got = codec.parse_error(parse_frame(codec.error_reply(code, extra)).payload)
    assert got == (code, ERROR_CODES.get(code, f"unknown error code {code}"), extra)


def test_device_error_subtype() -> None:
    code, meaning, extra = codec.parse_error(H("2800000006"))
    assert (code, extra) == (0x28, H("00000006")) and "device error" in meaning
    assert codec.parse_error(b"\x04")[1] == "message invalid or not implemented"
    with pytest.raises(FrameError):
        codec.parse_error(b"")


# ------------------------------------------------------------------------------------ the message table

_SAMPLES: dict[str, object] = {
    "Empty": None,
    "BaudCode": 921_600,
    "Text": "MTi-30-2A5G4",
    "OutputEntries": [(0x4020, 400), (0xE020, 0xFFFF)],
    "FirmwareRevision": FirmwareRevision(1, 8, 2, 42, 305441741),
    "HardwareVersion": HardwareVersion(2, 0),
    "Configuration": Configuration(master_device_id=0x03600A3E, device_id=0x03600A3E, mtdata2_length=64),
    "ErrorReport": ErrorReport(ErrorCode.DEVICE_ERROR, b"\x00\x00\x00\x06"),
}


def _sample(row: MessageType) -> object:
    payload = row.payload
    if isinstance(payload, Unsigned):
        return (1 << (8 * payload.sizes[0])) - 2
    if isinstance(payload, Record):
        return _SAMPLES[payload.cls.__name__]
    return _SAMPLES[type(payload).__name__]


@pytest.mark.parametrize("row", list(MessageType), ids=lambda row: row.xsens_name)
def test_every_message_row_round_trips_through_its_frame(row: MessageType) -> None:
    value = _sample(row)
    wire = row.build(value, bid=0x01)
    frame = parse_frame(wire)
    assert (frame.bid, frame.mid) == (0x01, row.mid)
    assert row.parse(frame.payload) == value
    assert message_type(row.sender, frame.mid, frame.payload) is row  # a Req and its Set share the MID
    assert parse_message(frame, row.sender) == Message(row, value, 0x01)
    assert Message(row, value, 0x01).to_bytes() == wire


def test_message_table_rows_are_distinct_and_named_helpers_are_rows() -> None:
    names = [row.xsens_name for row in MessageType]
    assert len(set(names)) == len(names)
    assert codec.set_period(1152) == MessageType.SET_PERIOD.build(1152) == H("FAFF0402048077")
    assert codec.error_reply(ErrorCode.INVALID_MESSAGE) == MessageType.ERROR.build(ErrorReport(0x04))
    assert codec.ack(MID.SET_PERIOD) == MessageType.SET_PERIOD_ACK.build()
    assert codec.device_id_reply(5, 8) == MessageType.DEVICE_ID.build(5, size=8)
    assert parse_frame(codec.device_id_reply(5, 8)).payload == (5).to_bytes(8, "big")
    assert ErrorReport(0x99).meaning == "unknown error code 153"
    assert ErrorCode.INVALID_MESSAGE.meaning == ERROR_CODES[0x04] == "message invalid or not implemented"


def test_message_parse_errors() -> None:
    with pytest.raises(XbusError, match="no host message with MID 0x64"):
        parse_message(Frame(0xFF, 0x64, b"\x00\x27"), Sender.HOST)  # SetFilterProfile: not in the table
    assert message_type(Sender.DEVICE, 0x64) is None
    with pytest.raises(FrameError, match="SetPeriod payload has 3 bytes, expected 2"):
        parse_message(Frame(0xFF, MID.SET_PERIOD, b"\x01\x02\x03"), Sender.HOST)
    with pytest.raises(XbusError, match="0x77"):
        parse_message(Frame(0xFF, MID.REQ_BAUDRATE, b"\x77"), Sender.HOST)
    with pytest.raises(XbusError, match="GoToConfig has no payload"):
        MessageType.GOTO_CONFIG.build(5)
    with pytest.raises(XbusError, match="takes a FirmwareRevision"):
        MessageType.FIRMWARE_REV.build((1, 8, 2))


def test_docs_data_id_table_matches_protocol() -> None:
    doc = (Path(__file__).resolve().parents[1] / "docs" / "xbus.md").read_text()
    rows = {
        line.split("|")[1].strip(): line.split("|")[2].strip()
        for line in doc.splitlines()
        if line.startswith("| 0x")
    }
    assert rows == {f"0x{did:04X}": t.name for did, t in DATA_IDS.items()}
