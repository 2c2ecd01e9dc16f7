"""Walks as MCAP files: crash-safe live logging of an IMU stream (layout in ``docs/formats-mcap.md``).

Public face::

    McapWalkWriter(path, *, device, labels, mag_unit, sample_rate_hz)  # add_samples, log, close
    read_walk_mcap(path) -> Walk         # finished or unfinished (killed writer) files
    recover_mcap(src, dst) -> int        # rewrite an unfinished file as a finished one
    SampleTimeUnwrapper, PacketGapTracker  # the device-clock and packet-counter rules, shared with the driver

The writer flushes (ends the open chunk, ``os.fsync``) about once a second, so a SIGKILL loses at most the
last second.  Readers stream the file record by record, so an unfinished file opens with every message up to
its last flush.
"""

from __future__ import annotations

import datetime as _dt
import io
import json
import logging
import os
import struct
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from .errors import SessionError
from .magic import MCAP_MAGIC, sniff
from .model import Walk, check_unit
from .safe_open import regular_file

log = logging.getLogger(__name__)

FORMAT_VERSION = 1
METADATA_NAME = "magloc.walk"
IMU_TOPIC = "/imu"
LOG_TOPIC = "/log"
IMU_SCHEMA_NAME = "magloc.ImuSample"
LOG_SCHEMA_NAME = "foxglove.Log"

STF_TICK_S = 1e-4
"""Length of one SampleTimeFine tick: 0.1 ms (10 kHz)."""
STF_WRAP_DAY = 864_000_000
"""SampleTimeFine wraps after exactly one day on the MTi 10/100-series."""
STF_WRAP_U32 = 2**32
"""SampleTimeFine wraps at 2^32 on the MTi 1- and 600-series."""
PACKET_COUNTER_MODULUS = 65536

# Upper bound on one record: anything larger is garbage (a chunk holds about one second of samples).
_RECORD_SIZE_LIMIT = 256 * 2**20

_TIME_SCHEMA: dict[str, Any] = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}


def _vector3(description: str) -> dict[str, Any]:
    return {
        "type": ["array", "null"],
        "items": {"type": "number"},
        "minItems": 3,
        "maxItems": 3,
        "description": description,
    }


def imu_schema(mag_unit: str) -> dict[str, Any]:
    """The JSON schema ``magloc.ImuSample`` of the ``/imu`` channel (self-contained: no ``$ref``)."""
    return {
        "title": IMU_SCHEMA_NAME,
        "description": "One IMU sample of an Xsens MTi, body frame (the sensor's axes)",
        "type": "object",
        "properties": {
            "timestamp": {
                **_TIME_SCHEMA,
                "description": "Device time (SampleTimeFine) offset to the "
                "wall-clock time of the first sample",
            },
            "packet_counter": {
                "type": "integer",
                "minimum": 0,
                "maximum": 65535,
                "description": "MTData2 PacketCounter (wraps at 65536)",
            },
            "sample_time_fine": {
                "type": "integer",
                "minimum": 0,
                "description": "SampleTimeFine, ticks of 0.1 ms as sent (wraps)",
            },
            "acc": _vector3("Acceleration (specific force), m/s^2"),
            "gyr": _vector3("RateOfTurn, rad/s"),
            "mag": _vector3(f"MagneticField, {mag_unit}; null when the device sent none in this message"),
            "status": {"type": "integer", "minimum": 0, "description": "StatusWord"},
        },
        "required": ["timestamp", "packet_counter", "sample_time_fine", "acc"],
    }


LOG_SCHEMA: dict[str, Any] = {
    "title": LOG_SCHEMA_NAME,
    "description": "A log message",
    "type": "object",
    "properties": {
        "timestamp": {**_TIME_SCHEMA, "description": "Timestamp of log message"},
        "level": {
            "title": "foxglove.LogLevel",
            "description": "Log level",
            "oneOf": [
                {"title": "UNKNOWN", "const": 0},
                {"title": "DEBUG", "const": 1},
                {"title": "INFO", "const": 2},
                {"title": "WARNING", "const": 3},
                {"title": "ERROR", "const": 4},
                {"title": "FATAL", "const": 5},
            ],
        },
        "message": {"type": "string", "description": "Log message"},
        "name": {"type": "string", "description": "Process or node name"},
        "file": {"type": "string", "description": "Filename"},
        "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"},
    },
}

LOG_LEVELS = {"debug": 1, "info": 2, "warning": 3, "error": 4, "fatal": 5}


# ------------------------------------------------------------------------------------------ device clock


class SampleTimeUnwrapper:
    """Turn wrapping SampleTimeFine values into a monotonic tick count, batch after batch.

    The wrap is one day (864 000 000 ticks) unless a value at or above it has been seen, in which case
    the device is a 2^32-wrapping one (MTi-1/600-series).  A backward step larger than half the wrap is
    a wrap; smaller backward steps (GNSS-timed messages) are kept as they are.
    """

    def __init__(self) -> None:
        self._last: int | None = None
        self._offset = 0
        self.wrap = STF_WRAP_DAY
        self.wraps = 0

    def unwrap(self, raw: np.ndarray) -> np.ndarray:
        """Unwrapped ticks, int64, shape (N,), continuing from the previous batch."""
        ticks = np.asarray(raw, dtype=np.int64).reshape(-1)
        if ticks.size == 0:
            return ticks
        if int(ticks.max()) >= STF_WRAP_DAY:
            self.wrap = STF_WRAP_U32
        prev = ticks[0] if self._last is None else self._last
        steps = np.diff(ticks, prepend=prev)
        jumps = np.cumsum(steps < -(self.wrap // 2))
        out = ticks + self._offset + jumps * self.wrap
        self.wraps += int(jumps[-1])
        self._offset += int(jumps[-1]) * self.wrap
        self._last = int(ticks[-1])
        return out


class PacketGapTracker:
    """Find PacketCounter gaps (16-bit wrap) across batches.

    ``update(counter)`` returns rows (index of the first sample after the gap, counting every sample
    seen so far, number of packets missing).  A repeated counter (step 0) is counted in
    :attr:`duplicates`, not as a gap.
    """

    def __init__(self) -> None:
        self._last: int | None = None
        self.samples = 0
        self.missing = 0
        self.gaps = 0
        self.duplicates = 0

    def update(self, counter: np.ndarray) -> np.ndarray:
        c = np.asarray(counter, dtype=np.int64).reshape(-1)
        base = self.samples
        self.samples += c.size
        if c.size == 0:
            return np.zeros((0, 2), dtype=np.int64)
        prev = c[0] - 1 if self._last is None else self._last
        steps = np.diff(c, prepend=prev) % PACKET_COUNTER_MODULUS
        self._last = int(c[-1])
        self.duplicates += int(np.count_nonzero(steps == 0))
        where = np.flatnonzero(steps > 1)
        rows = np.stack([where + base, steps[where] - 1], axis=1).astype(np.int64)
        self.gaps += rows.shape[0]
        self.missing += int(rows[:, 1].sum()) if rows.size else 0
        return rows


# ------------------------------------------------------------------------------------------------ writer


def _stamp(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def _vector_lists(rows: np.ndarray) -> list[list[float] | None]:
    """Rows as lists of floats, ``None`` for a row holding NaN (JSON has no NaN)."""
    lists: list[list[float] | None] = rows.tolist()
    for i in np.flatnonzero(~np.all(np.isfinite(rows), axis=1)).tolist():
        lists[i] = None
    return lists


class McapWalkWriter:
    """Log an IMU stream to an MCAP file that survives a crash of the writer.

    Parameters
    ----------
    path : path-like
        The file to create (replaced if it exists).
    device : str
        The sensor, e.g. ``"MTi-30 037003F8"``.
    labels : dict of str to str
        Free-form labels of the walk (``person``, ``route``, ``note``, ...).
    mag_unit : str
        Unit of the magnetometer, ``"a.u."`` for an MTi.
    sample_rate_hz : float
        Nominal sample rate.
    flush_interval_s : float
        How often (host monotonic clock) to end the open chunk and fsync: what a crash can lose.
    extra_metadata : dict of str to str, optional
        More facts for the metadata record (port, baud, firmware, ...).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        device: str,
        labels: dict[str, str],
        mag_unit: str = "a.u.",
        sample_rate_hz: float,
        flush_interval_s: float = 1.0,
        extra_metadata: dict[str, str] | None = None,
    ) -> None:
        from mcap.writer import CompressionType, IndexType, Writer

        self.path = Path(path)
        self.mag_unit = check_unit(mag_unit)
        self.sample_rate_hz = float(sample_rate_hz)
        self.flush_interval_s = float(flush_interval_s)
        self._file: BinaryIO = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        # CRCs: each chunk's (checked by every magloc reader), the data section's and the summary's.
        self._writer = Writer(
            self._file, compression=CompressionType.ZSTD, index_types=IndexType.ALL, enable_data_crcs=True
        )
        self._writer.start(profile="", library="magloc")
        self._imu_schema = self._writer.register_schema(
            IMU_SCHEMA_NAME, "jsonschema", json.dumps(imu_schema(mag_unit)).encode()
        )
        self._log_schema = self._writer.register_schema(
            LOG_SCHEMA_NAME, "jsonschema", json.dumps(LOG_SCHEMA).encode()
        )
        self._imu = self._writer.register_channel(IMU_TOPIC, "json", self._imu_schema)
        self._log = self._writer.register_channel(LOG_TOPIC, "json", self._log_schema)
        self.start_ns = time.time_ns()
        self.start_time = _dt.datetime.fromtimestamp(self.start_ns / 1e9, _dt.UTC).isoformat()
        metadata = {
            "format_version": str(FORMAT_VERSION),
            "device": device,
            "labels": json.dumps(labels),
            "mag_unit": mag_unit,
            "acc_unit": "m/s^2",
            "gyr_unit": "rad/s",
            "frame": "body (the sensor's axes)",
            "sample_rate_hz": repr(self.sample_rate_hz),
            "start_time": self.start_time,
            "start_time_ns": str(self.start_ns),
            "sample_time_fine_tick_s": repr(STF_TICK_S),
        }
        metadata.update(extra_metadata or {})
        self._writer.add_metadata(METADATA_NAME, metadata)
        self._clock = SampleTimeUnwrapper()
        self._tick0: int | None = None
        self._sequence = 0
        self._last_flush = time.monotonic()
        self._last_log_ns = self.start_ns
        self.samples = 0
        self._closed = False
        self.flush()

    def add_samples(
        self,
        packet_counter: np.ndarray,
        sample_time_fine: np.ndarray,
        acc: np.ndarray,
        gyr: np.ndarray | None = None,
        mag: np.ndarray | None = None,
        status: np.ndarray | None = None,
    ) -> None:
        """Append a batch of N samples.

        Parameters
        ----------
        packet_counter : ndarray of int, shape (N,)
        sample_time_fine : ndarray of int, shape (N,)
            Raw device ticks of 0.1 ms (wrapping).
        acc, gyr, mag : ndarray, shape (N, 3)
            m/s², rad/s and ``mag_unit``; a row of NaN (or ``None`` for the whole batch) = not sent.
        status : ndarray of int, shape (N,), optional
            StatusWord.
        """
        counter = np.asarray(packet_counter, dtype=np.int64).reshape(-1)
        n = counter.size
        if n == 0:
            return
        acc_a = _as_batch("acc", acc, n)
        gyr_a = _as_batch("gyr", gyr, n)
        mag_a = _as_batch("mag", mag, n)
        stf = np.asarray(sample_time_fine, dtype=np.int64).reshape(-1)
        if stf.size != n:
            raise ValueError(f"Expected `sample_time_fine` to have shape ({n},), got {stf.shape}")
        status_a = (
            np.zeros(n, dtype=np.int64) if status is None else np.asarray(status, dtype=np.int64).reshape(-1)
        )
        ticks = self._clock.unwrap(stf)
        if self._tick0 is None:
            self._tick0 = int(ticks[0])
        log_ns = self.start_ns + (ticks - self._tick0) * 100_000
        publish_ns = time.time_ns()
        add = self._writer.add_message
        columns = [_vector_lists(a) for a in (acc_a, gyr_a, mag_a)]
        dumps = json.JSONEncoder(separators=(",", ":")).encode
        sec, nsec = np.divmod(log_ns, 1_000_000_000)
        for i, (t, s_, ns_, pc, tf, a, g, m, st) in enumerate(
            zip(
                log_ns.tolist(),
                sec.tolist(),
                nsec.tolist(),
                counter.tolist(),
                stf.tolist(),
                *columns,
                status_a.tolist(),
                strict=True,
            )
        ):
            record = {
                "timestamp": {"sec": s_, "nsec": ns_},
                "packet_counter": pc,
                "sample_time_fine": tf,
                "acc": a,
                "gyr": g,
                "mag": m,
                "status": st,
            }
            add(
                self._imu,
                log_time=t,
                data=dumps(record).encode(),
                publish_time=publish_ns,
                sequence=self._sequence + i,
            )
        self._sequence += n
        self._last_log_ns = int(log_ns[-1])
        self.samples += n
        if time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def log(self, level: str, message: str, *, name: str = "magloc.recorder") -> None:
        """Add an event (gap, error, ...) to ``/log``; ``level`` is debug/info/warning/error/fatal."""
        t = self._last_log_ns
        record = {
            "timestamp": _stamp(t),
            "level": LOG_LEVELS.get(level, 0),
            "message": message,
            "name": name,
            "file": "",
            "line": 0,
        }
        self._writer.add_message(self._log, log_time=t, data=json.dumps(record).encode(), publish_time=t)

    def flush(self) -> None:
        """End the open chunk and push it to the disk (``os.fsync``)."""
        self._writer.flush()
        os.fsync(self._file.fileno())
        self._last_flush = time.monotonic()

    def close(self) -> None:
        """Finish the file (summary, indexes, footer).  Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
        finally:
            self._file.close()

    def __enter__(self) -> McapWalkWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _as_batch(name: str, value: np.ndarray | None, n: int) -> np.ndarray:
    if value is None:
        return np.full((n, 3), np.nan)
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (n, 3):
        raise ValueError(f"Expected `{name}` to have shape ({n}, 3), got {array.shape}")
    return array


# ------------------------------------------------------------------------------------------------ reader


@dataclass
class _Scan:
    """Everything streamed out of one MCAP file, and what was found damaged on the way."""

    finished: bool = False
    problem: str = ""
    metadata: dict[str, str] = field(default_factory=dict)
    schemas: dict[int, Any] = field(default_factory=dict)
    channels: dict[int, Any] = field(default_factory=dict)
    messages: list[Any] = field(default_factory=list)
    chunks: int = 0
    """Chunks read (intact or not)."""
    damaged_chunks: list[str] = field(default_factory=list)
    """One description per chunk skipped for a CRC mismatch or an undecodable body."""
    unchecked_chunks: int = 0
    """Chunks written without a CRC (``uncompressed_crc`` 0): their damage cannot be seen."""
    data_crc: str = ""
    """``"ok"``, ``"mismatch"``, ``"none"`` (written without one) or ``""`` (no DataEnd record reached)."""
    footer_offset: int = -1
    footer: Any = None
    size: int = 0

    @property
    def damage(self) -> str:
        """One line on what was damaged (empty if nothing)."""
        parts = []
        if self.damaged_chunks:
            parts.append(
                f"{len(self.damaged_chunks)} damaged chunk(s) skipped ({'; '.join(self.damaged_chunks[:3])}"
                + ("; ..." if len(self.damaged_chunks) > 3 else "")
                + ")"
            )
        if self.data_crc == "mismatch" and not self.damaged_chunks:
            parts.append(
                "its data section does not match its CRC (the header, metadata, schema or channel records "
                "are damaged)"
            )
        return "; ".join(parts)


_KNOWN_OPCODES = frozenset(range(0x01, 0x10))


def _read_exact(fh: BinaryIO, n: int) -> bytes:
    data = fh.read(n)
    if len(data) < n:
        raise EOFError
    return data


def _scan(path: Path) -> _Scan:
    """Read every top-level record; verify each chunk's CRC and skip a damaged chunk; stop at the first
    damaged or missing record header (an unfinished or cut file)."""
    from mcap.data_stream import ReadDataStream
    from mcap.opcode import Opcode
    from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
    from mcap.stream_reader import breakup_chunk

    path = regular_file(path)
    kind = sniff(path)
    if kind == "hdf5":
        raise SessionError(path, "is an HDF5 file (a magloc survey or walk), not an MCAP walk")
    if kind == "":
        raise SessionError(path, "not an MCAP file (it does not start with the MCAP magic)")
    scan = _Scan()

    def take(record: Any) -> None:
        if isinstance(record, Message):
            scan.messages.append(record)
        elif isinstance(record, Schema):
            scan.schemas[record.id] = record
        elif isinstance(record, Channel):
            scan.channels[record.id] = record

    parsers: dict[int, Any] = {
        Opcode.SCHEMA: Schema.read,
        Opcode.CHANNEL: Channel.read,
        Opcode.METADATA: Metadata.read,
        Opcode.DATA_END: DataEnd.read,
        Opcode.FOOTER: Footer.read,
    }
    with open(path, "rb") as fh:
        scan.size = os.fstat(fh.fileno()).st_size
        magic = fh.read(len(MCAP_MAGIC))
        if magic != MCAP_MAGIC:
            raise SessionError(
                path, f"not a readable MCAP file: it is cut inside its magic ({len(magic)} bytes)"
            )
        crc = zlib.crc32(magic)
        while True:
            offset = fh.tell()
            try:
                head = _read_exact(fh, 9)
            except EOFError:
                scan.problem = "ends before its footer"
                break
            opcode, length = struct.unpack("<BQ", head)
            if opcode not in _KNOWN_OPCODES or length > _RECORD_SIZE_LIMIT:
                scan.problem = f"is damaged at byte {offset} (no valid record starts there)"
                break
            try:
                body = _read_exact(fh, length)
            except EOFError:
                scan.problem = f"is cut inside a record at byte {offset}"
                break
            try:
                if opcode == Opcode.DATA_END:
                    data_end = DataEnd.read(ReadDataStream(io.BytesIO(body)))
                    if data_end.data_section_crc == 0:
                        scan.data_crc = "none"
                    else:
                        scan.data_crc = "ok" if data_end.data_section_crc == crc else "mismatch"
                    continue
                crc = zlib.crc32(body, zlib.crc32(head, crc))
                if opcode == Opcode.CHUNK:
                    scan.chunks += 1
                    try:
                        chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
                        if chunk.uncompressed_crc == 0:
                            scan.unchecked_chunks += 1
                        records = breakup_chunk(chunk, validate_crc=True)
                    except Exception as exc:  # noqa: BLE001 - CRC, zstd, struct, unicode: all damage
                        scan.damaged_chunks.append(f"chunk {scan.chunks} at byte {offset}: {_why(exc)}")
                        continue
                    for record in records:
                        take(record)
                elif opcode == Opcode.MESSAGE:
                    take(Message.read(ReadDataStream(io.BytesIO(body)), length))
                elif opcode in parsers:
                    record = parsers[opcode](ReadDataStream(io.BytesIO(body)))
                    if isinstance(record, Metadata):
                        if record.name == METADATA_NAME:
                            scan.metadata = dict(record.metadata)
                    elif isinstance(record, Footer):
                        scan.finished = True
                        scan.footer = record
                        scan.footer_offset = offset
                        break
                    else:
                        take(record)
            except Exception as exc:  # noqa: BLE001 - a record whose length is intact but body is not
                if not scan.channels and not scan.messages:
                    raise SessionError(path, f"not a readable MCAP file: {_why(exc)}") from None
                scan.problem = f"is damaged at byte {offset} ({_why(exc)})"
                break
    return scan


def _why(exc: BaseException) -> str:
    """What a damaged record made the decoder raise, in a few words."""
    from mcap.stream_reader import CRCValidationError

    if isinstance(exc, CRCValidationError):
        return "CRC mismatch"
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return f"{type(exc).__name__}: {text}"[:120] if text else type(exc).__name__


def _warn_damage(p: Path, scan: _Scan) -> None:
    if scan.damage:
        log.warning("%s: %s", p, scan.damage)


# --------------------------------------------------------------------------------- message validation


def parse_imu(data: bytes) -> tuple[int, int, Any, Any, Any]:
    """(packet_counter, sample_time_fine, acc, gyr, mag) of one ``magloc.ImuSample`` message; a vector is
    a list of 3 finite floats or ``None``.  Raises ``ValueError`` for anything else."""
    try:
        record = json.loads(data)
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"not JSON ({exc})") from None
    if not isinstance(record, dict):
        raise ValueError("not a JSON object")
    counter = record.get("packet_counter")
    stf = record.get("sample_time_fine")
    if type(counter) is not int or not 0 <= counter < PACKET_COUNTER_MODULUS:
        raise ValueError(f"packet_counter {counter!r} is not an integer 0-65535")
    if type(stf) is not int or stf < 0:
        raise ValueError(f"sample_time_fine {stf!r} is not a non-negative integer")
    vectors = []
    for name in ("acc", "gyr", "mag"):
        value = record.get(name)
        if value is not None and not (
            isinstance(value, list)
            and len(value) == 3
            and all(type(x) in (int, float) and np.isfinite(x) for x in value)
        ):
            raise ValueError(f"'{name}' {str(value)[:40]} is not [x, y, z] or null")
        vectors.append(value)
    if vectors[0] is None and "acc" not in record:
        raise ValueError("'acc' is missing")
    return counter, stf, vectors[0], vectors[1], vectors[2]


def _valid_message(topic: str, data: bytes) -> bool:
    if topic == IMU_TOPIC:
        try:
            parse_imu(data)
        except ValueError:
            return False
        return True
    if topic == LOG_TOPIC:
        try:
            return isinstance(json.loads(data), dict)
        except (ValueError, UnicodeDecodeError):
            return False
    return True


def _fill_missing(rows: np.ndarray, name: str, path: Path) -> np.ndarray:
    """Linear interpolation over rows with NaN (e.g. mag at 100 Hz in a 400 Hz stream); hold at the ends."""
    good = np.all(np.isfinite(rows), axis=1)
    if good.all():
        return rows
    if not good.any():
        raise SessionError(path, f"no sample carries '{name}'")
    idx = np.arange(rows.shape[0])
    out = rows.copy()
    for axis in range(3):
        out[:, axis] = np.interp(idx, idx[good], rows[good, axis])
    return out


def read_walk_mcap(path: str | os.PathLike[str], *, growing: bool = False) -> Walk:
    """Read a walk written by :class:`McapWalkWriter` (``growing``: a file still being written, whose
    missing footer is expected and not warned about).

    An unfinished file (a killed writer) is recovered: every message up to the last flush is used and a
    warning is logged.  Time comes from SampleTimeFine (unwrapped), gaps from PacketCounter.  Missing
    magnetometer rows (mag at a lower rate than acc) are interpolated linearly.

    Raises
    ------
    SessionError
        Not an MCAP file, garbage, or no IMU sample at all.
    """
    p = Path(path)
    scan = _scan(p)
    imu_channels = {cid for cid, ch in scan.channels.items() if ch.topic == IMU_TOPIC}
    if not imu_channels:
        if not scan.finished:
            raise SessionError(
                p, f"not a readable MCAP walk: it {scan.problem}, and no /imu channel comes before that"
            )
        raise SessionError(p, "MCAP file has no /imu channel (not a magloc walk)")
    messages = [m for m in scan.messages if m.channel_id in imu_channels]
    if not messages:
        raise SessionError(p, "MCAP walk holds no IMU sample (cut before its first flush?)")
    _warn_damage(p, scan)
    if not scan.finished:
        log.log(
            logging.DEBUG if growing else logging.WARNING,
            "%s: recovered an unfinished MCAP walk (%s): %d messages up to its last flush",
            p,
            scan.problem or "no footer",
            len(scan.messages),
        )
    n = len(messages)
    counter = np.empty(n, dtype=np.int64)
    stf = np.empty(n, dtype=np.int64)
    acc = np.full((n, 3), np.nan)
    gyr = np.full((n, 3), np.nan)
    mag = np.full((n, 3), np.nan)
    nan3 = [np.nan, np.nan, np.nan]
    try:
        for i, message in enumerate(messages):
            counter[i], stf[i], a, g, m = parse_imu(message.data)
            acc[i] = a or nan3
            gyr[i] = g or nan3
            mag[i] = m or nan3
    except ValueError as exc:
        raise SessionError(
            p, f"/imu message {i} is not a magloc.ImuSample ({exc}); 'magloc session check' tells more"
        ) from None
    ticks = SampleTimeUnwrapper().unwrap(stf)
    time_s = (ticks - ticks[0]) * STF_TICK_S
    gaps = PacketGapTracker().update(counter)
    meta = scan.metadata
    try:
        labels = {str(k): str(v) for k, v in json.loads(meta.get("labels", "{}")).items()}
    except (ValueError, AttributeError):
        labels = {}
    has_gyr = bool(np.any(np.all(np.isfinite(gyr), axis=1)))
    try:
        return Walk(
            time_s=time_s,
            acc_body=_fill_missing(acc, "acc", p),
            mag_body=_fill_missing(mag, "mag", p),
            gyr_body=_fill_missing(gyr, "gyr", p) if has_gyr else None,
            mag_unit=meta.get("mag_unit", "a.u."),
            sample_rate_hz=float(meta.get("sample_rate_hz", "100")),
            gaps=gaps,
            labels=labels,
            device=meta.get("device", ""),
            start_time=meta.get("start_time", ""),
        )
    except ValueError as exc:
        raise SessionError(p, str(exc)) from None


def mcap_is_finished(path: str | os.PathLike[str]) -> bool:
    """Whether the file ends with a footer (``False`` for a killed writer's file)."""
    return _scan(Path(path)).finished


@dataclass
class Recovery:
    """What :func:`recover_mcap_report` did."""

    written: int
    """Messages in the rewritten file (it was read back and every one of them is valid)."""
    was_finished: bool
    damage: str = ""
    """Damaged chunks skipped in the source (one line; empty if none)."""
    invalid: int = 0
    """Messages dropped because they were not valid on their channel (e.g. not a ``magloc.ImuSample``)."""
    cut: str = ""
    """Where the source stopped being readable, if before its footer."""


def recover_mcap(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> int:
    """Rewrite ``src`` (finished or not) as a finished MCAP ``dst``; returns the number of messages kept.
    See :func:`recover_mcap_report`."""
    return recover_mcap_report(src, dst).written


def recover_mcap_report(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> Recovery:
    """Rewrite ``src`` (finished or not) as a finished MCAP ``dst`` and say what was kept.

    Schemas, channels and the metadata are registered again in a new writer.  Every message up to the
    last intact record is checked (an ``/imu`` message must be a ``magloc.ImuSample``, a ``/log`` one a
    JSON object) and copied; chunks that fail their CRC and invalid messages are left out.  The result is
    read back (every record, every CRC, every message, and as a walk) before it replaces ``dst``; if
    that fails, ``dst`` is not touched and :class:`SessionError` says why.  ``dst`` may be ``src``
    (rewritten in place through a temporary file).
    """
    from mcap.writer import CompressionType, IndexType, Writer

    src_p, dst_p = Path(src), Path(dst)
    scan = _scan(src_p)
    if not scan.channels:
        raise SessionError(src_p, "MCAP file holds no channel: nothing to recover")
    topics = {cid: ch.topic for cid, ch in scan.channels.items()}
    kept = [
        m for m in scan.messages if m.channel_id in topics and _valid_message(topics[m.channel_id], m.data)
    ]
    invalid = len(scan.messages) - len(kept)
    if not any(topics[m.channel_id] == IMU_TOPIC for m in kept):
        raise SessionError(
            src_p, "MCAP file holds no valid /imu message: nothing to recover (nothing written)"
        )
    tmp = dst_p.with_name(dst_p.name + ".tmp")
    try:
        with open(tmp, "wb") as fh:
            writer = Writer(
                fh, compression=CompressionType.ZSTD, index_types=IndexType.ALL, enable_data_crcs=True
            )
            writer.start(profile="", library="magloc recover")
            schema_ids = {
                sid: writer.register_schema(sc.name, sc.encoding, sc.data) for sid, sc in scan.schemas.items()
            }
            channel_ids = {
                cid: writer.register_channel(
                    ch.topic, ch.message_encoding, schema_ids.get(ch.schema_id, 0), dict(ch.metadata)
                )
                for cid, ch in scan.channels.items()
            }
            if scan.metadata:
                writer.add_metadata(METADATA_NAME, scan.metadata)
            for m in kept:
                writer.add_message(
                    channel_ids[m.channel_id],
                    log_time=m.log_time,
                    data=m.data,
                    publish_time=m.publish_time,
                    sequence=m.sequence,
                )
            writer.finish()
            fh.flush()
            os.fsync(fh.fileno())
        _read_back(src_p, tmp, len(kept))
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, dst_p)
    return Recovery(
        written=len(kept),
        was_finished=scan.finished,
        damage=scan.damage,
        invalid=invalid,
        cut="" if scan.finished else scan.problem,
    )


def _read_back(src: Path, tmp: Path, expected: int) -> None:
    """Raise :class:`SessionError` (naming ``src``) unless ``tmp`` is a finished, undamaged MCAP walk
    holding exactly ``expected`` valid messages."""
    try:
        back = _scan(tmp)
        problems = []
        if not back.finished:
            problems.append(f"it {back.problem}")
        if back.damage:
            problems.append(back.damage)
        if len(back.messages) != expected:
            problems.append(f"it holds {len(back.messages)} messages, not {expected}")
        topics = {cid: ch.topic for cid, ch in back.channels.items()}
        bad = sum(not _valid_message(topics.get(m.channel_id, ""), m.data) for m in back.messages)
        if bad:
            problems.append(f"{bad} of its messages are invalid")
        if problems:
            raise SessionError(tmp, "; ".join(problems))
        read_walk_mcap(tmp)
    except SessionError as exc:
        raise SessionError(
            src, f"recovery failed, nothing written: the rewritten file does not read back ({exc.problem})"
        ) from None
