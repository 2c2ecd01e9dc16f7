"""The MTi device driver over pyserial: handshake, device info, output configuration, baud change, reading.

Public face::

    MtiDriver(port, *, baud=115200, timeout_s=0.5, exclusive=True)   # a port path or a pyserial URL
        .open() / .close()  (or ``with``)
        .go_to_config()                  # GoToConfig with retries, then the Reset/WakeUp fallback
        .device_info() -> DeviceInfo     # DeviceID, ProductCode, FirmwareRev, HardwareVersion, Configuration
        .configure_output(rate_hz)       # counter, time, acc, gyr, mag, status; checks the echo
        .change_baudrate(rate)           # SetBaudrate, Reset, reopen at the new rate, WakeUp/WakeUpAck
        .go_to_measurement()
        .read_batches() -> Iterator[SampleBatch]   # numpy arrays; .stats: StreamStatistics
        .request(frame, reply_mid) -> Frame         # any message; Error 0x42 -> DeviceError

This is the only module of magloc that imports ``serial``.  The Xbus bytes come from :mod:`recorder.codec`.
"""

from __future__ import annotations

import errno
import logging
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
import serial

from sessions.mcap_walk import PacketGapTracker, SampleTimeUnwrapper

from . import codec
from .errors import DeviceError, DeviceTimeout, PortError, RecorderError, XbusError
from .protocol import (
    DATA_ID_FULL_TYPE_MASK,
    DATA_IDS_BY_NAME,
    FREQ_MAX,
    LEGACY_PERIOD_CLOCK_HZ,
    MAG_MAX_HZ,
    MID,
    TICKS_PER_S,
)

try:
    from termios import error as _TermiosError  # a vanished pty fails tcflush with this, not OSError
except ImportError:  # not POSIX
    _TermiosError = OSError  # type: ignore[misc,assignment]
PORT_ERRORS = (serial.SerialException, OSError, _TermiosError)
"""What pyserial raises when the port goes away under it."""

log = logging.getLogger(__name__)

WAKEUP_TIMEOUT_S = 3.0
"""How long to wait for WakeUp after a Reset (a real MTi-G-700 took ~1.7 s)."""

_ID = DATA_IDS_BY_NAME
OUTPUT_IDS: tuple[tuple[str, int], ...] = (
    ("PacketCounter", _ID["PacketCounter"]),
    ("SampleTimeFine", _ID["SampleTimeFine"]),
    ("Acceleration", _ID["Acceleration"]),
    ("RateOfTurn", _ID["RateOfTurn"]),
    ("MagneticField", _ID["MagneticField"]),
    ("StatusWord", _ID["StatusWord"]),
)
"""What the recorder asks for (Float32 precision: the ids with format bits 0)."""
_EVERY_MESSAGE = {_ID["PacketCounter"], _ID["SampleTimeFine"], _ID["StatusWord"]}

LEGACY_OUTPUT_MODE = 0x0002
"""Legacy SetOutputMode: calibrated data (acc, gyr, mag)."""
LEGACY_OUTPUT_SETTINGS = 0x00000001
"""Legacy SetOutputSettings: sample counter, Float32."""


class OutputConfigError(RecorderError):
    """The device's output-configuration echo does not give what the recorder needs."""


@dataclass(frozen=True)
class DeviceInfo:
    """What the device says it is.

    Attributes
    ----------
    device_id : int
        DeviceID (0x01 reply).
    product_code : str
        ProductCode, e.g. ``"MTi-30-2A5G4"``.
    firmware : str
        FirmwareRev, e.g. ``"1.8.2 build 42 rev 305441741"``.
    hardware : str
        HardwareVersion ``"major.minor"`` (``""`` if the device does not answer it).
    configuration : codec.Configuration
        The 118-byte Configuration reply.
    """

    device_id: int
    product_code: str
    firmware: str
    hardware: str
    configuration: codec.Configuration

    @property
    def device_id_hex(self) -> str:
        return f"{self.device_id:08X}"

    def describe(self) -> str:
        return f"{self.product_code} {self.device_id_hex} (firmware {self.firmware})"


@dataclass(frozen=True, eq=False)
class SampleBatch:
    """Samples decoded from one read of the port.

    Attributes
    ----------
    packet_counter : ndarray of int64, shape (N,)
        PacketCounter (wraps at 65536; legacy MTData: the sample counter).
    sample_time_fine : ndarray of int64, shape (N,)
        SampleTimeFine as sent, 0.1 ms ticks (wrapping); legacy MTData: derived from the counter.
    ticks : ndarray of int64, shape (N,)
        SampleTimeFine unwrapped (monotonic device clock), 0.1 ms ticks.
    acc, gyr, mag : ndarray, shape (N, 3)
        Body frame, m/s², rad/s and a.u.; NaN rows where the message did not carry the quantity.
    status : ndarray of int64, shape (N,)
        StatusWord (0 if not sent).
    gaps : ndarray of int64, shape (G, 2)
        PacketCounter gaps found in this batch: (index within the recording of the first sample after
        the gap, packets missing).
    arrival_s : float
        Host ``time.monotonic()`` of the read (diagnostics only; time comes from the device).
    """

    packet_counter: np.ndarray
    sample_time_fine: np.ndarray
    ticks: np.ndarray
    acc: np.ndarray
    gyr: np.ndarray
    mag: np.ndarray
    status: np.ndarray
    gaps: np.ndarray
    arrival_s: float

    @property
    def n(self) -> int:
        return int(self.packet_counter.shape[0])

    @property
    def time_s(self) -> np.ndarray:
        """Device time, seconds (unwrapped SampleTimeFine)."""
        return self.ticks * (1.0 / TICKS_PER_S)


@dataclass
class StreamStatistics:
    """Diagnostics of reading the stream (settings and state live elsewhere).

    Attributes
    ----------
    frames : int
        Valid frames of any kind.
    samples : int
        Data messages decoded into samples.
    checksum_errors, bytes_skipped, resyncs, length_errors, false_preambles, false_frames : int
        From the codec's splitter (ErrorPolicy.COUNT); ``recorder.frames.StreamStats`` says what each is.
    packet_gaps, packets_missing, duplicates : int
        PacketCounter gaps (16-bit wrap), packets lost in them, repeated counters.
    bytes_read : int
        Bytes read from the port.
    device_errors : list of (int, str)
        Error 0x42 messages received while measuring.
    other_frames : int
        Frames that are neither data nor errors.
    longest_silence_s : float
        Longest time without any byte from the device while reading.
    """

    frames: int = 0
    samples: int = 0
    checksum_errors: int = 0
    bytes_skipped: int = 0
    resyncs: int = 0
    length_errors: int = 0
    false_preambles: int = 0
    false_frames: int = 0
    packet_gaps: int = 0
    packets_missing: int = 0
    duplicates: int = 0
    bytes_read: int = 0
    device_errors: list[tuple[int, str]] = field(default_factory=list)
    other_frames: int = 0
    longest_silence_s: float = 0.0


def _port_error(port: str, exc: BaseException) -> PortError:
    code = getattr(exc, "errno", None)
    text = str(exc)
    if code == errno.ENOENT or "No such file" in text:
        return PortError(f"{port}: no such serial port")
    if code == errno.EACCES or "Permission denied" in text:
        return PortError(
            f"{port}: permission denied (add yourself to the 'dialout' group, or check the mode)"
        )
    if code in (errno.EAGAIN, errno.EBUSY) or "exclusively lock" in text or "busy" in text.lower():
        return PortError(f"{port}: port is busy (another program has it open)")
    if code == errno.EISDIR:
        return PortError(f"{port}: is a directory, not a serial port")
    if "Inappropriate ioctl" in text or code == errno.ENOTTY:
        return PortError(f"{port}: not a serial port (cannot configure it)")
    return PortError(f"{port}: {text}")


class MtiDriver:
    """An Xsens MTi on a serial port (or any pyserial URL, e.g. ``loop://`` in tests).

    Parameters
    ----------
    port : str
        Device path (``/dev/ttyUSB0``, a pseudo-terminal) or pyserial URL.
    baud : int
        Baud rate to open the port at.
    timeout_s : float
        Time allowed for each reply.
    exclusive : bool
        Lock the port so a second program cannot open it (POSIX ``flock``).
    goto_config_tries : int
        GoToConfig attempts before the Reset fallback.
    resets : int
        Reset attempts before giving up with :class:`DeviceTimeout`.
    wakeup_timeout_s : float
        Time allowed for WakeUp after each Reset.
    """

    def __init__(
        self,
        port: str,
        *,
        baud: int = 115_200,
        timeout_s: float = 0.5,
        exclusive: bool = True,
        goto_config_tries: int = 4,
        resets: int = 1,
        wakeup_timeout_s: float = WAKEUP_TIMEOUT_S,
    ) -> None:
        self.port = str(port)
        self.baud = int(baud)
        self.timeout_s = float(timeout_s)
        self.exclusive = exclusive
        self.goto_config_tries = goto_config_tries
        self.resets = resets
        self.wakeup_timeout_s = wakeup_timeout_s
        self.stats = StreamStatistics()
        self.legacy = False
        self.rate_hz = 100.0
        self._legacy_layout: codec.LegacyLayout | None = None
        self._ser: serial.SerialBase | None = None
        self._splitter = codec.FrameSplitter(codec.ErrorPolicy.COUNT)
        self._pending: list[codec.Frame] = []
        self._clock = SampleTimeUnwrapper()
        self._gaps = PacketGapTracker()
        self._counter_clock = SampleTimeUnwrapper()
        self._baseline = (0, 0, 0, 0, 0, 0)

    # --- port

    def open(self) -> MtiDriver:
        """Open the port; every failure becomes one clear :class:`PortError`."""
        try:
            self._ser = serial.serial_for_url(
                self.port, baudrate=self.baud, timeout=0.02, write_timeout=2.0, exclusive=self.exclusive
            )
        except (*PORT_ERRORS, ValueError) as exc:
            raise _port_error(self.port, exc) from None
        self._splitter = codec.FrameSplitter(codec.ErrorPolicy.COUNT)
        self._baseline = (0, 0, 0, 0, 0, 0)
        self._pending = []
        return self

    def close(self) -> None:
        if self._ser is not None:
            try:
                self._ser.close()
            except PORT_ERRORS:
                pass
            self._ser = None

    def __enter__(self) -> MtiDriver:
        if self._ser is None:
            self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def serial(self) -> serial.SerialBase:
        if self._ser is None:
            raise PortError(f"{self.port}: port is not open")
        return self._ser

    def send(self, frame: bytes) -> None:
        """Write one frame."""
        try:
            self.serial.write(frame)
            self.serial.flush()
        except PORT_ERRORS as exc:
            raise PortError(f"{self.port}: write failed ({exc}); was the device unplugged?") from None

    def _read_raw(self) -> bytes:
        ser = self.serial
        try:
            waiting = ser.in_waiting
            data = ser.read(waiting if waiting > 0 else 1)
        except PORT_ERRORS as exc:
            raise PortError(f"{self.port}: the device vanished while reading ({exc})") from None
        self.stats.bytes_read += len(data)
        return data

    def _frames(self) -> list[codec.Frame]:
        """Frames completed by what the port holds now (waits at most the read timeout, 20 ms)."""
        if self._pending:
            frames, self._pending = self._pending, []
            return frames
        data = self._read_raw()
        return self._splitter.feed(data) if data else []

    def discard_input(self) -> None:
        """Drop what is buffered (host side and in the splitter)."""
        try:
            self.serial.reset_input_buffer()
        except PORT_ERRORS as exc:
            reason = exc.args[-1] if isinstance(exc, _TermiosError) and exc.args else exc
            raise PortError(f"{self.port}: the device vanished ({reason})") from None
        self._splitter = codec.FrameSplitter(codec.ErrorPolicy.COUNT)
        self._baseline = (0, 0, 0, 0, 0, 0)
        self._pending = []

    # --- request / reply

    def wait_for(self, mids: set[int], timeout_s: float | None = None, *, what: str = "") -> codec.Frame:
        """The next frame whose MID is in ``mids``, skipping streamed data; Error 0x42 -> DeviceError."""
        timeout = self.timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout
        skipped = 0
        while True:
            frames = self._frames()
            if not frames and time.monotonic() >= deadline:
                # The line went quiet with a candidate frame still incomplete: a frame whose tail was
                # lost (a buffer overflowed while nobody read) swallows the reply behind it, and a device
                # in Config sends nothing more to complete it. Give that candidate up and look again.
                frames = self._splitter.close()
            for i, frame in enumerate(frames):
                if frame.mid in mids:
                    self._pending = frames[i + 1 :] + self._pending
                    return frame
                if frame.mid == MID.ERROR:
                    self._pending = frames[i + 1 :] + self._pending
                    code, meaning, extra = codec.parse_error(frame.payload)
                    raise DeviceError(code, meaning, extra)
                skipped += 1
            if time.monotonic() >= deadline:
                names = ", ".join(_mid_name(m) for m in sorted(mids))
                raise DeviceTimeout(
                    f"{self.port}: no {what or names} from the device within {timeout:g} s"
                    f" ({skipped} other frames, {self._splitter.bytes_skipped} bytes of noise seen;"
                    f" is it an MTi at {self.baud} baud?)"
                )

    def request(self, frame: bytes, reply_mid: int, timeout_s: float | None = None) -> codec.Frame:
        """Send ``frame`` and return the reply with MID ``reply_mid`` (Error 0x42 -> DeviceError)."""
        self.send(frame)
        return self.wait_for({reply_mid}, timeout_s, what=_mid_name(reply_mid))

    # --- handshake

    def go_to_config(self) -> None:
        """Get the device into Config state (reference §1.8, §4).

        GoToConfig is sent up to ``goto_config_tries`` times (streamed MTData2 skipped while waiting for
        the ack); then Reset, whose WakeUp is answered with WakeUpAck within its 500 ms window.
        """
        for attempt in range(1, self.goto_config_tries + 1):
            try:
                self.request(codec.goto_config(), MID.GOTO_CONFIG_ACK)
                log.debug("GoToConfig acknowledged at try %d", attempt)
                return
            except DeviceTimeout:
                log.info("%s: GoToConfig try %d unanswered", self.port, attempt)
        for attempt in range(1, self.resets + 1):
            log.info(
                "%s: device ignores GoToConfig; sending Reset (%d of %d)", self.port, attempt, self.resets
            )
            self.send(codec.reset())
            try:
                self.wait_for({MID.WAKEUP}, self.wakeup_timeout_s, what="WakeUp after Reset")
            except DeviceTimeout:
                continue
            self.send(codec.wakeup_ack())
            try:
                self.request(codec.goto_config(), MID.GOTO_CONFIG_ACK)
                return
            except DeviceTimeout:
                continue
        raise DeviceTimeout(
            f"{self.port}: the device never answered GoToConfig ({self.goto_config_tries} tries of "
            f"{self.timeout_s:g} s, {self.resets} Reset(s)); is it an MTi, powered, at {self.baud} baud?"
        )

    def device_info(self) -> DeviceInfo:
        """DeviceID, ProductCode, FirmwareRev, HardwareVersion and Configuration (Config state)."""
        did = codec.parse_device_id(self.request(codec.req_device_id(), MID.DEVICE_ID).payload)
        product = codec.parse_product_code(self.request(codec.req_product_code(), MID.PRODUCT_CODE).payload)
        firmware = str(
            codec.parse_firmware_rev(self.request(codec.req_firmware_rev(), MID.FIRMWARE_REV).payload)
        )
        try:
            hw = codec.parse_hardware_version(
                self.request(codec.req_hardware_version(), MID.HARDWARE_VERSION).payload
            )
            hardware = f"{hw.major}.{hw.minor}"
        except DeviceError:
            hardware = ""  # older devices answer Error 0x04
        config = codec.Configuration.from_payload(
            self.request(codec.req_configuration(), MID.CONFIGURATION).payload
        )
        return DeviceInfo(did, product, firmware, hardware, config)

    def configure_output(self, rate_hz: int, *, mag_max_hz: int = MAG_MAX_HZ) -> list[tuple[int, int]]:
        """Ask for the recorder's outputs at ``rate_hz`` (mag at min(rate, 100)) and check the echo.

        A legacy MTi that answers Error 0x04 is configured with SetOutputMode/Settings/Period instead
        (calibrated data + sample counter) and read as MTData (0x32).

        Returns
        -------
        list of (data id, frequency)
            The echo: what the device will really send.
        """
        rate = int(rate_hz)
        if rate < 1:
            raise OutputConfigError(f"rate must be at least 1 Hz, got {rate_hz}")
        entries = []
        for name, did in OUTPUT_IDS:
            freq = (
                FREQ_MAX
                if did in _EVERY_MESSAGE
                else min(rate, mag_max_hz)
                if name == "MagneticField"
                else rate
            )
            entries.append((did, freq))
        try:
            reply = self.request(codec.set_output_configuration(entries), MID.OUTPUT_CONFIGURATION)
        except DeviceError as exc:
            if exc.code != 0x04:
                raise
            log.info("%s: SetOutputConfiguration not implemented: configuring legacy MTData", self.port)
            return self._configure_legacy(rate)
        echo = codec.parse_output_configuration(reply.payload)
        got = {did & DATA_ID_FULL_TYPE_MASK: freq for did, freq in echo}
        for name, did in OUTPUT_IDS:
            if did not in got:
                raise OutputConfigError(
                    f"the device will not send {name} (0x{did:04X}); its echo is "
                    + ", ".join(f"0x{d:04X}@{f}" for d, f in echo)
                )
            if did in _EVERY_MESSAGE and got[did] != FREQ_MAX:
                raise OutputConfigError(
                    f"{name} echoed at {got[did]} Hz, expected 0xFFFF (with every message)"
                )
        for name in ("Acceleration", "RateOfTurn"):
            if got[_ID[name]] != rate:
                raise OutputConfigError(
                    f"the device sends {name} at {got[_ID[name]]} Hz instead of {rate} Hz"
                )
        mag = got[_ID["MagneticField"]]
        if mag != min(rate, mag_max_hz):
            log.warning("%s: magnetometer at %d Hz (asked %d Hz)", self.port, mag, min(rate, mag_max_hz))
        self.legacy = False
        self.rate_hz = float(rate)
        return echo

    def _configure_legacy(self, rate: int) -> list[tuple[int, int]]:
        period = int(round(LEGACY_PERIOD_CLOCK_HZ / rate))
        self.request(codec.set_output_mode(LEGACY_OUTPUT_MODE), MID.SET_OUTPUT_MODE_ACK)
        self.request(codec.set_output_settings(LEGACY_OUTPUT_SETTINGS), MID.SET_OUTPUT_SETTINGS_ACK)
        self.request(codec.set_period(period), MID.SET_PERIOD_ACK)
        self.request(codec.set_output_skip_factor(0), MID.SET_OUTPUT_SKIP_FACTOR_ACK)
        config = codec.Configuration.from_payload(
            self.request(codec.req_configuration(), MID.CONFIGURATION).payload
        )
        self._legacy_layout = codec.LegacyLayout.from_configuration(config)
        names = {f.name for f in self._legacy_layout.fields}
        if not {"Acceleration", "MagneticField", "SampleCounter"} <= names:
            raise OutputConfigError(
                f"legacy device reports output fields {sorted(names)}: no acc/mag/counter"
            )
        self.legacy = True
        self.rate_hz = config.output_rate_hz
        return [(0, int(round(self.rate_hz)))]

    def go_to_measurement(self) -> None:
        """GoToMeasurement; the statistics start afresh (the handshake's noise is not counted)."""
        self.request(codec.goto_measurement(), MID.GOTO_MEASUREMENT_ACK)
        s = self._splitter
        self._baseline = (
            s.checksum_errors,
            s.bytes_skipped,
            s.resyncs,
            s.length_errors,
            s.false_preambles,
            s.false_frames,
        )
        self.stats = StreamStatistics()
        self._clock = SampleTimeUnwrapper()
        self._counter_clock = SampleTimeUnwrapper()
        self._gaps = PacketGapTracker()

    def baudrate(self) -> int:
        """The device's current baud rate (ReqBaudrate)."""
        return codec.parse_baudrate(self.request(codec.req_baudrate(), MID.REQ_BAUDRATE_ACK).payload)

    def change_baudrate(self, rate: int) -> None:
        """SetBaudrate, Reset, reopen the port at ``rate``, WakeUp/WakeUpAck (LLCP §4.1, §5.3.3).

        Falls back to GoToConfig if the WakeUp was missed while reopening.
        """
        frame = codec.set_baudrate(rate)  # raises XbusError for a rate without a code
        self.request(frame, MID.REQ_BAUDRATE_ACK)
        self.request(codec.reset(), MID.RESET_ACK)
        self.close()
        self.baud = int(rate)
        self.open()
        try:
            self.wait_for({MID.WAKEUP}, self.wakeup_timeout_s, what="WakeUp at the new baud rate")
            self.send(codec.wakeup_ack())
        except DeviceTimeout:
            log.info("%s: no WakeUp seen after the baud change; trying GoToConfig", self.port)
        self.go_to_config()
        if self.baudrate() != rate:
            raise DeviceError(0x20, f"device reports a baud rate other than {rate} after the change")

    def start(self, rate_hz: int, *, baud: int | None = None) -> DeviceInfo:
        """The whole sequence: Config, device info, output, optional baud change, Measurement."""
        self.go_to_config()
        info = self.device_info()
        self.configure_output(rate_hz)
        if baud is not None and baud != self.baud:
            self.change_baudrate(baud)
        self.go_to_measurement()
        return info

    # --- reading

    def read_batches(self, *, batch_s: float = 0.05) -> Iterator[SampleBatch]:
        """Samples as they come, in batches of about ``batch_s`` (an empty batch when nothing came).

        A port that vanishes ends the iteration with :class:`PortError` after the samples read before.
        """
        rows: list[tuple] = []
        last_yield = time.monotonic()
        last_byte = last_yield
        while True:
            try:
                data = self._read_raw()
            except PortError:
                if rows:
                    yield self._batch(rows, time.monotonic())
                self._update_splitter_stats()
                raise
            now = time.monotonic()
            if data:
                self.stats.longest_silence_s = max(self.stats.longest_silence_s, now - last_byte)
                last_byte = now
                frames = self._pending + self._splitter.feed(data)
                self._pending = []
                for frame in frames:
                    self._decode(frame, rows)
            if now - last_yield >= batch_s:
                self._update_splitter_stats()
                yield self._batch(rows, now)
                rows = []
                last_yield = now

    def _update_splitter_stats(self) -> None:
        s, base = self._splitter, self._baseline
        self.stats.checksum_errors = s.checksum_errors - base[0]
        self.stats.bytes_skipped = s.bytes_skipped - base[1]
        self.stats.resyncs = s.resyncs - base[2]
        self.stats.length_errors = s.length_errors - base[3]
        self.stats.false_preambles = s.false_preambles - base[4]
        self.stats.false_frames = s.false_frames - base[5]

    def _decode(self, frame: codec.Frame, rows: list[tuple]) -> None:
        self.stats.frames += 1
        if frame.mid == MID.MTDATA2:
            try:
                d = codec.decode_mtdata2(frame.payload)
            except XbusError as exc:
                log.warning("%s: undecodable MTData2 skipped: %s", self.port, exc)
                return
            rows.append(
                (
                    d.get("PacketCounter", -1),
                    d.get("SampleTimeFine", -1),
                    d.get("Acceleration"),
                    d.get("RateOfTurn"),
                    d.get("MagneticField"),
                    d.get("StatusWord", d.get("StatusByte", 0)),
                )
            )
        elif frame.mid == MID.MTDATA and self._legacy_layout is not None:
            try:
                d = codec.decode_mtdata(frame.payload, self._legacy_layout)
            except XbusError as exc:
                log.warning("%s: undecodable MTData skipped: %s", self.port, exc)
                return
            rows.append(
                (
                    d.get("SampleCounter", -1),
                    -1,
                    d.get("Acceleration"),
                    d.get("RateOfTurn"),
                    d.get("MagneticField"),
                    d.get("Status", 0),
                )
            )
        elif frame.mid == MID.ERROR:
            code, meaning, _ = codec.parse_error(frame.payload)
            self.stats.device_errors.append((code, meaning))
            log.warning("%s: device error while measuring: 0x%02X %s", self.port, code, meaning)
        else:
            self.stats.other_frames += 1

    def _batch(self, rows: list[tuple], now: float) -> SampleBatch:
        n = len(rows)
        nan3 = (np.nan, np.nan, np.nan)
        counter = np.array([r[0] for r in rows], dtype=np.int64).reshape(n)
        stf = np.array([r[1] for r in rows], dtype=np.int64).reshape(n)
        acc = np.array([r[2] or nan3 for r in rows], dtype=np.float64).reshape(n, 3)
        gyr = np.array([r[3] or nan3 for r in rows], dtype=np.float64).reshape(n, 3)
        mag = np.array([r[4] or nan3 for r in rows], dtype=np.float64).reshape(n, 3)
        status = np.array([r[5] for r in rows], dtype=np.int64).reshape(n)
        if n and (self.legacy or np.any(stf < 0)):
            # No SampleTimeFine (legacy MTData): the 16-bit sample counter, unwrapped, at the set rate.
            counts = self._counter_clock_unwrap(counter)
            stf = np.round(counts * (TICKS_PER_S / self.rate_hz)).astype(np.int64)
            ticks = stf
        else:
            ticks = self._clock.unwrap(stf)
        gaps = self._gaps.update(counter)
        self.stats.samples += n
        self.stats.packet_gaps = self._gaps.gaps
        self.stats.packets_missing = self._gaps.missing
        self.stats.duplicates = self._gaps.duplicates
        return SampleBatch(counter, stf, ticks, acc, gyr, mag, status, gaps, now)

    def _counter_clock_unwrap(self, counter: np.ndarray) -> np.ndarray:
        # The 16-bit counter is a clock with a 65536 wrap: reuse the unwrapper with that modulus.
        clock = self._counter_clock
        clock.wrap = 65536
        return clock.unwrap(counter)


def _mid_name(mid: int) -> str:
    try:
        return f"{MID(mid).name} (0x{mid:02X})"
    except ValueError:
        return f"MID 0x{mid:02X}"


FRAME_BYTES_FULL = 69
"""Bytes per MTData2 frame of the recorder's output (Float32, every field): reference §1.6."""


def check_throughput(rate_hz: float, baud: int) -> None:
    """Refuse a rate the baud rate cannot carry (8N1: 10 bits per byte); the MTi would report Error 0x29."""
    need = FRAME_BYTES_FULL * rate_hz * 10
    if need > 0.95 * baud:
        enough = min(
            (b for b in (230_400, 460_800, 921_600, 2_000_000) if b * 0.95 >= need), default=4_000_000
        )
        raise OutputConfigError(
            f"{rate_hz:g} Hz needs about {need / 1000:.0f} kbit/s but {baud} baud carries "
            f"{baud / 1000:.1f} kbit/s; use --baud {enough}"
        )


def connect(
    port: str,
    *,
    baud: int = 115_200,
    rate_hz: int = 100,
    mag_max_hz: int = MAG_MAX_HZ,
    timeout_s: float = 0.5,
    device_baud: int | None = None,
    exclusive: bool = True,
) -> tuple[MtiDriver, DeviceInfo]:
    """Open ``port``, bring the device to Config, read its identity, set the output and baud, measure.

    The device is first looked for at ``device_baud`` (default: ``baud``); if it does not answer there
    and ``baud`` is not the factory default 115 200, it is looked for at 115 200 and switched to ``baud``
    (SetBaudrate, Reset, reopen).

    Returns
    -------
    (MtiDriver, DeviceInfo)
        The driver measuring at ``rate_hz`` over ``baud``.
    """
    check_throughput(rate_hz, baud)
    first = device_baud or baud
    driver = MtiDriver(
        port,
        baud=first,
        timeout_s=timeout_s,
        exclusive=exclusive,
        goto_config_tries=4 if first == 115_200 or device_baud else 2,
        resets=1 if first == 115_200 or device_baud else 0,
        wakeup_timeout_s=min(WAKEUP_TIMEOUT_S, max(1.0, 6 * timeout_s)),
    )
    driver.open()
    try:
        try:
            driver.go_to_config()
        except DeviceTimeout:
            if device_baud is not None or first == 115_200:
                raise
            log.info("%s: no answer at %d baud; looking at 115200", port, first)
            driver.close()
            driver.baud = 115_200
            driver.goto_config_tries, driver.resets = 4, 1
            driver.open()
            driver.go_to_config()
        info = driver.device_info()
        driver.configure_output(rate_hz, mag_max_hz=mag_max_hz)
        if driver.baud != baud:
            driver.change_baudrate(baud)
        driver.go_to_measurement()
    except BaseException:
        driver.close()
        raise
    return driver, info
