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
from xbus_oracle import oracle_decode_mtdata2, oracle_frames

from recorder import batch as batch_module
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
    junk: int  # junk bytes inserted


def mutated_stream(
    seed: int, n_frames: int = 500, scale: float = 1.0, kinds: str = "flip junk drop cut"
) -> Mutated:
    """``n_frames`` real-looking MTData2 frames with the seeded mutation mix (``scale`` times its rates),
    of the ``kinds`` named."""
    rng = np.random.default_rng(seed)
    out = bytearray()
    intact: list[bytes] = []
    junk_bytes = 0
    flip, junk_rate, drop, cut = (
        rate * scale if kind in kinds.split() else 0.0
        for rate, kind in ((FLIP, "flip"), (JUNK, "junk"), (DROP, "drop"), (CUT, "cut"))
    )
    start = int(rng.integers(0, len(_PAYLOADS)))
    for k in range(n_frames):
        payload = _with_counter(_PAYLOADS[(start + k) % len(_PAYLOADS)], (seed * 7919 + k) & 0xFFFF)
        raw = bytearray(codec.build_frame(0x36, payload))
        touched = False
        u = rng.random(4)
        if u[0] < flip:  # one to three bytes changed
            for pos in rng.integers(0, len(raw), int(rng.integers(1, 4))):
                raw[int(pos)] ^= int(rng.integers(1, 256))
            touched = True
        if u[1] < drop:  # one to three bytes lost
            for _ in range(int(rng.integers(1, 4))):
                del raw[int(rng.integers(0, len(raw)))]
            touched = True
        if u[2] < cut:  # the frame cut short
            del raw[int(rng.integers(0, len(raw))) :]
            touched = True
        if not touched:
            intact.append(payload)
        out += raw
        if u[3] < junk_rate:  # line noise after the frame: 1-16 random bytes, the first 0xFA
            junk = bytearray(rng.integers(0, 256, int(rng.integers(1, 17)), dtype=np.uint8))
            junk[0] = 0xFA
            out += junk
            junk_bytes += len(junk)
    return Mutated(bytes(out), intact, n_frames, junk_bytes)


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


def _check_all_decoders(data: bytes, chunk: int = 97) -> tuple[list[codec.Frame], codec.StreamStats]:
    """split_stream against the oracle, the splitter fed in chunks and the fast path; input unchanged."""
    arg = bytearray(data)
    frames, stats = split_stream(arg)
    assert oracle_frames(data) == ([(f.bid, f.mid, f.payload) for f in frames], stats.bytes_skipped)
    splitter = FrameSplitter()
    fed: list[codec.Frame] = []
    for k in range(0, len(data), chunk):
        fed += splitter.feed(arg[k : k + chunk])
        assert splitter.pending <= MAX_FRAME
    fed += splitter.close()
    assert fed == frames and splitter.stats == stats
    batch, fast = codec.decode_mtdata2_stream(arg)
    assert fast == stats and batch.n_frames == sum(f.mid == 0x36 for f in frames)
    assert arg == data  # inputs unchanged
    return frames, stats


def test_intact_frames_survive_the_mutation_mix() -> None:
    start = time.perf_counter()
    for scale in (1.0, 3.0):
        ok, total = recovered(30, seed0=1000, scale=scale)
        assert total > 12_000 and ok >= 0.9997 * total, (scale, ok, total)
    assert time.perf_counter() - start < 10


@pytest.mark.parametrize("seed", range(6))
def test_mutated_streams_agree_across_decoders_and_raise_nothing(seed: int) -> None:
    start = time.perf_counter()
    m = mutated_stream(seed, 300, scale=3.0)
    frames, stats = _check_all_decoders(m.data, chunk=61 + seed)
    found = {f.payload for f in frames}
    assert all(p in found for p in m.intact)
    assert stats.frames == len(frames) <= m.sent
    assert stats.checksum_errors + stats.false_preambles + stats.bid_errors >= 1
    assert time.perf_counter() - start < 5


@pytest.mark.parametrize("seed", range(10))
def test_junk_alone_loses_nothing_and_is_no_checksum_error(seed: int) -> None:
    # the device sent no bad frame: every 0xFA of the noise is a false preamble, never a checksum error
    m = mutated_stream(seed, 500, scale=3.0, kinds="junk")
    frames, stats = _check_all_decoders(m.data)
    assert [f.payload for f in frames] == m.intact and len(m.intact) == 500
    assert stats.frames == 500 and stats.bytes_skipped == m.junk and stats.checksum_errors == 0
    assert stats.false_frames == 0 and stats.truncated == 0


def test_false_preambles_are_counted_apart_from_checksum_errors() -> None:
    a, b = codec.goto_config(), codec.build_frame(0x36, bytes(range(20)))
    # a false preamble whose candidate frame (6 bytes) ends inside b: no preamble after it
    false = bytes((0xFA, 0xFF, 0x10, 0x01, 0x00))
    frames, stats = _check_all_decoders(a + false + b)
    assert [f.to_bytes() for f in frames] == [a, b]
    assert (stats.false_preambles, stats.checksum_errors, stats.bytes_skipped) == (1, 0, 5)
    # a frame the device sent with a bad checksum: a preamble follows it
    frames, stats = _check_all_decoders(a + b[:-1] + bytes((b[-1] ^ 1,)) + a)
    assert [f.to_bytes() for f in frames] == [a, a]
    assert (stats.false_preambles, stats.checksum_errors, stats.bytes_skipped) == (0, 1, len(b))


def _false_frame_over(b: bytes, inside: int) -> bytes:
    """Junk that makes a frame with a good checksum ending ``inside`` bytes into ``b``."""
    head = bytearray(
        (0xFA, 0xFF, 0x10, 2 + inside - 1, 0x00, 0x00)
    )  # payload: 2 junk bytes + b[: inside - 1]
    head[5] = (-(sum(head[1:]) + sum(b[:inside]))) & 0xFF
    return bytes(head)


@pytest.mark.parametrize("inside", [1, 2, 7, 30])
def test_a_false_frame_with_a_good_checksum_does_not_swallow_the_frame_inside_it(inside: int) -> None:
    a, b = codec.goto_config(), codec.build_frame(0x36, bytes(range(1, 60)))
    junk = _false_frame_over(b, inside)
    data = a + junk + b + a
    assert sum(data[len(a) + 1 : len(a) + len(junk) + inside]) & 0xFF == 0  # it passes the checksum
    frames, stats = _check_all_decoders(data)
    assert [f.to_bytes() for f in frames] == [a, b, a]
    assert (stats.false_frames, stats.bytes_skipped, stats.resyncs) == (1, len(junk), 1)
    # the old rule (checksum only) kept it and lost b
    assert oracle_frames(data, bids=None)[0][1][1] == 0x10


def test_random_streams_raise_nothing_and_stay_bounded() -> None:
    rng = np.random.default_rng(7)
    alphabet = np.array([0xFA, 0xFA, 0xFF, 0x01, 0x36, 0x00, 0x05, 0x10], dtype=np.uint8)
    start = time.perf_counter()
    for k in range(40):
        n = int(rng.integers(0, 3000))
        raw = rng.integers(0, 256, n, dtype=np.uint8) if k % 2 else alphabet[rng.integers(0, 8, n)]
        _check_all_decoders(raw.tobytes(), chunk=int(rng.integers(1, 400)))
    assert time.perf_counter() - start < 10


IDS = [0x1020, 0x1060, 0x1070, 0xE020, 0xE010, 0x2010, 0x2030, 0x4010, 0x4020, 0x5040, 0x8020, 0xC020, 0x0810]
REAL = {0x2010: 4, 0x2030: 3, 0x4010: 3, 0x4020: 3, 0x5040: 2, 0x8020: 3, 0xC020: 3, 0x0810: 1}


def many_layouts(n: int, seed: int = 0, odd: bool = False, one_length: bool = False) -> bytes:
    """``n`` MTData2 frames of random layouts (ids, order, precisions); ``odd`` adds unknown ids, repeats,
    odd sizes, records and malformed payloads; ``one_length``: the same 9 ids in Float32, shuffled (one
    payload length, up to 9! layouts)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        packets: list[tuple[int, object]] = []
        ids = (
            rng.permutation(IDS[:9])
            if one_length
            else rng.choice(IDS, size=int(rng.integers(1, 9)), replace=False)
        )
        for i in ids.tolist():
            if i in REAL:
                c = REAL[i]
                value = tuple(rng.normal(size=c).tolist()) if c > 1 else float(rng.normal())
                packets.append((i | (0 if one_length else int(rng.integers(0, 4))), value))
            else:
                packets.append((i, int(rng.integers(0, 200))))
        payload = codec.encode_mtdata2(packets)
        if odd:
            pick = int(rng.integers(0, 6))
            if pick == 1:
                payload += codec.encode_mtdata2([(0x7F10, b"\x01\x02"), (0x4020, b"\x00" * 5)])
            elif pick == 2:
                payload += codec.encode_mtdata2([(0x1020, 9), (0x1010, bytes(12))])
            elif pick == 3:
                payload = payload[:-1]  # a packet runs past the payload
            elif pick == 4:
                payload += b"\x10\x20"  # a cut packet header
        out.append(codec.build_frame(0x36, payload))
    return b"".join(out)


def _same_batch(x: codec.MTData2Batch, y: codec.MTData2Batch) -> None:
    assert x.n_frames == y.n_frames and x.unknown == y.unknown and set(x.fields) == set(y.fields)
    for name in x.fields:
        np.testing.assert_array_equal(x.fields[name], y.fields[name])
        np.testing.assert_array_equal(x.present[name], y.present[name])


@pytest.mark.parametrize("seed", range(3))
def test_many_layouts_decode_as_the_oracle(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    data = many_layouts(400, seed, odd=True)
    batch, _ = codec.decode_mtdata2_stream(data)
    monkeypatch.setattr(batch_module, "_MAX_TRIES", 0)  # everything through the packet walk
    _same_batch(batch, codec.decode_mtdata2_stream(data)[0])
    monkeypatch.setattr(batch_module, "_MAX_TRIES", 10_000)  # everything through the layout path
    _same_batch(batch, codec.decode_mtdata2_stream(data)[0])
    malformed = 0
    for k, (_, _, payload) in enumerate(oracle_frames(data)[0]):
        try:
            want = oracle_decode_mtdata2(payload)
        except ValueError:
            malformed += 1
            assert not any(p[k] for p in batch.present.values())
            continue
        for name, value in want.items():
            if isinstance(value, int | float | tuple) and name in batch.fields:
                assert batch.present[name][k]
                np.testing.assert_array_equal(
                    batch.fields[name][k], np.asarray(value, dtype=batch.fields[name].dtype)
                )
        assert {n for n, p in batch.present.items() if p[k]} == {n for n in want if n in batch.fields}
    assert batch.unknown.get("malformed", 0) == malformed > 0


def test_the_packet_walk_decodes_the_real_captures_as_the_layout_path(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    data = b"".join((DATA / str(k) / "output.bin").read_bytes() for k in range(1, 6))
    batch, _ = codec.decode_mtdata2_stream(data)
    monkeypatch.setattr(batch_module, "_MAX_TRIES", 0)
    _same_batch(batch, codec.decode_mtdata2_stream(data)[0])


def test_decoding_stays_linear_in_the_number_of_layouts() -> None:
    data = many_layouts(4000, 2, one_length=True)  # about 4000 layouts of one payload length
    codec.decode_mtdata2_stream(data[:1000])
    start = time.perf_counter()
    batch, _ = codec.decode_mtdata2_stream(data)
    elapsed = time.perf_counter() - start
    assert batch.n_frames == 4000 and not batch.unknown
    assert elapsed < 1.0  # 0.1 s; 5 s when each new layout was matched against all frames left of its length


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
