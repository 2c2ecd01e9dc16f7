"""Walk mode: log an MTi stream continuously to a crash-safe MCAP file (``magloc walk``).

Public face::

    record_walk(driver, out, *, rate_hz, labels, duration_s=None, stop=None, on_batch=None) -> WalkSummary

The driver must be measuring (``MtiDriver.start``).  The loop ends at ``duration_s`` (host monotonic
clock), when ``stop`` is set (Ctrl-C / SIGTERM in the CLI) or when the device vanishes; the file is finished
in every case and a :class:`WalkSummary` describes the recording.  A vanished device re-raises its
:class:`~recorder.errors.PortError` after the file is closed, with the summary attached as
``exc.summary``.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sessions.mcap_walk import McapWalkWriter

from .driver import MtiDriver, SampleBatch
from .errors import PortError

log = logging.getLogger(__name__)

STALL_S = 0.5
"""A silence of the device longer than this while measuring is logged as a stall."""


@dataclass(frozen=True)
class WalkSummary:
    """What a walk recording holds and what went wrong on the way.

    Attributes
    ----------
    path : str
        The MCAP file.
    samples : int
        Samples written.
    duration_s : float
        Device time from the first to the last sample (SampleTimeFine), s.
    rate_hz : float
        Measured rate: (samples - 1) / duration.
    packet_gaps, packets_missing : int
        PacketCounter gaps and the packets lost in them.
    checksum_errors, resyncs, bytes_skipped : int
        Splitter diagnostics.
    false_preambles, false_frames : int
        Splitter diagnostics: candidate frames with a bad checksum that no preamble follows (line noise,
        not frames the device sent), and frames with a good checksum that the stream contradicted.
    stalls : int
        Silences longer than :data:`STALL_S`; ``longest_silence_s`` the longest.
    device_errors : int
        Error 0x42 messages received while measuring.
    ended_by : str
        ``"duration"``, ``"stop"`` (signal / Ctrl-C) or ``"vanished"``.
    """

    path: str
    samples: int
    duration_s: float
    rate_hz: float
    packet_gaps: int
    packets_missing: int
    checksum_errors: int
    resyncs: int
    bytes_skipped: int
    stalls: int
    longest_silence_s: float
    device_errors: int
    ended_by: str
    false_preambles: int = 0
    false_frames: int = 0

    def lines(self) -> list[str]:
        return [
            f"walk     {self.path}",
            f"samples  {self.samples}",
            f"duration {self.duration_s:.2f} s",
            f"rate     {self.rate_hz:.2f} Hz",
            f"gaps     {self.packet_gaps} ({self.packets_missing} packets missing)",
            f"checksum errors {self.checksum_errors}",
            f"resyncs  {self.resyncs}",
            f"bytes skipped {self.bytes_skipped}",
            f"false preambles {self.false_preambles} ({self.false_frames} false frames)",
            f"stalls   {self.stalls} (longest silence {self.longest_silence_s:.2f} s)",
            f"device errors {self.device_errors}",
            f"ended by {self.ended_by}",
        ]


def record_walk(
    driver: MtiDriver,
    out: str | os.PathLike[str],
    *,
    rate_hz: float,
    labels: dict[str, str],
    device: str = "",
    duration_s: float | None = None,
    stop: threading.Event | None = None,
    on_batch: Callable[[SampleBatch], None] | None = None,
    extra_metadata: dict[str, str] | None = None,
) -> WalkSummary:
    """Log the measuring ``driver`` to ``out`` until the duration, ``stop`` or a vanished device.

    Parameters
    ----------
    on_batch : callable, optional
        Called with every non-empty :class:`~recorder.driver.SampleBatch` after it is written (the
        viewer follows the walk live through it).  Exceptions from it are logged, not raised.
    """
    path = Path(out)
    writer = McapWalkWriter(
        path,
        device=device,
        labels=labels,
        mag_unit="a.u.",
        sample_rate_hz=rate_hz,
        extra_metadata=extra_metadata,
    )
    stop = stop or threading.Event()
    start = time.monotonic()
    last_data = start
    stalls = 0
    seen_errors = 0
    last_checksum = 0
    first_tick: int | None = None
    last_tick: int | None = None
    ended_by = "stop"
    vanished: PortError | None = None
    try:
        batches = driver.read_batches(batch_s=0.05)
        while True:
            if stop.is_set():
                ended_by = "stop"
                break
            if duration_s is not None and time.monotonic() - start >= duration_s:
                ended_by = "duration"
                break
            try:
                batch = next(batches)
            except PortError as exc:
                vanished = exc
                ended_by = "vanished"
                break
            now = time.monotonic()
            if batch.n == 0:
                continue
            silence = now - last_data
            if silence > STALL_S and writer.samples:
                stalls += 1
                writer.log("warning", f"stall: no data from the device for {silence:.2f} s")
            last_data = now
            writer.add_samples(
                batch.packet_counter, batch.sample_time_fine, batch.acc, batch.gyr, batch.mag, batch.status
            )
            if first_tick is None:
                first_tick = int(batch.ticks[0])
            last_tick = int(batch.ticks[-1])
            for index, missing in batch.gaps.tolist():
                writer.log("warning", f"packet gap: {missing} packet(s) missing before sample {index}")
            stats = driver.stats
            if stats.checksum_errors > last_checksum:
                writer.log("warning", f"{stats.checksum_errors - last_checksum} frame(s) with a bad checksum")
                last_checksum = stats.checksum_errors
            for code, meaning in stats.device_errors[seen_errors:]:
                writer.log("error", f"device error 0x{code:02X}: {meaning}")
            seen_errors = len(stats.device_errors)
            if on_batch is not None:
                try:
                    on_batch(batch)
                except Exception:  # noqa: BLE001 - a viewer bug must not stop the recording
                    log.exception("on_batch callback failed")
        if vanished is not None:
            writer.log("error", str(vanished))
    finally:
        writer.close()
    stats = driver.stats
    duration = 0.0 if first_tick is None or last_tick is None else (last_tick - first_tick) / 10_000
    summary = WalkSummary(
        path=str(path),
        samples=writer.samples,
        duration_s=duration,
        rate_hz=(writer.samples - 1) / duration if duration > 0 else float("nan"),
        packet_gaps=stats.packet_gaps,
        packets_missing=stats.packets_missing,
        checksum_errors=stats.checksum_errors,
        resyncs=stats.resyncs,
        bytes_skipped=stats.bytes_skipped,
        stalls=stalls,
        longest_silence_s=float(np.round(stats.longest_silence_s, 3)),
        device_errors=len(stats.device_errors),
        ended_by=ended_by,
        false_preambles=stats.false_preambles,
        false_frames=stats.false_frames,
    )
    if vanished is not None:
        vanished.summary = summary  # type: ignore[attr-defined]
        raise vanished
    return summary
