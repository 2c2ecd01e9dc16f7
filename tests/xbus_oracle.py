"""The tests' oracle for the Xbus codec: framing and MTData2 decoding read straight off the protocol
reference, one candidate frame and one packet at a time, with no caching and no numpy.

It shares nothing with ``recorder.frames`` / ``recorder.mtdata2`` / ``recorder.batch`` but the protocol's
tables (``recorder.protocol.DATA_IDS``: names, kinds, integer and record struct formats). Real values are
computed from their definitions (LLCP §5.3.6, Table 16): Float32 and Float64 as IEEE numbers, Fp12.20 as a
signed 32-bit integer / 2**20, Fp16.32 as a signed 48-bit integer (the 2 integer bytes, which come last on
the wire, above the 4 fraction bytes) / 2**32. Those quotients are exact in float64, so the fast decoders
must agree bit for bit.

The benchmark's straightforward baseline (``recorder.bench_codec.naive_decode_stream``) is a separate
parser, written for speed comparison; ``tests/test_xbus_real.py`` checks it against this oracle too.
"""

from __future__ import annotations

import struct

from recorder.protocol import DATA_IDS, DataType, ValueKind

PREAMBLE = 0xFA
EXTENDED = 0xFF
MAX_PAYLOAD = 2048
MTDATA2 = 0x36


def oracle_frames(
    data: bytes, bids: tuple[int, ...] | None = (0xFF, 0x01)
) -> tuple[list[tuple[int, int, bytes]], int]:
    """``(frames, bytes_skipped)``: every frame ``(bid, mid, payload)`` of ``data`` in order (LLCP §5.1).

    At each position: a byte other than the preamble is skipped; so is a preamble whose BID is not one of
    ``bids`` (``None``: any BID), whose extended length exceeds 2048, whose frame runs past the end or
    whose checksum fails (the sum of every byte after the preamble is not 0 mod 256). A valid frame is
    taken whole and the scan goes on after it, unless the stream contradicts it (``docs/xbus.md``,
    "Error policy"; only with a BID test): it is neither at the end of ``data`` nor followed by a
    preamble, and at one of its bytes after the first (its last byte included), a valid frame starts
    which ends at most 2055 bytes after the contradicted frame's start.
    """
    frames: list[tuple[int, int, bytes]] = []
    skipped = 0
    i = 0
    while i < len(data):
        frame = _frame_at(data, i, bids)
        if frame is not None and bids is not None and _contradicted(data, i, frame[3], bids):
            frame = None
        if frame is None:
            skipped += 1
            i += 1
            continue
        bid, mid, payload, end = frame
        frames.append((bid, mid, payload))
        i = end
    return frames, skipped


def _frame_at(data: bytes, i: int, bids: tuple[int, ...] | None) -> tuple[int, int, bytes, int] | None:
    if data[i] != PREAMBLE or len(data) - i < 5:
        return None
    bid, mid, length = data[i + 1], data[i + 2], data[i + 3]
    if bids is not None and bid not in bids:
        return None
    start = i + 4
    if length == EXTENDED:
        if len(data) - i < 7:
            return None
        length = int.from_bytes(data[i + 4 : i + 6], "big")
        start = i + 6
        if length > MAX_PAYLOAD:
            return None
    end = start + length + 1
    if end > len(data) or sum(data[i + 1 : end]) % 256 != 0:
        return None
    return bid, mid, bytes(data[start : end - 1]), end


def _contradicted(data: bytes, i: int, end: int, bids: tuple[int, ...]) -> bool:
    if end == len(data) or data[end] == PREAMBLE:
        return False
    for k in range(i + 1, end):
        if data[k] == PREAMBLE and data[k + 1] in bids:
            inner = _frame_at(data, k, bids)
            if inner is not None and inner[3] <= i + MAX_PAYLOAD + 7:
                return True
    return False


def oracle_real(data: bytes, precision: int, count: int) -> tuple[float, ...] | None:
    """``count`` real components in ``precision`` (bits 1-0 of the id), or None if the size is wrong."""
    width = {0: 4, 1: 4, 2: 6, 3: 8}[precision]
    if len(data) != width * count:
        return None
    out = []
    for k in range(count):
        chunk = data[k * width : (k + 1) * width]
        if precision == 0:
            out.append(struct.unpack(">f", chunk)[0])
        elif precision == 3:
            out.append(struct.unpack(">d", chunk)[0])
        elif precision == 1:
            out.append(int.from_bytes(chunk, "big", signed=True) / 2**20)
        else:
            out.append(int.from_bytes(chunk[4:] + chunk[:4], "big", signed=True) / 2**32)
    return tuple(out)


def oracle_decode_mtdata2(payload: bytes) -> dict[str, object]:
    """``{Xsens name: value}`` of an MTData2 payload, as ``docs/xbus.md`` ("Decoded MTData2 values") says.

    An unknown id, a known id of the wrong size, or a second packet of a name already decoded is kept as
    raw bytes under its hex id. Raises ``ValueError`` for a packet running past the payload.
    """
    out: dict[str, object] = {}
    i = 0
    while i < len(payload):
        if i + 3 > len(payload):
            raise ValueError(f"packet header cut at {i}")
        data_id = int.from_bytes(payload[i : i + 2], "big")
        size = payload[i + 2]
        data = bytes(payload[i + 3 : i + 3 + size])
        if len(data) != size:
            raise ValueError(f"packet 0x{data_id:04X} runs past the payload")
        i += 3 + size
        dtype = DATA_IDS.get(data_id & 0xFFF0)
        value: object = None
        if dtype is not None and dtype.name not in out:
            if dtype.kind is ValueKind.REAL:
                reals = oracle_real(data, data_id & 0x3, dtype.count)
                value = None if reals is None else reals[0] if dtype.count == 1 else reals
            elif dtype.kind is ValueKind.INTEGER:
                if size == struct.calcsize(">" + dtype.fmt):
                    value = struct.unpack(">" + dtype.fmt, data)[0]
            else:
                value = _record(dtype, data)
        if dtype is None or value is None:
            out[f"0x{data_id:04X}"] = data
        else:
            out[dtype.name] = value
    return out


def _record(dtype: DataType, data: bytes) -> dict[str, object] | None:
    fmt, fields, item_fmt, item_fields = dtype.fmt, dtype.fields, dtype.item_fmt, dtype.item_fields
    head = struct.calcsize(">" + fmt)
    if not item_fmt:
        return dict(zip(fields, struct.unpack(">" + fmt, data), strict=True)) if len(data) == head else None
    item = struct.calcsize(">" + item_fmt)
    if len(data) < head or (len(data) - head) % item:
        return None
    record: dict[str, object] = dict(zip(fields, struct.unpack(">" + fmt, data[:head]), strict=True))
    record[dtype.items_key] = [
        dict(zip(item_fields, struct.unpack(">" + item_fmt, data[k : k + item]), strict=True))
        for k in range(head, len(data), item)
    ]
    return record


def oracle_decode_stream(data: bytes, bids: tuple[int, ...] | None = (0xFF, 0x01)) -> list[dict[str, object]]:
    """The decoded MTData2 frames of a capture, in order."""
    frames, _ = oracle_frames(data, bids)
    return [oracle_decode_mtdata2(payload) for _, mid, payload in frames if mid == MTDATA2]
