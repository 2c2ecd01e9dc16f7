"""Decoding speed of the Xbus codec: the fast stream decoder against a straightforward reference parser.

``bench_decode(seconds)`` builds a long stream (the five real einride captures repeated, or synthetic
frames of the same layouts when ``../shared/data`` is absent), decodes it with
``codec.decode_mtdata2_stream`` (framing + numpy batch decoding) and with ``naive_decode_stream`` (a
byte-by-byte scan with a per-packet ``struct.unpack`` loop), and returns frames/s for both.

``naive_decode_stream`` is the benchmark's baseline, "a straightforward parser", kept here because the
bench (``magloc bench`` too) measures against it in the same run. It is not the tests' oracle: that is
``tests/xbus_oracle.py``, written from the protocol reference; the tests check this baseline against it.
"""

from __future__ import annotations

import logging
import struct
import time
from pathlib import Path

from .protocol import DATA_IDS, MID, PRECISIONS, ValueKind

log = logging.getLogger(__name__)

DATA_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "xbus" / "einride-mti-g-710"
"""The real captures, beside the project root (absent in a clone outside this environment)."""

_REAL_FORMATS = {0: ("f", 4), 1: ("i", 4), 2: (None, 6), 3: ("d", 8)}


def naive_decode_mtdata2(payload: bytes) -> dict[str, object]:
    """Straightforward MTData2 decoder (the baseline): one ``struct.unpack`` per packet, no caching.

    Same output as ``codec.decode_mtdata2`` for ids of known size; records are dicts; unknown ids and
    odd sizes are raw bytes under the hex id.
    """
    out: dict[str, object] = {}
    i = 0
    while i + 3 <= len(payload):
        data_id, size = struct.unpack(">HB", payload[i : i + 3])
        data = payload[i + 3 : i + 3 + size]
        i += 3 + size
        dtype = DATA_IDS.get(data_id & 0xFFF0)
        key = f"0x{data_id:04X}"
        if dtype is None or dtype.name in out:
            out[key] = data
        elif dtype.kind is ValueKind.REAL:
            fmt, width = _REAL_FORMATS[data_id & 0x3]
            if size != width * dtype.count:
                out[key] = data
                continue
            comps: list[float] = []
            for k in range(dtype.count):
                chunk = data[k * width : (k + 1) * width]
                if fmt is None:
                    frac, whole = struct.unpack(">Ih", chunk)
                    comps.append(whole + frac / 4294967296.0)
                elif fmt == "i":
                    comps.append(struct.unpack(">i", chunk)[0] / 1048576.0)
                else:
                    comps.append(struct.unpack(">" + fmt, chunk)[0])
            out[dtype.name] = comps[0] if dtype.count == 1 else tuple(comps)
        elif dtype.kind is ValueKind.INTEGER:
            if size != struct.calcsize(">" + dtype.fmt):
                out[key] = data
                continue
            out[dtype.name] = struct.unpack(">" + dtype.fmt, data)[0]
        else:
            head = struct.calcsize(">" + dtype.fmt)
            item = struct.calcsize(">" + dtype.item_fmt) if dtype.item_fmt else 0
            if size < head or (item == 0 and size != head) or (item and (size - head) % item):
                out[key] = data
                continue
            rec: dict[str, object] = dict(
                zip(dtype.fields, struct.unpack(">" + dtype.fmt, data[:head]), strict=True)
            )
            if item:
                rec[dtype.items_key] = [
                    dict(
                        zip(
                            dtype.item_fields,
                            struct.unpack(">" + dtype.item_fmt, data[k : k + item]),
                            strict=True,
                        )
                    )
                    for k in range(head, size, item)
                ]
            out[dtype.name] = rec
    return out


def naive_decode_stream(data: bytes, bids: tuple[int, ...] | None = (0xFF, 0x01)) -> list[dict[str, object]]:
    """Straightforward stream decoder (the baseline): byte-by-byte preamble scan, byte-loop checksum,
    per-frame decode.

    Same framing rules as ``codec.split_stream`` (skip junk; a preamble with a BID other than 0xFF /
    0x01, an extended length > 2048, a bad checksum or a frame cut off by the end is skipped by one
    byte). Returns the decoded
    MTData2 frames in order. ``bids=None`` accepts any BID (framing without the BID test).
    """
    out: list[dict[str, object]] = []
    i = 0
    n = len(data)
    while i < n:
        if data[i] != 0xFA:
            i += 1
            continue
        if i + 4 > n or (bids is not None and data[i + 1] not in bids):
            i += 1
            continue
        length = data[i + 3]
        head = 4
        if length == 0xFF:
            if i + 6 > n:
                i += 1
                continue
            length = data[i + 4] * 256 + data[i + 5]
            head = 6
            if length > 2048:
                i += 1
                continue
        end = i + head + length + 1
        if end > n:
            i += 1
            continue
        total = 0
        for b in data[i + 1 : end]:
            total += b
        if total & 0xFF:
            i += 1
            continue
        if data[i + 2] == MID.MTDATA2:
            out.append(naive_decode_mtdata2(data[i + head : end - 1]))
        i = end
    return out


def _synthetic_capture(n_frames: int = 500) -> bytes:
    """MTData2 frames like the einride set 1 layout (timestamps, status, IMU vectors), all precisions."""
    from .codec import mtdata2_frame

    frames = []
    for k in range(n_frames):
        precision = (k // 100) % len(PRECISIONS)
        t = 0.01 * k
        packets: list[tuple[int, object]] = [
            (0x1020, k & 0xFFFF),
            (0x1060, 51_703_123 + 100 * k),
            (0xE020, 5),
            (0x2030 | precision, (-99.4 + t, 0.13, -179.2)),
            (0x4020 | precision, (0.02, -9.66 + t, -1.63)),
            (0x4010 | precision, (0.0002, -0.0966, -0.0163)),
            (0x8020 | precision, (0.0013, -0.0032, -0.0032 + t)),
            (0x8030 | precision, (1.0, 6.8e-06, -1.6e-05, -1.6e-05)),
            (0xC020 | precision, (0.07, 0.19 + t / 100, 0.15)),
        ]
        frames.append(mtdata2_frame(packets))
    return b"".join(frames)


def junk_losses(n_frames: int = 20_000, junk_every: int = 9, seed: int = 0) -> dict[str, int]:
    """Real frames lost to line noise: the emulator's junk model (1-16 random bytes, the first 0xFA, after
    every ``junk_every``-th frame) on a synthetic stream, decoded by ``decode_mtdata2_stream`` and by the
    baseline parser without the BID test. A frame is lost when its PacketCounter never comes out."""
    import numpy as np

    from .codec import decode_mtdata2_stream, mtdata2_frame

    rng = np.random.default_rng(seed)
    out = bytearray()
    for k in range(n_frames):
        out += mtdata2_frame(
            [(0x1020, k & 0xFFFF), (0x4020, tuple(rng.normal(size=3))), (0xC020, (0.1, 0.2, 0.3))]
        )
        if k % junk_every == 0:
            junk = bytearray(rng.integers(0, 256, int(rng.integers(1, 17)), dtype=np.uint8))
            junk[0] = 0xFA
            out += junk
    data = bytes(out)
    batch, _ = decode_mtdata2_stream(data)
    got = set(batch.packet_counter[batch.present["PacketCounter"]].tolist())
    any_bid = {int(f["PacketCounter"]) for f in naive_decode_stream(data, bids=None) if "PacketCounter" in f}  # type: ignore[call-overload]
    return {
        "junk_frames": n_frames,
        "junk_lost": n_frames - len(got & set(range(n_frames))),
        "junk_lost_any_bid": n_frames - len(any_bid & set(range(n_frames))),
    }


def capture_unit() -> tuple[bytes, str]:
    """One unit of the benchmark stream: the five real captures joined, or a synthetic stand-in."""
    if DATA_DIR.is_dir():
        return b"".join((DATA_DIR / str(k) / "output.bin").read_bytes() for k in range(1, 6)), "einride x5"
    log.warning("%s not found: benchmarking a synthetic stream instead", DATA_DIR)
    return _synthetic_capture(), "synthetic"


def bench_decode(seconds: float = 2.0, repeats: int = 200) -> dict[str, float | str | int]:
    """Frames per second of the fast decoder and of the baseline parser on the same long stream.

    Parameters
    ----------
    seconds : float
        Time budget, split evenly between the two decoders (each runs at least once over its data).
    repeats : int
        How many times the capture unit is repeated to make the long stream.

    Returns
    -------
    dict
        ``frames_per_s`` (``decode_mtdata2_stream``), ``naive_frames_per_s`` (``naive_decode_stream``),
        ``ratio`` (their quotient), ``per_frame_frames_per_s`` (``split_stream`` + ``decode_mtdata2`` per
        frame), ``stream_frames``, ``stream_bytes``, ``source``.
    """
    from .codec import decode_mtdata2, decode_mtdata2_stream, split_stream

    unit, source = capture_unit()
    unit_frames = len(naive_decode_stream(unit))
    stream = unit * repeats
    budget = seconds / 3.0

    def rate(fn: object, data: bytes, frames_per_call: int) -> float:
        done = 0
        start = time.perf_counter()
        while True:
            fn(data)  # type: ignore[operator]
            done += frames_per_call
            elapsed = time.perf_counter() - start
            if elapsed >= budget:
                return done / elapsed

    fast = rate(decode_mtdata2_stream, stream, unit_frames * repeats)

    def per_frame(data: bytes) -> None:
        frames, _ = split_stream(data)
        for f in frames:
            decode_mtdata2(f.payload)

    per = rate(per_frame, unit, unit_frames)
    naive = rate(naive_decode_stream, unit, unit_frames)
    return {
        "frames_per_s": fast,
        "naive_frames_per_s": naive,
        "ratio": fast / naive,
        "per_frame_frames_per_s": per,
        "stream_frames": unit_frames * repeats,
        "stream_bytes": len(stream),
        "source": source,
        **junk_losses(),
    }


if __name__ == "__main__":
    for key, value in bench_decode().items():
        print(f"{key:24s} {value:.0f}" if isinstance(value, float) else f"{key:24s} {value}")
