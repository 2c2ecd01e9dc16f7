"""MTData2 batch decoding: a whole capture to numpy arrays per field (the recorder's fast path). No I/O.

``decode_mtdata2_stream(data, policy) -> (MTData2Batch, StreamStats)`` finds the same frames and counts
as ``recorder.frames.split_stream``: runs of well-formed frames are followed by their lengths and their
checksums verified at once with ``np.add.reduceat`` (uint8 arithmetic), falling back to the exact scanner
at the first anomaly until it has resynced; MTData2 payloads are grouped by layout with a vectorized
header check (past ``_MAX_TRIES`` layouts of one length, the rest are walked packet by packet for all
frames at once, so the work stays linear in the number of layouts), and each field is gathered as a
big-endian numpy view converted by its ``Precision``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from .errors import FrameError
from .frames import ErrorPolicy, StreamStats, _Scanner
from .mtdata2 import _data_size, _Layout, _LayoutCache, hex_key
from .protocol import (
    BIDS_ACCEPTED,
    DATA_ID_FULL_TYPE_MASK,
    DATA_IDS,
    EXTENDED_LENGTH,
    MAX_PAYLOAD,
    MID,
    PREAMBLE,
    DataType,
    Precision,
    ValueKind,
    precision_of,
)

if TYPE_CHECKING:
    import numpy as np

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


def _reals(precision: Precision, raw: np.ndarray) -> np.ndarray:
    """Real components from their bytes: ``raw`` (M, K * size) uint8 -> (M, K) float64, as
    ``Precision.decode`` computes them (Float32 widened exactly)."""
    import numpy as np

    items = raw.view(np.dtype(precision.dtype))
    if precision.items == 2:  # Fp16.32: (fraction, integer part) per component
        fraction, integer = (items[name] for name in items.dtype.names or ())
        return integer.astype(np.float64) + fraction.astype(np.float64) / precision.scale
    values = items.astype(np.float64)
    return values / precision.scale if precision.fixed_point else values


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
            if good == len(f) and stop < n and buf[stop] != PREAMBLE:
                good -= 1  # no preamble follows the last frame: the scanner judges it (a false frame?)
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


_MAX_TRIES = 8
"""Candidate layouts tried per payload length before the rest go to the packet walk (``_walk_packets``)."""


def _group_layouts(
    arr: np.ndarray, buf: bytes, payload_starts: np.ndarray, lengths: np.ndarray
) -> tuple[list[tuple[_Layout, np.ndarray]], np.ndarray]:
    """Group MTData2 payloads by layout, vectorized: per payload length, verify a candidate layout's
    header bytes on all remaining payloads at once, for at most ``_MAX_TRIES`` candidates (a capture has
    a handful of layouts). Returns the groups and the payloads left over (more layouts of that length,
    or malformed), for ``_walk_packets``: the work stays linear in the number of distinct layouts."""
    import numpy as np

    groups: list[tuple[_Layout, np.ndarray]] = []
    left: list[np.ndarray] = []
    cache = _LayoutCache()
    order = np.argsort(lengths, kind="stable")
    sorted_lengths = lengths[order]
    cuts = np.flatnonzero(np.diff(sorted_lengths)) + 1
    for remaining in np.split(order, cuts) if order.size else []:
        length = int(lengths[remaining[0]])
        tries = 0
        while remaining.size:
            if tries == _MAX_TRIES:
                left.append(remaining)
                break
            tries += 1
            first = int(payload_starts[remaining[0]])
            try:
                layout = cache.get(buf[first : first + length])
            except FrameError:
                left.append(remaining[:1])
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
    rest = np.sort(np.concatenate(left)) if left else np.zeros(0, dtype=np.int64)
    return groups, rest


def _walk_packets(
    arr: np.ndarray, payload_starts: np.ndarray, lengths: np.ndarray, rows: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The packets of the payloads ``rows``, walked for all of them at once, one packet per step.

    Returns ``(row, data_start, data_id, size, malformed)``: per packet of a well-formed payload, in
    packet order within each row; ``malformed`` marks the rows whose packets do not tile the payload."""
    import numpy as np

    starts = payload_starts[rows]
    ends = starts + lengths[rows]
    pos = starts.copy()
    malformed = np.zeros(rows.size, dtype=bool)
    active = np.flatnonzero(pos < ends)
    got: list[tuple[np.ndarray, ...]] = []
    while active.size:
        p = pos[active]
        cut = p + 3 > ends[active]
        if cut.any():
            malformed[active[cut]] = True
            active, p = active[~cut], p[~cut]
        ids = (arr[p].astype(np.int64) << 8) | arr[p + 1]
        sizes = arr[p + 2].astype(np.int64)
        nxt = p + 3 + sizes
        over = nxt > ends[active]
        if over.any():
            malformed[active[over]] = True
        got.append((active, p + 3, ids, sizes))
        pos[active] = nxt
        active = active[~over & (nxt < ends[active])]
    if not got:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, empty, empty, malformed
    row, data, ids, sizes = (np.concatenate([g[k] for g in got]) for k in range(4))
    keep = ~malformed[row]
    return row[keep], data[keep], ids[keep], sizes[keep], malformed


def _new_field(
    fields: dict[str, np.ndarray], present: dict[str, np.ndarray], dtype: DataType, n: int
) -> None:
    import numpy as np

    if dtype.name in fields:
        return
    if dtype.kind is ValueKind.INTEGER:
        fields[dtype.name] = np.full(n, -1, dtype=np.int64)
    else:
        fields[dtype.name] = np.full((n,) if dtype.count == 1 else (n, dtype.count), np.nan)
    present[dtype.name] = np.zeros(n, dtype=bool)


def _values(arr: np.ndarray, dtype: DataType, data_id: int, starts: np.ndarray, size: int) -> np.ndarray:
    """One field's values from the packets whose data start at ``starts`` (``size`` bytes each)."""
    import numpy as np

    raw = arr[starts[:, None] + np.arange(size)]
    if dtype.kind is ValueKind.INTEGER:
        return raw.view(_NUMPY_INT[dtype.fmt])[:, 0].astype(np.int64)
    values = _reals(precision_of(data_id), raw)
    return values[:, 0] if dtype.count == 1 else values


def _decode_walked(
    arr: np.ndarray,
    payload_starts: np.ndarray,
    lengths: np.ndarray,
    rows: np.ndarray,
    fields: dict[str, np.ndarray],
    present: dict[str, np.ndarray],
    unknown: dict[str, int],
) -> int:
    """Decode the payloads ``rows`` packet by packet, vectorized per (data id, size) whatever their
    layouts, with the rules of the layout path; returns the number of malformed payloads."""
    import numpy as np

    n = len(payload_starts)
    row, data, ids, sizes, malformed = _walk_packets(arr, payload_starts, lengths, rows)
    if not ids.size:
        return int(malformed.sum())
    kinds = np.unique(ids * 256 + sizes)
    names: list[str] = []
    name_of = np.full(kinds.size, -1, dtype=np.int64)  # index into names; -1: kept raw
    for j, combo in enumerate(kinds.tolist()):
        data_id, size = combo >> 8, combo & 0xFF
        dtype = DATA_IDS.get(data_id & DATA_ID_FULL_TYPE_MASK)
        if dtype is not None and dtype.kind is not ValueKind.RECORD and _data_size(dtype, data_id) == size:
            if dtype.name not in names:
                names.append(dtype.name)
            name_of[j] = names.index(dtype.name)
    combo_of = np.searchsorted(kinds, ids * 256 + sizes)
    name = name_of[combo_of]
    decoded = name >= 0
    # a second packet of a name already decoded in the frame is kept raw (packets are in step order)
    cand = np.flatnonzero(decoded)
    key = row[cand] * (len(names) + 1) + name[cand]
    order = np.argsort(key, kind="stable")
    repeat = np.zeros(cand.size, dtype=bool)
    repeat[order[1:]] = key[order[1:]] == key[order[:-1]]
    decoded[cand[repeat]] = False
    raw_ids, raw_counts = np.unique(ids[~decoded], return_counts=True)
    for data_id, count in zip(raw_ids.tolist(), raw_counts.tolist(), strict=True):
        unknown[hex_key(data_id)] = unknown.get(hex_key(data_id), 0) + count
    for j in np.unique(combo_of[decoded]).tolist():
        data_id, size = int(kinds[j]) >> 8, int(kinds[j]) & 0xFF
        dtype = DATA_IDS[data_id & DATA_ID_FULL_TYPE_MASK]
        sel = np.flatnonzero(decoded & (combo_of == j))
        members = rows[row[sel]]
        _new_field(fields, present, dtype, n)
        fields[dtype.name][members] = _values(arr, dtype, data_id, data[sel], size)
        present[dtype.name][members] = True
    return int(malformed.sum())


def _batch_from_frames(buf: bytes, payload_starts: np.ndarray, lengths: np.ndarray) -> MTData2Batch:
    import numpy as np

    n = len(payload_starts)
    arr = np.frombuffer(buf, dtype=np.uint8)
    fields: dict[str, np.ndarray] = {}
    present: dict[str, np.ndarray] = {}
    unknown: dict[str, int] = {}
    groups, rest = _group_layouts(arr, buf, payload_starts, lengths)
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
            _new_field(fields, present, dtype, n)
            fields[dtype.name][members] = _values(arr, dtype, data_id, rows + data_off, size)
            present[dtype.name][members] = True
    malformed = (
        _decode_walked(arr, payload_starts, lengths, rest, fields, present, unknown) if rest.size else 0
    )
    if malformed:
        unknown["malformed"] = malformed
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
