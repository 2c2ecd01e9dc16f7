"""MTData2 (0x36): one payload to and from ``{Xsens name: value}``, packet by packet. No I/O.

``decode_mtdata2(payload)`` compiles each new layout (the sequence of (data id, size)) once into a single
``struct.Struct`` and a list of steps, and caches it; ``encode_mtdata2([(id, value), ...])`` is its inverse;
``iter_packets``, ``encode_packet``, ``mtdata2_frame``, ``describe_data_id``. The data ids are the table
``recorder.protocol.DATA_IDS``; real values are converted by their ``Precision`` (LLCP §5.3.6).
"""

from __future__ import annotations

import logging
import struct
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from operator import itemgetter
from typing import Any

from .errors import FrameError, XbusError
from .frames import build_frame
from .protocol import (
    COORDINATE_SYSTEMS,
    DATA_ID_COORDINATE_MASK,
    DATA_ID_FULL_TYPE_MASK,
    DATA_IDS,
    MID,
    DataType,
    Precision,
    ValueKind,
    precision_of,
)

log = logging.getLogger(__name__)


def describe_data_id(data_id: int) -> str:
    """Human name of a data id with its format, e.g. ``EulerAngles(ENU,Float32)`` or ``0x7010``."""
    dtype = DATA_IDS.get(data_id & DATA_ID_FULL_TYPE_MASK)
    if dtype is None:
        return f"0x{data_id:04X}"
    parts = []
    if dtype.coordinate_system:
        parts.append(COORDINATE_SYSTEMS.get(data_id & DATA_ID_COORDINATE_MASK, "?"))
    if dtype.kind is ValueKind.REAL:
        parts.append(precision_of(data_id).name)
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


def _data_size(dtype: DataType, data_id: int) -> int | None:
    """Fixed size in bytes of a packet of ``dtype`` (None for records with repeated items)."""
    if dtype.kind is ValueKind.REAL:
        return dtype.count * precision_of(data_id).size
    if dtype.item_fmt:
        return None
    return struct.calcsize(">" + dtype.fmt)


# A decoded packet is produced by a "step": (key, kind code, start, stop, extra) over the tuple unpacked
# by the layout's Struct. Kind codes: 0 one item as is (an integer, a float, raw bytes), 2 float tuple,
# 3 fixed-point scalar, 4 fixed-point tuple (extra: the scale), 5 two-item fixed-point scalar, 6 two-item
# fixed-point tuple (Fp16.32: fraction then integer part; extra: the scale), 7 record, 9 record with items.
# Real steps take their code from the id's ``Precision`` (``_real_step``), never from the precision bits.
_Step = tuple[str, int, int, int, Any]
_ITEM, _FLOATS, _FIXED, _FIXEDS, _SPLIT, _SPLITS, _RECORD, _RECORD_ITEMS = 0, 2, 3, 4, 5, 6, 7, 9


def _real_step(precision: Precision, count: int) -> int:
    """The step code decoding ``count`` components of ``precision``."""
    if precision.items == 2:
        return _SPLIT if count == 1 else _SPLITS
    if precision.fixed_point:
        return _FIXED if count == 1 else _FIXEDS
    return _ITEM if count == 1 else _FLOATS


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
            steps.append((hex_key(data_id), _ITEM, idx, idx + 1, None))
            idx += 1
            continue
        seen.add(name)
        if dtype.kind is ValueKind.INTEGER:
            fmt.append(dtype.fmt)
            steps.append((name, _ITEM, idx, idx + 1, None))
            idx += 1
        elif dtype.kind is ValueKind.REAL:
            precision = precision_of(data_id)
            fmt.append(precision.struct_format * dtype.count)
            stop = idx + precision.items * dtype.count
            steps.append((name, _real_step(precision, dtype.count), idx, stop, precision.scale))
            idx = stop
        elif expected is not None:
            fmt.append(dtype.fmt)
            stop = idx + len(dtype.fields)
            steps.append((name, _RECORD, idx, stop, dtype.fields))
            idx = stop
        else:
            head = struct.calcsize(">" + dtype.fmt)
            item = struct.calcsize(">" + dtype.item_fmt)
            if (size - head) % item or size < head:
                fmt.append(f"{size}s")
                steps.append((hex_key(data_id), _ITEM, idx, idx + 1, None))
                idx += 1
                seen.discard(name)
                continue
            n_items = (size - head) // item
            fmt.append(dtype.fmt + dtype.item_fmt * n_items)
            stop = idx + len(dtype.fields) + n_items * len(dtype.item_fields)
            steps.append((name, _RECORD_ITEMS, idx, stop, dtype))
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
        if code == _ITEM:
            out[key] = vals[a]
        elif code == _FLOATS:
            out[key] = vals[a:b]
        elif code == _FIXED:
            out[key] = vals[a] / extra
        elif code == _FIXEDS:
            out[key] = tuple(v / extra for v in vals[a:b])
        elif code == _SPLIT:
            out[key] = vals[a + 1] + vals[a] / extra
        elif code == _SPLITS:
            out[key] = tuple(vals[k + 1] + vals[k] / extra for k in range(a, b, 2))
        elif code == _RECORD:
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
    precision = precision_of(data_id)
    try:
        return struct.pack(">" + precision.struct_format * dtype.count, *precision.encode(comps))
    except (struct.error, OverflowError, TypeError, ValueError) as exc:
        raise XbusError(f"cannot encode {dtype.name} value {value!r} as {precision.name}: {exc}") from exc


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
