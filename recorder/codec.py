"""Xbus codec: pure functions from bytes to frames and values, and back. No I/O.

Frames
    ``Frame(bid, mid, payload)`` with ``.to_bytes()``; ``build_frame(mid, payload=b"", bid=0xFF)``;
    ``parse_frame(data)`` (exactly one frame, raises ``ChecksumError`` / ``FrameError``);
    ``checksum(body)``.
Stream splitting
    ``FrameSplitter(policy=ErrorPolicy.COUNT)`` push-style ``feed(chunk) -> list[Frame]``, ``close()``,
    counters ``frames``, ``bytes_skipped``, ``checksum_errors``, ``length_errors``, ``resyncs``;
    ``split_stream(data, policy)`` -> ``(list[Frame], StreamStats)`` for a whole capture.
MTData2 (0x36)
    ``decode_mtdata2(payload) -> dict[str, object]`` keyed by Xsens names; ``encode_mtdata2(packets)``;
    ``iter_packets(payload)``; ``decode_mtdata2_stream(data) -> (MTData2Batch, StreamStats)`` fast,
    numpy arrays per field for a long stream; ``describe_data_id(id)``.
Legacy MTData (0x32)
    ``LegacyLayout(output_mode, output_settings)`` (``.from_configuration``), ``decode_mtdata``,
    ``encode_mtdata``.
Configuration (0x0D)
    ``Configuration.from_payload(payload)`` / ``.to_payload()``.
Messages sent by the host (each returns frame bytes) and the parser of the reply payload
    ``wakeup_ack``, ``goto_config``, ``goto_measurement``, ``reset``, ``restore_factory_defaults``,
    ``req_device_id`` / ``parse_device_id``, ``req_product_code`` / ``parse_product_code``,
    ``req_firmware_rev`` / ``parse_firmware_rev``, ``req_hardware_version`` / ``parse_hardware_version``,
    ``req_configuration`` / ``Configuration.from_payload``, ``req_baudrate``, ``set_baudrate(rate)`` /
    ``parse_baudrate``, ``req_output_configuration``, ``set_output_configuration(entries)`` /
    ``parse_output_configuration``, ``req_data``, ``set_period``, ``set_output_mode``,
    ``set_output_settings``, ``set_output_skip_factor`` / ``parse_u16`` ``parse_u32``,
    ``set_string_output_type``; ``parse_error(payload) -> (code, meaning, extra)``.
Messages sent by the device (for the emulator)
    ``wakeup``, ``ack``, ``device_id_reply``, ``product_code_reply``, ``firmware_rev_reply``,
    ``hardware_version_reply``, ``configuration_reply``, ``baudrate_reply``,
    ``output_configuration_reply``, ``error_reply``, ``mtdata2_frame``, ``mtdata_frame``.
"""

from __future__ import annotations

import logging
import struct
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from enum import Enum
from operator import itemgetter
from typing import TYPE_CHECKING, Any

from .errors import ChecksumError, FrameError, XbusError
from .protocol import (
    BAUD_CODES,
    BAUD_RATES,
    BID_MASTER,
    BIDS_ACCEPTED,
    CONFIGURATION_SIZE,
    COORDINATE_SYSTEMS,
    DATA_ID_COORDINATE_MASK,
    DATA_ID_FULL_TYPE_MASK,
    DATA_ID_PRECISION_MASK,
    DATA_IDS,
    ERROR_CODES,
    EXTENDED_LENGTH,
    LEGACY_DATA_FORMATS,
    LEGACY_FIELDS,
    LEGACY_RECORD_FIELDS,
    MAX_PAYLOAD,
    MAX_SHORT_PAYLOAD,
    MID,
    OUTPUT_SETTINGS_DATA_FORMAT_MASK,
    PREAMBLE,
    PRECISIONS,
    DataType,
    LegacyField,
    ValueKind,
)

if TYPE_CHECKING:
    import numpy as np

log = logging.getLogger(__name__)

_FP1220_SCALE = float(1 << 20)
_FP1632_SCALE = float(1 << 32)


# ================================================================================================ frames


def checksum(body: bytes | bytearray | memoryview) -> int:
    """Checksum byte for ``body`` = BID, MID, LEN (and EXT LEN) and payload: makes the sum 0 mod 256."""
    return (-sum(body)) & 0xFF


@dataclass(frozen=True, slots=True)
class Frame:
    """One Xbus message.

    Attributes
    ----------
    bid : int
        Bus identifier, 0..255 (0xFF: master device).
    mid : int
        Message identifier, 0..255 (see ``recorder.protocol.MID``).
    payload : bytes
        DATA field, 0..2048 bytes.
    """

    bid: int
    mid: int
    payload: bytes

    def to_bytes(self) -> bytes:
        """The frame on the wire: preamble, header (extended length above 254 B), payload, checksum."""
        return build_frame(self.mid, self.payload, self.bid)


def build_frame(mid: int, payload: bytes = b"", bid: int = BID_MASTER) -> bytes:
    """Bytes of one frame with ``mid`` and ``payload`` (extended length when the payload exceeds 254 B).

    Raises
    ------
    XbusError
        If ``mid`` or ``bid`` is outside 0..255 or the payload is longer than 2048 bytes.
    """
    if not 0 <= mid <= 0xFF or not 0 <= bid <= 0xFF:
        raise XbusError(f"MID and BID must be 0..255, got MID {mid!r}, BID {bid!r}")
    n = len(payload)
    if n > MAX_PAYLOAD:
        raise XbusError(f"payload of {n} bytes exceeds the Xbus maximum of {MAX_PAYLOAD}")
    if n <= MAX_SHORT_PAYLOAD:
        head = bytes((bid, mid, n))
    else:
        head = bytes((bid, mid, EXTENDED_LENGTH, n >> 8, n & 0xFF))
    body = head + bytes(payload)
    return bytes((PREAMBLE,)) + body + bytes((checksum(body),))


def parse_frame(data: bytes | bytearray | memoryview) -> Frame:
    """Parse exactly one frame.

    Raises
    ------
    FrameError
        Wrong preamble, extended length above 2048, truncated frame, or bytes after the checksum.
    ChecksumError
        The checksum does not make the bytes after the preamble sum to 0 mod 256.
    """
    data = bytes(data)
    n = len(data)
    if n < 5:
        raise FrameError(f"truncated frame: {n} bytes, a frame has at least 5")
    if data[0] != PREAMBLE:
        raise FrameError(f"frame starts with 0x{data[0]:02X}, expected preamble 0x{PREAMBLE:02X}")
    length = data[3]
    head = 4
    if length == EXTENDED_LENGTH:
        if n < 7:
            raise FrameError(f"truncated extended-length frame: {n} bytes")
        length = (data[4] << 8) | data[5]
        head = 6
        if length > MAX_PAYLOAD:
            raise FrameError(f"extended length {length} exceeds the maximum of {MAX_PAYLOAD}")
    total = head + length + 1
    if n < total:
        raise FrameError(f"truncated frame: {n} bytes, header announces {total}")
    if n > total:
        raise FrameError(f"{n - total} bytes after the end of a {total}-byte frame")
    if sum(data[1:]) & 0xFF:
        raise ChecksumError(checksum(data[1:-1]), data[-1], data[2])
    return Frame(data[1], data[2], data[head:-1])


# ====================================================================================== stream splitting


class ErrorPolicy(Enum):
    """What a splitter does with bytes that are not a valid frame."""

    COUNT = "count"
    """Live recording: count the error, skip the false preamble or junk, resync, go on."""
    RAISE = "raise"
    """Offline tests: raise ``ChecksumError`` / ``FrameError`` on the first byte that is not a frame."""


@dataclass
class StreamStats:
    """Diagnostics of splitting a byte stream into frames.

    Attributes
    ----------
    frames : int
        Valid frames found.
    bytes_skipped : int
        Bytes discarded (junk, false preambles, bad frames' first bytes, a truncated tail at close).
    checksum_errors : int
        Candidate frames whose checksum failed.
    bid_errors : int
        Preambles followed by a BID a stand-alone MT never sends (not 0xFF or 0x01).
    length_errors : int
        Candidate frames whose extended length exceeded 2048 bytes.
    resyncs : int
        Runs of discarded bytes (each ends where a valid frame starts again, or at the end).
    truncated : int
        Candidate frames cut off by the end of the stream (only at ``close`` / ``split_stream``); their
        first bytes are counted in ``bytes_skipped`` and the rest rescanned.
    """

    frames: int = 0
    bytes_skipped: int = 0
    checksum_errors: int = 0
    bid_errors: int = 0
    length_errors: int = 0
    resyncs: int = 0
    truncated: int = 0


class _Scanner:
    """The framing state machine shared by ``FrameSplitter`` and the stream decoders."""

    def __init__(self, policy: ErrorPolicy, stats: StreamStats) -> None:
        self.policy = policy
        self.stats = stats
        self.in_resync = False
        self.offset = 0  # absolute stream offset of buf[0], for error messages

    def _skip(self, k: int) -> None:
        self.stats.bytes_skipped += k
        if not self.in_resync:
            self.stats.resyncs += 1
            self.in_resync = True

    def scan(
        self,
        buf: bytes | bytearray,
        pos: int,
        final: bool,
        emit: Callable[[int, int, int], None],
        limit: int = -1,
    ) -> int:
        """Find frames in ``buf[pos:]``; call ``emit(frame_start, payload_start, payload_len)`` for each.

        Returns the position of the first byte not consumed (an incomplete candidate frame, unless
        ``final``, in which case everything is consumed), or the end of the ``limit``-th frame emitted.
        """
        stats = self.stats
        raising = self.policy is ErrorPolicy.RAISE
        n = len(buf)
        i = pos
        find = buf.find
        while i < n:
            j = find(PREAMBLE, i)
            if j < 0:
                j = n
            if j > i:
                if raising:
                    raise FrameError(
                        f"{j - i} bytes without a preamble at stream offset {self.offset + i} "
                        f"(first 0x{buf[i]:02X})"
                    )
                self._skip(j - i)
                i = j
                if i >= n:
                    break
            avail = n - i
            if avail >= 2 and buf[i + 1] not in BIDS_ACCEPTED:
                stats.bid_errors += 1
                if raising:
                    raise FrameError(
                        f"BID 0x{buf[i + 1]:02X} after a preamble at stream offset {self.offset + i}"
                    )
                self._skip(1)
                i += 1
                continue
            length = buf[i + 3] if avail >= 4 else -1
            head = 4
            if length == EXTENDED_LENGTH:
                if avail >= 6:
                    length = (buf[i + 4] << 8) | buf[i + 5]
                    head = 6
                    if length > MAX_PAYLOAD:
                        stats.length_errors += 1
                        if raising:
                            raise FrameError(
                                f"extended length {length} > {MAX_PAYLOAD} at stream offset {self.offset + i}"
                            )
                        self._skip(1)
                        i += 1
                        continue
                else:
                    length = -1
            end = i + head + length + 1
            if length < 0 or end > n:
                if not final:
                    break
                if raising:
                    raise FrameError(f"truncated frame of {avail} bytes at stream offset {self.offset + i}")
                stats.truncated += 1
                self._skip(1)
                i += 1
                continue
            if sum(buf[i + 1 : end]) & 0xFF:
                stats.checksum_errors += 1
                if raising:
                    raise ChecksumError(checksum(buf[i + 1 : end - 1]), buf[end - 1], buf[i + 2])
                self._skip(1)
                i += 1
                continue
            emit(i, i + head, length)
            stats.frames += 1
            self.in_resync = False
            i = end
            limit -= 1
            if limit == 0:
                break
        return i


class FrameSplitter:
    """Push-style splitter of an Xbus byte stream into frames, with a bounded buffer.

    ``feed(chunk)`` returns the frames completed by ``chunk``. Junk is skipped up to the next
    preamble; a preamble followed by a BID other than 0xFF / 0x01, an extended length above 2048 or
    a bad checksum is a false preamble: the splitter skips that one byte and rescans from the next.
    At most one incomplete frame (< 2055 bytes) stays buffered between calls.

    Parameters
    ----------
    policy : ErrorPolicy
        ``COUNT`` (default) counts errors and resyncs; ``RAISE`` raises on the first bad byte.
    """

    def __init__(self, policy: ErrorPolicy = ErrorPolicy.COUNT) -> None:
        self.policy = policy
        self.stats = StreamStats()
        self._scanner = _Scanner(policy, self.stats)
        self._buf = bytearray()

    @property
    def frames(self) -> int:
        """Valid frames returned so far."""
        return self.stats.frames

    @property
    def bytes_skipped(self) -> int:
        """Bytes discarded so far (junk, false preambles, a truncated tail at ``close``)."""
        return self.stats.bytes_skipped

    @property
    def checksum_errors(self) -> int:
        """Candidate frames rejected for their checksum."""
        return self.stats.checksum_errors

    @property
    def length_errors(self) -> int:
        """Candidate frames rejected for an extended length above 2048."""
        return self.stats.length_errors

    @property
    def resyncs(self) -> int:
        """Runs of discarded bytes."""
        return self.stats.resyncs

    @property
    def pending(self) -> int:
        """Bytes buffered: the start of a frame not yet complete (always < 2055)."""
        return len(self._buf)

    def feed(self, chunk: bytes | bytearray | memoryview) -> list[Frame]:
        """Add ``chunk`` to the stream; return the frames it completes, in order."""
        buf = self._buf
        buf += chunk
        out: list[Frame] = []
        append = out.append

        def emit(frame: int, start: int, length: int) -> None:
            append(Frame(buf[frame + 1], buf[frame + 2], bytes(buf[start : start + length])))

        try:
            used = self._scanner.scan(buf, 0, False, emit)
        except Exception:
            self._buf = bytearray()
            raise
        del buf[:used]
        self._scanner.offset += used
        return out

    def close(self) -> list[Frame]:
        """End of stream: resolve the buffered bytes (a truncated tail is skipped and counted)."""
        buf = self._buf
        out: list[Frame] = []

        def emit(frame: int, start: int, length: int) -> None:
            out.append(Frame(buf[frame + 1], buf[frame + 2], bytes(buf[start : start + length])))

        used = self._scanner.scan(buf, 0, True, emit)
        self._scanner.offset += used
        self._buf = bytearray()
        return out


def split_stream(
    data: bytes | bytearray, policy: ErrorPolicy = ErrorPolicy.COUNT
) -> tuple[list[Frame], StreamStats]:
    """Split a whole capture into frames; the tail is resolved as by ``FrameSplitter.close``."""
    stats = StreamStats()
    out: list[Frame] = []
    append = out.append
    buf = bytes(data)

    def emit(frame: int, start: int, length: int) -> None:
        append(Frame(buf[frame + 1], buf[frame + 2], buf[start : start + length]))

    _Scanner(policy, stats).scan(buf, 0, True, emit)
    return out, stats


# ============================================================================================ MTData2


def describe_data_id(data_id: int) -> str:
    """Human name of a data id with its format, e.g. ``EulerAngles(ENU,Float32)`` or ``0x7010``."""
    dtype = DATA_IDS.get(data_id & DATA_ID_FULL_TYPE_MASK)
    if dtype is None:
        return f"0x{data_id:04X}"
    parts = []
    if dtype.coordinate_system:
        parts.append(COORDINATE_SYSTEMS.get(data_id & DATA_ID_COORDINATE_MASK, "?"))
    if dtype.kind is ValueKind.REAL:
        parts.append(PRECISIONS[data_id & DATA_ID_PRECISION_MASK].name)
    return f"{dtype.name}({','.join(parts)})" if parts else dtype.name


def hex_key(data_id: int) -> str:
    """Key under which an unknown (or malformed) data id's raw bytes are reported: ``"0x7010"``."""
    return f"0x{data_id:04X}"


def iter_packets(payload: bytes) -> Iterator[tuple[int, bytes]]:
    """Yield ``(data_id, data)`` for each packet of an MTData2 payload.

    Raises
    ------
    FrameError
        If a packet header or its data runs past the end of the payload.
    """
    i = 0
    n = len(payload)
    while i < n:
        if i + 3 > n:
            raise FrameError(f"MTData2 packet header truncated at offset {i} of {n}")
        size = payload[i + 2]
        end = i + 3 + size
        if end > n:
            raise FrameError(
                f"MTData2 packet 0x{(payload[i] << 8) | payload[i + 1]:04X} of {size} bytes at offset {i} "
                f"runs past the {n}-byte payload"
            )
        yield (payload[i] << 8) | payload[i + 1], payload[i + 3 : end]
        i = end


def _real_fmt(precision: int, count: int) -> str:
    return {0: "f", 1: "i", 2: "Ih", 3: "d"}[precision] * count


def _data_size(dtype: DataType, data_id: int) -> int | None:
    """Fixed size in bytes of a packet of ``dtype`` (None for records with repeated items)."""
    if dtype.kind is ValueKind.REAL:
        return dtype.count * PRECISIONS[data_id & DATA_ID_PRECISION_MASK].size
    if dtype.item_fmt:
        return None
    return struct.calcsize(">" + dtype.fmt)


# A decoded packet is produced by a "step": (key, kind code, start, stop, extra) over the tuple unpacked
# by the layout's Struct. Kind codes: 0 int scalar, 1 float scalar, 2 float tuple, 3 fp1220 scalar,
# 4 fp1220 tuple, 5 fp1632 scalar, 6 fp1632 tuple, 7 record, 8 raw bytes, 9 record with items.
_Step = tuple[str, int, int, int, Any]


@dataclass(frozen=True)
class _Layout:
    """A compiled MTData2 layout: one Struct for the whole payload and the steps building the dict."""

    key: tuple[tuple[int, int], ...]
    unpack: Callable[[bytes], tuple[Any, ...]]
    steps: tuple[_Step, ...]
    check: Callable[[bytes], Any] | None
    expected: Any
    header_pos: tuple[int, ...]
    expected_header: tuple[int, ...]


def _compile_layout(key: tuple[tuple[int, int], ...]) -> _Layout:
    fmt = [">"]
    steps: list[_Step] = []
    header_pos: list[int] = []
    header_val: list[int] = []
    idx = 0
    off = 0
    seen: set[str] = set()
    for data_id, size in key:
        header_pos += [off, off + 1, off + 2]
        header_val += [data_id >> 8, data_id & 0xFF, size]
        fmt.append("3x")
        off += 3 + size
        dtype = DATA_IDS.get(data_id & DATA_ID_FULL_TYPE_MASK)
        expected = None if dtype is None else _data_size(dtype, data_id)
        name = dtype.name if dtype is not None else ""
        if dtype is None or (expected is not None and expected != size) or name in seen:
            if dtype is not None and name not in seen:
                log.debug("MTData2 id 0x%04X has %d bytes, expected %s: kept raw", data_id, size, expected)
            fmt.append(f"{size}s")
            steps.append((hex_key(data_id), 8, idx, idx + 1, None))
            idx += 1
            continue
        seen.add(name)
        if dtype.kind is ValueKind.INTEGER:
            fmt.append(dtype.fmt)
            steps.append((name, 0, idx, idx + 1, None))
            idx += 1
        elif dtype.kind is ValueKind.REAL:
            precision = data_id & DATA_ID_PRECISION_MASK
            fmt.append(_real_fmt(precision, dtype.count))
            width = 2 if precision == 2 else 1
            stop = idx + width * dtype.count
            code = {0: 1, 1: 3, 2: 5, 3: 1}[precision] + (1 if dtype.count > 1 else 0)
            steps.append((name, code, idx, stop, None))
            idx = stop
        elif expected is not None:
            fmt.append(dtype.fmt)
            stop = idx + len(dtype.fields)
            steps.append((name, 7, idx, stop, dtype.fields))
            idx = stop
        else:
            head = struct.calcsize(">" + dtype.fmt)
            item = struct.calcsize(">" + dtype.item_fmt)
            if (size - head) % item or size < head:
                fmt.append(f"{size}s")
                steps.append((hex_key(data_id), 8, idx, idx + 1, None))
                idx += 1
                seen.discard(name)
                continue
            n_items = (size - head) // item
            fmt.append(dtype.fmt + dtype.item_fmt * n_items)
            stop = idx + len(dtype.fields) + n_items * len(dtype.item_fields)
            steps.append((name, 9, idx, stop, dtype))
            idx = stop
    st = struct.Struct("".join(fmt))
    check = itemgetter(*header_pos) if len(header_pos) > 1 else None
    expected_hdr: Any = tuple(header_val) if len(header_pos) > 1 else None
    return _Layout(key, st.unpack, tuple(steps), check, expected_hdr, tuple(header_pos), tuple(header_val))


def _walk_layout(payload: bytes) -> tuple[tuple[int, int], ...]:
    key = []
    i = 0
    n = len(payload)
    while i < n:
        if i + 3 > n:
            raise FrameError(f"MTData2 packet header truncated at offset {i} of {n}")
        size = payload[i + 2]
        if i + 3 + size > n:
            raise FrameError(
                f"MTData2 packet 0x{(payload[i] << 8) | payload[i + 1]:04X} of {size} bytes at offset {i} "
                f"runs past the {n}-byte payload"
            )
        key.append(((payload[i] << 8) | payload[i + 1], size))
        i += 3 + size
    return tuple(key)


class _LayoutCache:
    """Compiled layouts, looked up by payload length then verified by the header bytes (bounded)."""

    MAX_LAYOUTS = 512

    def __init__(self) -> None:
        self.by_length: dict[int, list[_Layout]] = {}
        self.count = 0

    def get(self, payload: bytes) -> _Layout:
        candidates = self.by_length.get(len(payload))
        if candidates:
            for layout in candidates:
                if layout.check is None:
                    if _walk_layout(payload) == layout.key:
                        return layout
                elif layout.check(payload) == layout.expected:
                    return layout
        key = _walk_layout(payload)
        layout = _compile_layout(key)
        if self.count >= self.MAX_LAYOUTS:
            self.by_length.clear()
            self.count = 0
        self.by_length.setdefault(len(payload), []).insert(0, layout)
        self.count += 1
        return layout


_CACHE = _LayoutCache()


def _fp1632(values: tuple[Any, ...]) -> tuple[float, ...]:
    return tuple(values[k + 1] + values[k] / _FP1632_SCALE for k in range(0, len(values), 2))


def decode_mtdata2(payload: bytes) -> dict[str, object]:
    """Decode an MTData2 payload into ``{Xsens name: value}``.

    Integers are ``int``; real vectors are tuples of floats (a single real is a float) in the
    precision given by the id (Float32, Fp12.20, Fp16.32, Float64); ``UtcTime``, ``GnssPvtData`` and
    ``GnssSatInfo`` are dicts of named integer fields. Unknown ids, known ids of an unexpected size, and
    repeats of a name are kept as raw bytes under their hex id (``"0x7010"``).

    Raises
    ------
    FrameError
        If a packet runs past the end of the payload.
    """
    payload = bytes(payload)
    layout = _CACHE.get(payload)
    vals = layout.unpack(payload)
    out: dict[str, object] = {}
    for key, code, a, b, extra in layout.steps:
        if code == 0 or code == 1 or code == 8:
            out[key] = vals[a]
        elif code == 2:
            out[key] = vals[a:b]
        elif code == 3:
            out[key] = vals[a] / _FP1220_SCALE
        elif code == 4:
            out[key] = tuple(v / _FP1220_SCALE for v in vals[a:b])
        elif code == 5:
            out[key] = vals[a + 1] + vals[a] / _FP1632_SCALE
        elif code == 6:
            out[key] = _fp1632(vals[a:b])
        elif code == 7:
            out[key] = dict(zip(extra, vals[a:b], strict=True))
        else:
            dtype: DataType = extra
            nh = len(dtype.fields)
            rec: dict[str, object] = dict(zip(dtype.fields, vals[a : a + nh], strict=True))
            ni = len(dtype.item_fields)
            rec[dtype.items_key] = [
                dict(zip(dtype.item_fields, vals[k : k + ni], strict=True)) for k in range(a + nh, b, ni)
            ]
            out[key] = rec
    return out


def _encode_real(data_id: int, dtype: DataType, value: object) -> bytes:
    comps = (value,) if isinstance(value, int | float) else tuple(value)  # type: ignore[arg-type]
    if len(comps) != dtype.count:
        raise XbusError(f"{dtype.name} takes {dtype.count} components, got {len(comps)}: {value!r}")
    precision = data_id & DATA_ID_PRECISION_MASK
    try:
        if precision == 0:
            return struct.pack(f">{dtype.count}f", *comps)
        if precision == 3:
            return struct.pack(f">{dtype.count}d", *comps)
        if precision == 1:
            return struct.pack(f">{dtype.count}i", *(round(float(c) * _FP1220_SCALE) for c in comps))
        out = bytearray()
        for c in comps:
            x = round(float(c) * _FP1632_SCALE)
            out += struct.pack(">Ih", x & 0xFFFFFFFF, x >> 32)
        return bytes(out)
    except (struct.error, OverflowError, TypeError, ValueError) as exc:
        raise XbusError(
            f"cannot encode {dtype.name} value {value!r} as {PRECISIONS[precision].name}: {exc}"
        ) from exc


def _encode_record(dtype: DataType, value: object) -> bytes:
    if not isinstance(value, dict):
        raise XbusError(f"{dtype.name} takes a dict of {', '.join(dtype.fields)}, got {value!r}")
    try:
        out = struct.pack(">" + dtype.fmt, *(value[f] for f in dtype.fields))
        if dtype.item_fmt:
            for item in value.get(dtype.items_key, []):
                out += struct.pack(">" + dtype.item_fmt, *(item[f] for f in dtype.item_fields))
    except (KeyError, struct.error, TypeError) as exc:
        raise XbusError(f"cannot encode {dtype.name} value {value!r}: {exc}") from exc
    return out


def encode_packet(data_id: int, value: object) -> bytes:
    """One MTData2 packet: ``DataID (U2) Size (U1) Data``; unknown ids take their raw ``bytes``."""
    if not 0 <= data_id <= 0xFFFF:
        raise XbusError(f"data id must be 0..0xFFFF, got {data_id!r}")
    dtype = DATA_IDS.get(data_id & DATA_ID_FULL_TYPE_MASK)
    if isinstance(value, bytes | bytearray):
        data = bytes(value)
    elif dtype is None:
        raise XbusError(f"unknown data id 0x{data_id:04X}: give its raw bytes, got {value!r}")
    elif dtype.kind is ValueKind.REAL:
        data = _encode_real(data_id, dtype, value)
    elif dtype.kind is ValueKind.INTEGER:
        try:
            data = struct.pack(">" + dtype.fmt, value)
        except struct.error as exc:
            raise XbusError(f"cannot encode {dtype.name} value {value!r} as {dtype.fmt}: {exc}") from exc
    else:
        data = _encode_record(dtype, value)
    if len(data) > 0xFF:
        raise XbusError(f"packet 0x{data_id:04X} of {len(data)} bytes exceeds the 255-byte packet size")
    return struct.pack(">HB", data_id, len(data)) + data


def encode_mtdata2(packets: Sequence[tuple[int, object]]) -> bytes:
    """MTData2 payload from ``[(data_id, value), ...]``, the inverse of ``decode_mtdata2``.

    Values as ``decode_mtdata2`` returns them (int, float, tuple of floats, dict of fields), or raw
    ``bytes`` for any id. Reals are rounded to the id's precision.

    Raises
    ------
    XbusError
        If a value does not fit its id (wrong component count, out of range for the format).
    """
    return b"".join(encode_packet(data_id, value) for data_id, value in packets)


def mtdata2_frame(packets: Sequence[tuple[int, object]]) -> bytes:
    """A complete MTData2 (0x36) frame from ``[(data_id, value), ...]``."""
    return build_frame(MID.MTDATA2, encode_mtdata2(packets))


# ------------------------------------------------------------------------------------- batch decoding

_NUMPY_INT = {"B": "u1", "H": ">u2", "I": ">u4", "b": "i1", "h": ">i2", "i": ">i4"}


@dataclass(frozen=True)
class MTData2Batch:
    """Samples of many MTData2 frames as arrays, one per field name (int and real types only).

    Attributes
    ----------
    n_frames : int
        Number of MTData2 frames, N.
    fields : dict of str to ndarray
        Integer types: shape (N,), int64, -1 where absent. Real types: shape (N,) for one component or
        (N, K) for K components, float64 (Float32 values widened exactly), NaN where absent.
    present : dict of str to ndarray
        Shape (N,) bool per field name: whether that frame carried the field.
    unknown : dict of str to int
        Hex data id -> number of frames that carried it raw (unknown ids, records, odd sizes).
    """

    n_frames: int
    fields: dict[str, np.ndarray]
    present: dict[str, np.ndarray]
    unknown: dict[str, int] = field(default_factory=dict)

    def _get(self, name: str) -> np.ndarray:
        if name not in self.fields:
            raise KeyError(f"no {name} in this stream; fields are {sorted(self.fields)}")
        return self.fields[name]

    @property
    def packet_counter(self) -> np.ndarray:
        """PacketCounter, shape (N,), int64."""
        return self._get("PacketCounter")

    @property
    def sample_time_fine(self) -> np.ndarray:
        """SampleTimeFine in 0.1 ms ticks, shape (N,), int64."""
        return self._get("SampleTimeFine")

    @property
    def acc(self) -> np.ndarray:
        """Acceleration in the sensor frame, m/s^2, shape (N, 3)."""
        return self._get("Acceleration")

    @property
    def gyr(self) -> np.ndarray:
        """RateOfTurn in the sensor frame, rad/s, shape (N, 3)."""
        return self._get("RateOfTurn")

    @property
    def mag(self) -> np.ndarray:
        """MagneticField in the sensor frame, a.u., shape (N, 3)."""
        return self._get("MagneticField")

    @property
    def status(self) -> np.ndarray:
        """StatusWord (or StatusByte when only that was sent), shape (N,), int64."""
        return self.fields["StatusWord"] if "StatusWord" in self.fields else self._get("StatusByte")


def _hop(buf: bytes, pos: int, frame_starts: list[int], payload_starts: list[int], lengths: list[int]) -> int:
    """Follow frame lengths from ``pos`` without checking checksums; stop at the first anomaly."""
    n = len(buf)
    add_frame = frame_starts.append
    add_payload = payload_starts.append
    add_length = lengths.append
    while pos + 4 <= n and buf[pos] == PREAMBLE:
        length = buf[pos + 3]
        head = 4
        if length == EXTENDED_LENGTH:
            if pos + 6 > n:
                break
            length = (buf[pos + 4] << 8) | buf[pos + 5]
            head = 6
            if length > MAX_PAYLOAD:
                break
        end = pos + head + length + 1
        if end > n:
            break
        add_frame(pos)
        add_payload(pos + head)
        add_length(length)
        pos = end
    return pos


def _fast_frames(
    buf: bytes, policy: ErrorPolicy, stats: StreamStats
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frames of a whole capture as arrays ``(frame_starts, payload_starts, lengths)``, int64.

    Same frames and counters as ``split_stream``: runs of well-formed frames are followed by their
    lengths and their checksums verified at once with numpy; at the first bad frame or junk the exact
    scanner takes over until it has found the next good frame.
    """
    import numpy as np

    arr = np.frombuffer(buf, dtype=np.uint8)
    scanner = _Scanner(policy, stats)
    fs: list[np.ndarray] = []
    ps: list[np.ndarray] = []
    ls: list[np.ndarray] = []
    n = len(buf)
    pos = 0
    found: list[tuple[int, int, int]] = []

    def emit(frame: int, start: int, length: int) -> None:
        found.append((frame, start, length))

    while pos < n:
        frame_starts: list[int] = []
        payload_starts: list[int] = []
        lengths: list[int] = []
        stop = _hop(buf, pos, frame_starts, payload_starts, lengths)
        if frame_starts:
            f = np.asarray(frame_starts, dtype=np.int64)
            p = np.asarray(payload_starts, dtype=np.int64)
            ln = np.asarray(lengths, dtype=np.int64)
            bounds = np.empty(2 * len(f), dtype=np.int64)
            bounds[0::2] = f + 1
            bounds[1::2] = p + ln + 1
            if bounds[-1] == n:  # reduceat's last segment runs to the end of the array anyway
                bounds = bounds[:-1]
            sums = np.add.reduceat(arr, bounds, dtype=np.uint8)[0::2]  # uint8 arithmetic: sum mod 256
            bad = np.flatnonzero((sums != 0) | ~np.isin(arr[f + 1], BIDS_ACCEPTED))
            good = len(f) if bad.size == 0 else int(bad[0])
            if good:
                fs.append(f[:good])
                ps.append(p[:good])
                ls.append(ln[:good])
                stats.frames += good
                scanner.in_resync = False
            if good < len(f):
                stop = int(f[good])
        if stop >= n:
            break
        # An anomaly at ``stop``: let the exact scanner resync and emit the next good frame.
        found.clear()
        pos = scanner.scan(buf, stop, True, emit, limit=1)
        if found:
            fs.append(np.asarray([found[0][0]], dtype=np.int64))
            ps.append(np.asarray([found[0][1]], dtype=np.int64))
            ls.append(np.asarray([found[0][2]], dtype=np.int64))
    if not fs:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, empty
    return np.concatenate(fs), np.concatenate(ps), np.concatenate(ls)


def _group_layouts(
    arr: np.ndarray, buf: bytes, payload_starts: np.ndarray, lengths: np.ndarray
) -> tuple[list[tuple[_Layout, np.ndarray]], int]:
    """Group MTData2 payloads by layout, vectorized: per payload length, verify a candidate layout's
    header bytes on all remaining payloads at once. Returns the groups and the number of malformed
    payloads (packets not tiling the payload), which are left out."""
    import numpy as np

    groups: list[tuple[_Layout, np.ndarray]] = []
    malformed = 0
    cache = _LayoutCache()
    for length in np.unique(lengths):
        remaining = np.flatnonzero(lengths == length)
        while remaining.size:
            first = int(payload_starts[remaining[0]])
            try:
                layout = cache.get(buf[first : first + int(length)])
            except FrameError:
                malformed += 1
                remaining = remaining[1:]
                continue
            if not layout.key:
                match = np.ones(remaining.size, dtype=bool)
            else:
                pos = np.asarray(layout.header_pos, dtype=np.int64)
                want = np.asarray(layout.expected_header, dtype=np.uint8)
                hdr = arr[payload_starts[remaining][:, None] + pos[None, :]]
                match = (hdr == want[None, :]).all(axis=1)
            groups.append((layout, remaining[match]))
            remaining = remaining[~match]
    return groups, malformed


def _batch_from_frames(buf: bytes, payload_starts: np.ndarray, lengths: np.ndarray) -> MTData2Batch:
    import numpy as np

    n = len(payload_starts)
    arr = np.frombuffer(buf, dtype=np.uint8)
    fields: dict[str, np.ndarray] = {}
    present: dict[str, np.ndarray] = {}
    unknown: dict[str, int] = {}
    groups, malformed = _group_layouts(arr, buf, payload_starts, lengths)
    if malformed:
        unknown["malformed"] = malformed
    for layout, members in groups:
        rows = payload_starts[members]
        off = 0
        names_here: set[str] = set()
        for data_id, size in layout.key:
            data_off = off + 3
            off += 3 + size
            dtype = DATA_IDS.get(data_id & DATA_ID_FULL_TYPE_MASK)
            if (
                dtype is None
                or dtype.kind is ValueKind.RECORD
                or dtype.name in names_here
                or _data_size(dtype, data_id) != size
            ):
                unknown[hex_key(data_id)] = unknown.get(hex_key(data_id), 0) + len(members)
                continue
            names_here.add(dtype.name)
            raw = arr[rows[:, None] + np.arange(data_off, data_off + size)]
            values: np.ndarray
            if dtype.kind is ValueKind.INTEGER:
                values = raw.view(_NUMPY_INT[dtype.fmt])[:, 0].astype(np.int64)
                if dtype.name not in fields:
                    fields[dtype.name] = np.full(n, -1, dtype=np.int64)
                    present[dtype.name] = np.zeros(n, dtype=bool)
            else:
                precision = data_id & DATA_ID_PRECISION_MASK
                if precision == 0:
                    values = raw.view(">f4").astype(np.float64)
                elif precision == 3:
                    values = raw.view(">f8").astype(np.float64)
                elif precision == 1:
                    values = raw.view(">i4").astype(np.float64) / _FP1220_SCALE
                else:
                    parts = raw.reshape(len(members), dtype.count, 6)
                    frac = np.ascontiguousarray(parts[:, :, :4]).view(">u4")[:, :, 0]
                    whole = np.ascontiguousarray(parts[:, :, 4:]).view(">i2")[:, :, 0]
                    values = whole.astype(np.float64) + frac.astype(np.float64) / _FP1632_SCALE
                if dtype.count == 1:
                    values = values[:, 0]
                if dtype.name not in fields:
                    shape = (n,) if dtype.count == 1 else (n, dtype.count)
                    fields[dtype.name] = np.full(shape, np.nan)
                    present[dtype.name] = np.zeros(n, dtype=bool)
            fields[dtype.name][members] = values
            present[dtype.name][members] = True
    return MTData2Batch(n, fields, present, unknown)


def decode_mtdata2_stream(
    data: bytes | bytearray, policy: ErrorPolicy = ErrorPolicy.COUNT
) -> tuple[MTData2Batch, StreamStats]:
    """Split a capture and decode all its MTData2 frames into arrays (the recorder's fast path).

    Frames and counters are exactly those of ``split_stream``; checksums are verified with numpy and
    frames of one layout (the same sequence of (id, size)) are decoded together. Frames of other MIDs
    are counted in ``stats.frames`` only. Malformed MTData2 payloads (a packet running past the end)
    are skipped and counted under ``unknown["malformed"]``.
    """
    import numpy as np

    stats = StreamStats()
    buf = bytes(data)
    frame_starts, payload_starts, lengths = _fast_frames(buf, policy, stats)
    is_mtdata2 = np.frombuffer(buf, dtype=np.uint8)[frame_starts + 2] == MID.MTDATA2
    return _batch_from_frames(buf, payload_starts[is_mtdata2], lengths[is_mtdata2]), stats


# ========================================================================================= Legacy MTData


@dataclass(frozen=True)
class LegacyLayout:
    """Layout of legacy MTData (0x32) messages, from the output mode and settings (SetOutputMode 0xD0,
    SetOutputSettings 0xD2; Configuration offsets 104 and 106).

    Attributes
    ----------
    output_mode : int
        U2 bit mask (``recorder.protocol.OUTPUT_MODE_BITS``).
    output_settings : int
        U4 settings (timestamp bits 1-0, orientation bits 3-2, disable acc/gyr/mag bits 4/5/6,
        data format bits 9-8, disable AIN1/AIN2 bits 10/11, NED bit 31).
    """

    output_mode: int
    output_settings: int

    @classmethod
    def from_configuration(cls, config: Configuration) -> LegacyLayout:
        """The layout a device in legacy mode uses, from its Configuration reply."""
        return cls(config.output_mode, config.output_settings)

    @property
    def precision(self) -> int:
        """MTData2 precision code of the real fields (0 Float32, 1 Fp12.20)."""
        bits = self.output_settings & OUTPUT_SETTINGS_DATA_FORMAT_MASK
        if bits not in LEGACY_DATA_FORMATS:
            raise XbusError(f"legacy data format bits 0x{bits:04X} are not supported (only float and 12.20)")
        return LEGACY_DATA_FORMATS[bits]

    @property
    def fields(self) -> tuple[LegacyField, ...]:
        """The fields present, in wire order."""
        mode, settings = self.output_mode, self.output_settings
        return tuple(
            f
            for f in LEGACY_FIELDS
            if (f.mode_bit == 0 or mode & f.mode_bit) and (settings & f.settings_mask) == f.settings_value
        )

    def _struct(self) -> struct.Struct:
        precision = self.precision
        parts = [">"]
        for f in self.fields:
            parts.append(_real_fmt(precision, f.count) if f.kind is ValueKind.REAL else f.fmt)
        return struct.Struct("".join(parts))

    @property
    def size(self) -> int:
        """Payload length of one MTData message, bytes."""
        return self._struct().size


def decode_mtdata(payload: bytes, layout: LegacyLayout) -> dict[str, object]:
    """Decode a legacy MTData (0x32) payload with ``layout``.

    Returns ``{name: value}`` with the names of ``recorder.protocol.LEGACY_FIELDS`` (reals as float
    or tuple of floats, ``Raw`` as a tuple of 10 ints, records as dicts).

    Raises
    ------
    FrameError
        If the payload length differs from the layout's.
    """
    st = layout._struct()
    if len(payload) != st.size:
        raise FrameError(
            f"legacy MTData of {len(payload)} bytes, layout mode 0x{layout.output_mode:04X} "
            f"settings 0x{layout.output_settings:08X} needs {st.size}"
        )
    vals = st.unpack(payload)
    precision = layout.precision
    out: dict[str, object] = {}
    i = 0
    for f in layout.fields:
        if f.kind is ValueKind.REAL:
            comps = vals[i : i + f.count]
            i += f.count
            reals = tuple(c / _FP1220_SCALE for c in comps) if precision == 1 else comps
            out[f.name] = reals[0] if f.count == 1 else reals
        elif f.kind is ValueKind.RECORD:
            names = LEGACY_RECORD_FIELDS[f.name]
            out[f.name] = dict(zip(names, vals[i : i + len(names)], strict=True))
            i += len(names)
        else:
            out[f.name] = vals[i] if f.count == 1 else vals[i : i + f.count]
            i += f.count
    return out


def encode_mtdata(values: dict[str, object], layout: LegacyLayout) -> bytes:
    """Legacy MTData payload from ``{name: value}`` (every field of ``layout`` required)."""
    precision = layout.precision
    flat: list[object] = []
    for f in layout.fields:
        if f.name not in values:
            raise XbusError(f"legacy MTData layout needs {f.name}; got {sorted(values)}")
        v = values[f.name]
        if f.kind is ValueKind.REAL:
            comps = (v,) if isinstance(v, int | float) else tuple(v)  # type: ignore[arg-type]
            if len(comps) != f.count:
                raise XbusError(f"{f.name} takes {f.count} components, got {v!r}")
            flat += [round(float(c) * _FP1220_SCALE) for c in comps] if precision == 1 else list(comps)
        elif f.kind is ValueKind.RECORD:
            if not isinstance(v, dict):
                raise XbusError(f"{f.name} takes a dict, got {v!r}")
            flat += [v[n] for n in LEGACY_RECORD_FIELDS[f.name]]
        else:
            flat += [v] if isinstance(v, int) else list(v)  # type: ignore[call-overload]
    try:
        return layout._struct().pack(*flat)
    except struct.error as exc:
        raise XbusError(f"cannot encode legacy MTData {values!r}: {exc}") from exc


def mtdata_frame(values: dict[str, object], layout: LegacyLayout) -> bytes:
    """A complete legacy MTData (0x32) frame."""
    return build_frame(MID.MTDATA, encode_mtdata(values, layout))


# ========================================================================================= Configuration

_CONFIG = struct.Struct(">IHHHHI8s8s32s32sHIHHI8s")


@dataclass(frozen=True)
class Configuration:
    """The 118-byte Configuration (0x0D) reply of the 1/10/100-series (LLCP Table 13).

    Attributes
    ----------
    master_device_id : int
        Device id of the master (U4).
    sampling_period : int
        In units of 1/115200 s (1152 = 100 Hz).
    output_skip_factor, syncin_mode, syncin_skip_factor : int
        U2 each.
    syncin_offset : int
        U4.
    date, time : bytes
        8 bytes each, as sent.
    reserved_host, reserved_client : bytes
        32 bytes each.
    number_of_devices : int
        U2 (1 for a stand-alone MT).
    device_id : int
        U4.
    mtdata2_length : int
        U2, length of the data message (legacy: MTData length).
    output_mode : int
        U2, legacy output mode (offset 104).
    output_settings : int
        U4, legacy output settings (offset 106).
    reserved : bytes
        Last 8 bytes.
    """

    master_device_id: int = 0
    sampling_period: int = 1152
    output_skip_factor: int = 0
    syncin_mode: int = 0
    syncin_skip_factor: int = 0
    syncin_offset: int = 0
    date: bytes = bytes(8)
    time: bytes = bytes(8)
    reserved_host: bytes = bytes(32)
    reserved_client: bytes = bytes(32)
    number_of_devices: int = 1
    device_id: int = 0
    mtdata2_length: int = 0
    output_mode: int = 0
    output_settings: int = 0
    reserved: bytes = bytes(8)

    @classmethod
    def from_payload(cls, payload: bytes) -> Configuration:
        """Parse a Configuration payload (118 bytes)."""
        if len(payload) != CONFIGURATION_SIZE:
            raise FrameError(f"Configuration payload has {len(payload)} bytes, expected {CONFIGURATION_SIZE}")
        return cls(*_CONFIG.unpack(payload))

    def to_payload(self) -> bytes:
        """The 118-byte payload."""
        try:
            return _CONFIG.pack(
                self.master_device_id,
                self.sampling_period,
                self.output_skip_factor,
                self.syncin_mode,
                self.syncin_skip_factor,
                self.syncin_offset,
                self.date,
                self.time,
                self.reserved_host,
                self.reserved_client,
                self.number_of_devices,
                self.device_id,
                self.mtdata2_length,
                self.output_mode,
                self.output_settings,
                self.reserved,
            )
        except struct.error as exc:
            raise XbusError(f"cannot encode {self!r}: {exc}") from exc

    @property
    def output_rate_hz(self) -> float:
        """Legacy output rate: 115200 / (period * (skip + 1)), Hz."""
        return 115200.0 / (max(self.sampling_period, 1) * (self.output_skip_factor + 1))


def parse_configuration(payload: bytes) -> Configuration:
    """Parse the Configuration (0x0D) reply payload."""
    return Configuration.from_payload(payload)


# ============================================================================================ messages


@dataclass(frozen=True)
class FirmwareRevision:
    """FirmwareRev (0x13) reply: major.minor.revision, plus build and SCM reference on 2020.A firmware."""

    major: int
    minor: int
    revision: int
    build: int | None = None
    scm_reference: int | None = None

    def __str__(self) -> str:
        tail = f" build {self.build} rev {self.scm_reference}" if self.build is not None else ""
        return f"{self.major}.{self.minor}.{self.revision}{tail}"


@dataclass(frozen=True)
class HardwareVersion:
    """HardwareVersion (0x1F) reply."""

    major: int
    minor: int


def _u(payload: bytes, fmt: str, what: str) -> tuple[Any, ...]:
    st = struct.Struct(">" + fmt)
    if len(payload) != st.size:
        raise FrameError(
            f"{what} payload has {len(payload)} bytes, expected {st.size}: {bytes(payload).hex()}"
        )
    return st.unpack(payload)


def _u16(value: int, what: str) -> bytes:
    if not 0 <= value <= 0xFFFF:
        raise XbusError(f"{what} must be 0..65535, got {value!r}")
    return struct.pack(">H", value)


def _u32(value: int, what: str) -> bytes:
    if not 0 <= value <= 0xFFFFFFFF:
        raise XbusError(f"{what} must be 0..0xFFFFFFFF, got {value!r}")
    return struct.pack(">I", value)


# --- host -> device


def wakeup_ack() -> bytes:
    """WakeUpAck (0x3F): keeps the MT in Config after its WakeUp."""
    return build_frame(MID.WAKEUP_ACK)


def goto_config() -> bytes:
    """GoToConfig (0x30); valid in both states, acked by 0x31."""
    return build_frame(MID.GOTO_CONFIG)


def goto_measurement() -> bytes:
    """GoToMeasurement (0x10), acked by 0x11."""
    return build_frame(MID.GOTO_MEASUREMENT)


def reset() -> bytes:
    """Reset (0x40), acked by 0x41; the MT then sends WakeUp again."""
    return build_frame(MID.RESET)


def restore_factory_defaults() -> bytes:
    """RestoreFactoryDef (0x0E), acked by 0x0F."""
    return build_frame(MID.RESTORE_FACTORY_DEF)


def req_device_id() -> bytes:
    """ReqDID (0x00); reply DeviceID (0x01), parse with ``parse_device_id``."""
    return build_frame(MID.REQ_DID)


def req_product_code() -> bytes:
    """ReqProductCode (0x1C); reply 0x1D, parse with ``parse_product_code``."""
    return build_frame(MID.REQ_PRODUCT_CODE)


def req_firmware_rev() -> bytes:
    """ReqFWRev (0x12); reply 0x13, parse with ``parse_firmware_rev``."""
    return build_frame(MID.REQ_FW_REV)


def req_hardware_version() -> bytes:
    """ReqHardwareVersion (0x1E); reply 0x1F, parse with ``parse_hardware_version``."""
    return build_frame(MID.REQ_HARDWARE_VERSION)


def req_configuration() -> bytes:
    """ReqConfiguration (0x0C); reply 0x0D, parse with ``Configuration.from_payload``."""
    return build_frame(MID.REQ_CONFIGURATION)


def req_baudrate() -> bytes:
    """ReqBaudrate (0x18, LEN 0); reply 0x19 with the code, parse with ``parse_baudrate``."""
    return build_frame(MID.REQ_BAUDRATE)


def set_baudrate(rate: int) -> bytes:
    """SetBaudrate (0x18, LEN 1) to ``rate`` bit/s; applied after the next Reset.

    Raises
    ------
    XbusError
        If ``rate`` has no baud code (see ``recorder.protocol.BAUD_CODES``).
    """
    if rate not in BAUD_CODES:
        raise XbusError(f"baud rate {rate!r} has no Xsens code; supported: {sorted(BAUD_CODES)}")
    return build_frame(MID.REQ_BAUDRATE, bytes((BAUD_CODES[rate],)))


def req_output_configuration() -> bytes:
    """ReqOutputConfiguration (0xC0, LEN 0); reply 0xC1, parse with ``parse_output_configuration``."""
    return build_frame(MID.SET_OUTPUT_CONFIGURATION)


def encode_output_configuration(entries: Sequence[tuple[int, int]]) -> bytes:
    """Payload of SetOutputConfiguration / its ack: ``DataID (U2) Frequency (U2)`` per entry."""
    if len(entries) > 32:
        raise XbusError(f"at most 32 output configuration entries, got {len(entries)}")
    out = bytearray()
    for data_id, freq in entries:
        if not 0 <= data_id <= 0xFFFF or not 0 <= freq <= 0xFFFF:
            raise XbusError(f"output configuration entry ({data_id!r}, {freq!r}) must be two U2 values")
        out += struct.pack(">HH", data_id, freq)
    return bytes(out)


def set_output_configuration(entries: Sequence[tuple[int, int]]) -> bytes:
    """SetOutputConfiguration (0xC0) with ``[(data_id, frequency_hz), ...]`` (0xFFFF: max / every message)."""
    payload = encode_output_configuration(entries)
    if not payload:
        raise XbusError("SetOutputConfiguration needs at least one entry (an empty list is the request)")
    return build_frame(MID.SET_OUTPUT_CONFIGURATION, payload)


def req_data() -> bytes:
    """ReqData (0x34): poll one data message."""
    return build_frame(MID.REQ_DATA)


def set_period(period: int) -> bytes:
    """Legacy SetPeriod (0x04), in 1/115200 s (1152 = 100 Hz)."""
    return build_frame(MID.SET_PERIOD, _u16(period, "period"))


def set_output_mode(mode: int) -> bytes:
    """Legacy SetOutputMode (0xD0), U2 bit mask."""
    return build_frame(MID.SET_OUTPUT_MODE, _u16(mode, "output mode"))


def set_output_settings(settings: int) -> bytes:
    """Legacy SetOutputSettings (0xD2), U4."""
    return build_frame(MID.SET_OUTPUT_SETTINGS, _u32(settings, "output settings"))


def set_output_skip_factor(skip: int) -> bytes:
    """Legacy SetOutputSkipFactor (0xD4), U2 (0xFFFF: only on ReqData)."""
    return build_frame(MID.SET_OUTPUT_SKIP_FACTOR, _u16(skip, "skip factor"))


def set_string_output_type(output_type: int = 0) -> bytes:
    """SetStringOutputType (0x8E), U2; 0 switches NMEA strings off (back to MTData2)."""
    return build_frame(MID.SET_STRING_OUTPUT_TYPE, _u16(output_type, "string output type"))


# --- reply parsers


def parse_device_id(payload: bytes) -> int:
    """DeviceID (0x01) payload (4 or 8 bytes, big-endian) -> device id."""
    if len(payload) not in (4, 8):
        raise FrameError(
            f"DeviceID payload has {len(payload)} bytes, expected 4 or 8: {bytes(payload).hex()}"
        )
    return int.from_bytes(payload, "big")


def parse_product_code(payload: bytes) -> str:
    """ProductCode (0x1D) payload (ASCII, at most 20 bytes, space or NUL padded) -> product code."""
    if len(payload) > 20:
        raise FrameError(f"ProductCode payload has {len(payload)} bytes, at most 20 expected")
    return bytes(payload).decode("ascii", errors="replace").rstrip(" \x00")


def parse_firmware_rev(payload: bytes) -> FirmwareRevision:
    """FirmwareRev (0x13) payload: 11 bytes (2020.A: major, minor, rev, build U4, SCM U4) or 3 bytes."""
    if len(payload) == 3:
        return FirmwareRevision(*_u(payload, "BBB", "FirmwareRev"))
    return FirmwareRevision(*_u(payload, "BBBII", "FirmwareRev"))


def parse_hardware_version(payload: bytes) -> HardwareVersion:
    """HardwareVersion (0x1F) payload: major, minor."""
    return HardwareVersion(*_u(payload, "BB", "HardwareVersion"))


def parse_baudrate(payload: bytes) -> int:
    """ReqBaudrateAck (0x19) or SetBaudrate (0x18) payload: 1-byte code -> rate in bit/s."""
    (code,) = _u(payload, "B", "baud rate")
    if code not in BAUD_RATES:
        raise XbusError(f"unknown baud code 0x{code:02X}; known: {sorted(BAUD_RATES)}")
    return BAUD_RATES[code]


def parse_output_configuration(payload: bytes) -> list[tuple[int, int]]:
    """SetOutputConfiguration / its ack (0xC1) payload -> ``[(data_id, frequency_hz), ...]``."""
    if len(payload) % 4:
        raise FrameError(f"output configuration payload of {len(payload)} bytes is not a multiple of 4")
    return [struct.unpack_from(">HH", payload, k) for k in range(0, len(payload), 4)]  # type: ignore[misc]


def parse_u16(payload: bytes) -> int:
    """A U2 reply or setting (period, output mode, skip factor, string output type)."""
    return int(_u(payload, "H", "U2")[0])


def parse_u32(payload: bytes) -> int:
    """A U4 reply or setting (output settings)."""
    return int(_u(payload, "I", "U4")[0])


def parse_error(payload: bytes) -> tuple[int, str, bytes]:
    """Error (0x42) payload -> ``(code, meaning, extra bytes)``; unknown codes get a generic meaning."""
    if not payload:
        raise FrameError("Error message without an error code")
    code = payload[0]
    meaning = ERROR_CODES.get(code, f"unknown error code {code}")
    return code, meaning, bytes(payload[1:])


# --- device -> host (emulator)


def wakeup() -> bytes:
    """WakeUp (0x3E), sent by the MT at power-up and after Reset."""
    return build_frame(MID.WAKEUP)


def ack(mid: int, payload: bytes = b"") -> bytes:
    """The acknowledge of a request with ``mid``: MID + 1."""
    return build_frame((mid + 1) & 0xFF, payload)


def device_id_reply(device_id: int, size: int = 4) -> bytes:
    """DeviceID (0x01) with a 4-byte (1/10/100-series) or 8-byte (600-series) id."""
    if size not in (4, 8) or not 0 <= device_id < 1 << (8 * size):
        raise XbusError(f"device id {device_id!r} does not fit {size} bytes (4 or 8)")
    return build_frame(MID.DEVICE_ID, device_id.to_bytes(size, "big"))


def product_code_reply(code: str) -> bytes:
    """ProductCode (0x1D), space padded to 20 bytes as real devices send it."""
    raw = code.encode("ascii")
    if len(raw) > 20:
        raise XbusError(f"product code {code!r} longer than 20 characters")
    return build_frame(MID.PRODUCT_CODE, raw.ljust(20, b" "))


def firmware_rev_reply(rev: FirmwareRevision) -> bytes:
    """FirmwareRev (0x13): 11 bytes if ``build`` is set, else the 3-byte form."""
    try:
        if rev.build is None:
            payload = struct.pack(">BBB", rev.major, rev.minor, rev.revision)
        else:
            payload = struct.pack(
                ">BBBII", rev.major, rev.minor, rev.revision, rev.build, rev.scm_reference or 0
            )
    except struct.error as exc:
        raise XbusError(f"cannot encode {rev!r}: {exc}") from exc
    return build_frame(MID.FIRMWARE_REV, payload)


def hardware_version_reply(version: HardwareVersion) -> bytes:
    """HardwareVersion (0x1F)."""
    if not (0 <= version.major <= 255 and 0 <= version.minor <= 255):
        raise XbusError(f"hardware version parts must be 0..255, got {version!r}")
    return build_frame(MID.HARDWARE_VERSION, bytes((version.major, version.minor)))


def configuration_reply(config: Configuration) -> bytes:
    """Configuration (0x0D), 118 bytes."""
    return build_frame(MID.CONFIGURATION, config.to_payload())


def baudrate_reply(rate: int) -> bytes:
    """ReqBaudrateAck (0x19) carrying the code of ``rate``."""
    if rate not in BAUD_CODES:
        raise XbusError(f"baud rate {rate!r} has no Xsens code")
    return build_frame(MID.REQ_BAUDRATE_ACK, bytes((BAUD_CODES[rate],)))


def output_configuration_reply(entries: Sequence[tuple[int, int]]) -> bytes:
    """OutputConfiguration (0xC1): the list the device actually uses."""
    return build_frame(MID.OUTPUT_CONFIGURATION, encode_output_configuration(entries))


def error_reply(code: int, extra: bytes = b"") -> bytes:
    """Error (0x42) with ``code`` and optional extra bytes (4 after code 0x28)."""
    if not 0 <= code <= 255:
        raise XbusError(f"error code must be 0..255, got {code!r}")
    return build_frame(MID.ERROR, bytes((code,)) + bytes(extra))
