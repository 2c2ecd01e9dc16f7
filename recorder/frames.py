"""Xbus framing: one frame to and from bytes, and a byte stream split into frames. No I/O.

``Frame(bid, mid, payload)`` with ``.to_bytes()``; ``build_frame(mid, payload=b"", bid=0xFF)``;
``parse_frame(data)`` (exactly one frame; raises ``ChecksumError`` / ``FrameError``); ``checksum(body)``.
``FrameSplitter(policy).feed(chunk) -> list[Frame]`` (push style, bounded buffer, ``close()``) and
``split_stream(data, policy) -> (frames, StreamStats)`` share one scanner; ``ErrorPolicy`` says what a
byte that is not a frame does: counted and skipped (live recording) or raised (tests). LLCP §5.1.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

from .errors import ChecksumError, FrameError, XbusError
from .protocol import (
    BID_MASTER,
    BIDS_ACCEPTED,
    EXTENDED_LENGTH,
    MAX_FRAME,
    MAX_PAYLOAD,
    MAX_SHORT_PAYLOAD,
    PREAMBLE,
)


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
        Candidate frames whose checksum failed and which end where a preamble (or the end of the stream)
        follows: frames the device sent, damaged.
    false_preambles : int
        Candidate frames (accepted BID, length in range) whose checksum failed and which are not followed
        by a preamble: an 0xFA in line noise or inside a frame, or a frame whose length byte was damaged.
    bid_errors : int
        Preambles followed by a BID a stand-alone MT never sends (not 0xFF or 0x01).
    length_errors : int
        Candidate frames whose extended length exceeded 2048 bytes.
    false_frames : int
        Candidate frames that passed the checksum but that the stream contradicts: not followed by a
        preamble while a valid frame starts inside them (the real frame they would swallow).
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
    false_preambles: int = 0
    false_frames: int = 0


_PAIR_FF = bytes((PREAMBLE, BIDS_ACCEPTED[0]))
_PAIR_01 = bytes((PREAMBLE, BIDS_ACCEPTED[1]))


def _frame_end(buf: bytes | bytearray, k: int, limit: int, final: bool) -> int | None:
    """End of a valid frame (accepted BID, length in range, checksum) at ``k`` ending by ``limit``; -1 if
    there is none, None if that depends on bytes not yet in ``buf`` (and not ``final``)."""
    n = len(buf)
    if k + 5 > limit:
        return -1
    if k + 4 > n:
        return -1 if final else None
    if buf[k] != PREAMBLE or buf[k + 1] not in BIDS_ACCEPTED:
        return -1
    length = buf[k + 3]
    head = 4
    if length == EXTENDED_LENGTH:
        if k + 7 > limit:
            return -1
        if k + 6 > n:
            return -1 if final else None
        length = (buf[k + 4] << 8) | buf[k + 5]
        head = 6
        if length > MAX_PAYLOAD:
            return -1
    end = k + head + length + 1
    if end > limit:
        return -1
    if end > n:
        return -1 if final else None
    return -1 if sum(buf[k + 1 : end]) & 0xFF else end


def _contradicted(buf: bytes | bytearray, i: int, end: int, final: bool) -> bool | None:
    """Whether the frame ``buf[i:end]`` (checksum good, a preamble inside it or as its last byte) is a
    false frame: no preamble follows it, and a valid frame starts inside it (after its first byte, its
    last byte included) and ends within ``MAX_FRAME`` bytes of ``i``. None while that depends on bytes
    not yet in ``buf`` (and not ``final``)."""
    n = len(buf)
    if end < n:
        if buf[end] == PREAMBLE:
            return False
    else:
        return None if not final else False
    limit = i + MAX_FRAME
    k = buf.find(PREAMBLE, i + 1, end)
    undecided = False
    while k >= 0:
        inner = _frame_end(buf, k, limit, final)
        if inner is None:
            undecided = True
        elif inner > 0:
            return True
        k = buf.find(PREAMBLE, k + 1, end)
    return None if undecided else False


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
                if raising:
                    stats.checksum_errors += 1
                    raise ChecksumError(checksum(buf[i + 1 : end - 1]), buf[end - 1], buf[i + 2])
                if end < n:
                    damaged = buf[end] == PREAMBLE
                elif final:
                    damaged = True
                else:
                    break  # the byte after it tells a damaged frame from a false preamble
                if damaged:
                    stats.checksum_errors += 1
                else:
                    stats.false_preambles += 1
                self._skip(1)
                i += 1
                continue
            if not raising and (
                buf[end - 1] == PREAMBLE or find(_PAIR_FF, i + 1, end) >= 0 or find(_PAIR_01, i + 1, end) >= 0
            ):
                verdict = _contradicted(buf, i, end, final)
                if verdict is None:
                    break  # the bytes that decide are still to come
                if verdict:
                    stats.false_frames += 1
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
    At most one frame's worth (<= 2055 bytes) stays buffered between calls: an incomplete frame, or a
    complete one waiting for the byte after it (see ``StreamStats``).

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
    def false_preambles(self) -> int:
        """Candidate frames rejected for their checksum that no preamble follows (not sent as frames)."""
        return self.stats.false_preambles

    @property
    def false_frames(self) -> int:
        """Candidate frames with a good checksum rejected because the stream contradicts them."""
        return self.stats.false_frames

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
        """Bytes buffered: a frame not yet complete or not yet judged (always <= 2055)."""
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
