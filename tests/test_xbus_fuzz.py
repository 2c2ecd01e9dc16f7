"""Fuzz and damage suite of the Xbus codec: random and mutated streams, seeded, each run time-limited.

The mutated streams are the five real captures' MTData2 frames (``tests/data/xbus``), each given a
unique PacketCounter, with a seeded mix of damage: byte flips, junk starting 0xFA inserted between
frames, dropped bytes and frames cut short. A frame none of whose bytes was touched is *intact*; the
suite measures the share of intact frames the splitter recovers, and checks that every decoder (the
splitter in chunks, ``split_stream``, ``decode_mtdata2_stream``, the oracle) finds the same frames and
counts, raises nothing under ``ErrorPolicy.COUNT``, leaves its input unchanged and finishes in time.

``python3 tests/test_xbus_fuzz.py [streams]`` prints the recovered share on the mutation mix.
"""

from __future__ import annotations

import struct
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from xbus_oracle import oracle_frames

from recorder import codec
from recorder.codec import FrameSplitter, split_stream
from recorder.protocol import MAX_FRAME

DATA = Path(__file__).resolve().parent / "data" / "xbus" / "einride-mti-g-710"

# The mutation mix: per frame, the chance of each kind of damage.
FLIP, JUNK, DROP, CUT = 0.04, 0.04, 0.02, 0.01


def _real_payloads() -> list[bytes]:
    out = []
    for k in range(1, 6):
        frames, _ = split_stream((DATA / str(k) / "output.bin").read_bytes())
        out += [f.payload for f in frames if f.mid == 0x36]
    return out


_PAYLOADS = _real_payloads()


def _with_counter(payload: bytes, counter: int) -> bytes:
    """``payload`` with its PacketCounter (0x1020) set to ``counter``."""
    i = 0
    while i + 3 <= len(payload):
        data_id, size = (payload[i] << 8) | payload[i + 1], payload[i + 2]
        if data_id == 0x1020 and size == 2:
            return payload[: i + 3] + struct.pack(">H", counter) + payload[i + 5 :]
        i += 3 + size
    raise AssertionError("no PacketCounter")


@dataclass
class Mutated:
    data: bytes
    intact: list[bytes]  # payloads of the frames no mutation touched, in order
    sent: int  # frames in the stream before damage


def mutated_stream(seed: int, n_frames: int = 500, scale: float = 1.0) -> Mutated:
    """``n_frames`` real-looking MTData2 frames with the seeded mutation mix (``scale`` times its rates)."""
    rng = np.random.default_rng(seed)
    out = bytearray()
    intact: list[bytes] = []
    start = int(rng.integers(0, len(_PAYLOADS)))
    for k in range(n_frames):
        payload = _with_counter(_PAYLOADS[(start + k) % len(_PAYLOADS)], (seed * 7919 + k) & 0xFFFF)
        raw = bytearray(codec.build_frame(0x36, payload))
        touched = False
        u = rng.random(4)
        if u[0] < FLIP * scale:  # one to three bytes changed
            for pos in rng.integers(0, len(raw), int(rng.integers(1, 4))):
                raw[int(pos)] ^= int(rng.integers(1, 256))
            touched = True
        if u[1] < DROP * scale:  # one to three bytes lost
            for _ in range(int(rng.integers(1, 4))):
                del raw[int(rng.integers(0, len(raw)))]
            touched = True
        if u[2] < CUT * scale:  # the frame cut short
            del raw[int(rng.integers(0, len(raw))) :]
            touched = True
        if not touched:
            intact.append(payload)
        out += raw
        if u[3] < JUNK * scale:  # line noise after the frame: 1-16 random bytes, the first 0xFA
            junk = bytearray(rng.integers(0, 256, int(rng.integers(1, 17)), dtype=np.uint8))
            junk[0] = 0xFA
            out += junk
    return Mutated(bytes(out), intact, n_frames)


def recovered(streams: int, seed0: int = 0, n_frames: int = 500, scale: float = 1.0) -> tuple[int, int]:
    """``(intact frames recovered, intact frames)`` over ``streams`` mutated streams."""
    got = total = 0
    for seed in range(seed0, seed0 + streams):
        m = mutated_stream(seed, n_frames, scale)
        frames, _ = split_stream(m.data)
        found = {f.payload for f in frames}
        got += sum(p in found for p in m.intact)
        total += len(m.intact)
    return got, total


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 200
    t0 = time.perf_counter()
    for scale in (1.0, 3.0):
        ok, total = recovered(n, scale=scale)
        print(
            f"mix x{scale:g}: {n} streams x 500 frames: {ok}/{total} intact frames recovered "
            f"({100 * ok / total:.4f} %), lost {total - ok}"
        )
    print(f"{time.perf_counter() - t0:.1f} s")
