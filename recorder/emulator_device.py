"""The emulated MTi as a device model: frames in, reply bytes out, on the codec; no I/O, no clock of its own.

``MtiDevice(settings, world, now=t)`` is a pure state machine over explicit times (``time.monotonic``
seconds in the emulator, any numbers in tests):

``handle(frame, now) -> list[bytes]``
    One host frame (already split) -> the reply frames.
``receive(data, now) -> list[bytes]``
    Host bytes as they arrive: split into frames (the device's own ``FrameSplitter``) and handled.
``poll(now) -> list[bytes]``
    The Reset / WakeUp timers (``advance``), then the data messages due by ``now`` (``stream``): MTData2
    (or legacy MTData) on a drift-free schedule, with the faults of ``settings.faults`` applied.

The behaviour is a real MTi's (LLCP §4, §5.3; docs/recorder.md): GoToConfig in both states, the Reset /
WakeUp procedure with its 500 ms window, SetOutputConfiguration echoing what it will really send, baud
changes applied after Reset, Error 0x04 for what it does not implement, legacy MTData. Every frame is
built by the codec (``recorder.messages``, ``recorder.mtdata2``, ``recorder.legacy``); every id and code
comes from ``recorder.protocol``. The pseudo-terminal around it is ``recorder.emulator``.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

import numpy as np

from .emulator_settings import EmulatorSettings, EmulatorStats
from .emulator_world import World
from .errors import FrameError, XbusError
from .frames import Frame, FrameSplitter
from .legacy import LegacyLayout, mtdata_frame
from .messages import (
    Configuration,
    FirmwareRevision,
    HardwareVersion,
    MessageType,
    Sender,
    configuration_reply,
    device_id_reply,
    error_reply,
    firmware_rev_reply,
    hardware_version_reply,
    message_type,
    output_configuration_reply,
    product_code_reply,
)
from .mtdata2 import mtdata2_frame
from .protocol import (
    BIDS_ACCEPTED,
    DATA_ID_FULL_TYPE_MASK,
    DATA_IDS,
    DATA_IDS_BY_NAME,
    FREQ_MAX,
    LEGACY_DEFAULT_PERIOD,
    LEGACY_MIN_PERIOD,
    LEGACY_MODE_OUTPUT_CONFIGURATION,
    LEGACY_PERIOD_CLOCK_HZ,
    LEGACY_SKIP_POLL,
    MAX_OUTPUT_CONFIGURATION_ENTRIES,
    MID,
    OUTPUT_MODE_BITS,
    PACKET_COUNTER_WRAP,
    PREAMBLE,
    SAMPLE_TIME_FINE_WRAP,
    STATUS_WORD_BITS,
    TICKS_PER_S,
    WAKEUP_WINDOW_S,
    ErrorCode,
)

log = logging.getLogger(__name__)

_M = MessageType
_ID = DATA_IDS_BY_NAME

# What the emulated MTi can put in an MTData2 message.
_TIMESTAMP_IDS = {_ID["PacketCounter"], _ID["SampleTimeFine"], _ID["SampleTimeCoarse"]}
_STATUS_IDS = {_ID["StatusByte"], _ID["StatusWord"]}
_SENSOR_IDS = {_ID["Acceleration"], _ID["RateOfTurn"], _ID["MagneticField"], _ID["Temperature"]}
_MAX_SENSOR_HZ = 2000
"""Highest acc/gyr rate (MT0605P, 10-series)."""
_TEMPERATURE_MAX_HZ = 1
_TEMPERATURE_C = 24.5
_STATUS_BIT = {name: bit for bit, name in STATUS_WORD_BITS.items()}
_STATUS = (1 << _STATUS_BIT["SelfTest"]) | (1 << _STATUS_BIT["FilterValid"])
"""StatusWord sent with every message: self-test passed, filter valid (0x00000003)."""
_FIRMWARE_BUILD, _FIRMWARE_SCM = 42, 0x1234ABCD
"""Build and SCM reference of the 11-byte FirmwareRev reply."""
_LEGACY_OUTPUT_MODE = OUTPUT_MODE_BITS["Calibrated"]
_LEGACY_OUTPUT_SETTINGS = 0x00000001  # sample counter, Float32
_CONFIGURATION_DATE, _CONFIGURATION_TIME = b"20240101", b"12000000"
_CATCH_UP_S = 2.0
"""At most this much streaming is caught up at once after a stall of the caller."""

DEFAULT_OUTPUT: tuple[tuple[int, int], ...] = (
    (_ID["PacketCounter"], FREQ_MAX),
    (_ID["SampleTimeFine"], FREQ_MAX),
    (_ID["Acceleration"], 100),
    (_ID["RateOfTurn"], 100),
    (_ID["MagneticField"], 100),
    (_ID["StatusWord"], FREQ_MAX),
)
"""The output configuration at power-up (100 Hz, Float32)."""


class State(Enum):
    """The MT's state (LLCP §4)."""

    CONFIG = "config"
    MEASUREMENT = "measurement"
    RESETTING = "resetting"
    """Between the Reset ack and the WakeUp message (``settings.reset_delay_s``): deaf."""
    WAKEUP = "wakeup"
    """The 500 ms window after WakeUp: only WakeUpAck is heard."""


# ------------------------------------------------------------------------------------------ output plan


@dataclass(frozen=True)
class OutputPlan:
    """The effective output: message rate and, per data id, every how many messages it is included.

    Attributes
    ----------
    rate_hz : float
        Data messages per second.
    entries : tuple of (int, int)
        (data id as requested, effective frequency): the 0xC1 echo.
    every : tuple of (int, int)
        (data id, include it in every k-th message).
    """

    rate_hz: float
    entries: tuple[tuple[int, int], ...]
    every: tuple[tuple[int, int], ...]


def _cap_hz(base: int, mag_max_hz: int) -> int:
    if base == _ID["MagneticField"]:
        return mag_max_hz
    return _TEMPERATURE_MAX_HZ if base == _ID["Temperature"] else _MAX_SENSOR_HZ


def plan_output(requested: list[tuple[int, int]], mag_max_hz: int) -> OutputPlan:
    """What a device does with a SetOutputConfiguration list: drop what it cannot produce, cap rates.

    Timestamp and status ids go with every message and are echoed as 0xFFFF; a frequency of 0 or 0xFFFF
    means the maximum; the message rate is the highest sensor rate and every other id is sent every
    ``round(rate / f)``-th message (its echoed frequency is ``rate / k``).
    """
    sensors: list[tuple[int, int]] = []
    for did, freq in requested:
        base = did & DATA_ID_FULL_TYPE_MASK
        if base not in _SENSOR_IDS:
            continue
        cap = _cap_hz(base, mag_max_hz)
        f = cap if freq in (0, FREQ_MAX) else min(int(freq), cap)
        sensors.append((did, max(f, 1)))
    rate = float(max((f for _, f in sensors), default=100))
    entries: list[tuple[int, int]] = []
    every: list[tuple[int, int]] = []
    for did, _freq in requested:
        base = did & DATA_ID_FULL_TYPE_MASK
        if base in _TIMESTAMP_IDS or base in _STATUS_IDS:
            entries.append((did, FREQ_MAX))
            every.append((did, 1))
        elif base in _SENSOR_IDS:
            f = dict(sensors)[did]
            k = max(1, int(round(rate / f)))
            entries.append((did, int(round(rate / k))))
            every.append((did, k))
    return OutputPlan(rate, tuple(entries), tuple(every))


# ----------------------------------------------------------------------------------------------- device


class MtiDevice:
    """An MTi as a pure state machine: ``handle(frame, now)`` and ``poll(now)`` return the bytes it sends.

    Parameters
    ----------
    settings : EmulatorSettings
        Identity, output, faults (the world's part is read by ``world``).
    world : World, optional
        What the sensors measure; ``World(settings)`` by default.
    now : float
        Power-up time, seconds (the SampleTimeFine clock starts at ``settings.clock_start_ticks`` then).
    on_event : callable, optional
        Called with one line of text for each notable change of state (also logged).
    """

    def __init__(
        self,
        settings: EmulatorSettings,
        world: World | None = None,
        *,
        now: float,
        on_event: Callable[[str], None] | None = None,
    ) -> None:
        self.settings = settings
        self.world = world if world is not None else World(settings)
        self.stats = EmulatorStats()
        self._on_event = on_event
        self._rng = np.random.default_rng(settings.seed + 7919)  # junk bytes
        self._splitter = FrameSplitter()
        self._out: list[bytes] = []
        self.state = State.MEASUREMENT
        self.baud = settings.baud
        self._pending_baud: int | None = None
        self.legacy_mode = settings.legacy
        self._plan = plan_output(list(DEFAULT_OUTPUT), settings.mag_max_hz)
        self._legacy_output_mode = _LEGACY_OUTPUT_MODE
        self._legacy_settings = _LEGACY_OUTPUT_SETTINGS
        self._legacy_period = LEGACY_DEFAULT_PERIOD
        self._legacy_skip = 0
        self._counter = 0
        self._boot = now
        self._stream_t0 = now
        self._stream_sent = 0
        self._stream_tick0 = settings.clock_start_ticks
        self.first_measurement: float | None = None
        """When the first GoToMeasurement (or the first measurement after a Reset) happened."""
        self._state_until = 0.0
        self._goto_config_deaf = settings.faults.ignore_goto_config
        self.restart_stream(now)

    # --- inputs

    def receive(self, data: bytes, now: float) -> list[bytes]:
        """Bytes from the host: the frames they complete are handled in order; returns the replies."""
        self.stats.bytes_received += len(data)
        if self.settings.faults.silent:
            return []
        out: list[bytes] = []
        for frame in self._splitter.feed(data):
            out += self.handle(frame, now)
        return out

    def handle(self, frame: Frame, now: float) -> list[bytes]:
        """One frame from the host -> the frames the MT answers with (often one, sometimes none)."""
        if self.settings.faults.silent:
            return []
        self.stats.requests += 1
        self._out = []
        self._handle(frame, now)
        return self._take()

    def poll(self, now: float) -> list[bytes]:
        """What the MT sends by itself by ``now``: ``advance`` (timers) then ``stream`` (data)."""
        return self.advance(now) + self.stream(now)

    def advance(self, now: float) -> list[bytes]:
        """The Reset / WakeUp timers: WakeUp after the reset delay; Configuration and measurement when
        the WakeUp window closes without a WakeUpAck."""
        self._out = []
        if self.state == State.RESETTING and now >= self._state_until:
            if self._pending_baud is not None:
                self.baud = self._pending_baud
                self._pending_baud = None
                self._event(f"baud rate now {self.baud}")
            self._splitter = FrameSplitter()  # the UART restarts: a partial frame is lost
            self.state = State.WAKEUP
            self._state_until = now + WAKEUP_WINDOW_S
            self._reply(_M.WAKEUP.build())
        elif self.state == State.WAKEUP and now >= self._state_until:
            self._reply(configuration_reply(self.configuration()))
            self._enter_measurement(now)
        return self._take()

    # --- world control and clocks

    @property
    def rate_hz(self) -> float:
        """Data messages per second in the current output configuration."""
        if self.legacy_mode:
            return LEGACY_PERIOD_CLOCK_HZ / self._legacy_period / (self._legacy_skip + 1)
        return self._plan.rate_hz

    @property
    def output_plan(self) -> OutputPlan:
        """The effective MTData2 output (the echo of the last SetOutputConfiguration)."""
        return self._plan

    def move_to_x(self, x_m: float) -> None:
        """Carry the survey bar to ``x_m`` metres from the edge of cell 1."""
        self.world.move_to_x(float(x_m), self.rate_hz)
        self.stats.moves += 1

    def restart_stream(self, now: float) -> None:
        """Start the data schedule afresh at ``now`` (the first message is due at once)."""
        self._stream_tick0 = self.settings.clock_start_ticks + int(round((now - self._boot) * TICKS_PER_S))
        self._stream_t0 = now
        self._stream_sent = 0

    def poll_interval(self, now: float) -> float:
        """How long the caller may wait before the next ``poll`` (at most 5 ms, at least 0.5 ms)."""
        t = min(1.0 / self.rate_hz, 0.005)
        if self.state in (State.RESETTING, State.WAKEUP):
            t = min(t, max(0.0, self._state_until - now))
        return max(t, 0.0005)

    def vanish_due(self, now: float) -> bool:
        """Whether the vanish fault says the device is gone by ``now``."""
        f = self.settings.faults
        return (
            f.vanish_after_s >= 0
            and self.first_measurement is not None
            and now - self.first_measurement >= f.vanish_after_s
        )

    def configuration(self) -> Configuration:
        """The Configuration (0x0D) the MT reports now."""
        if self.legacy_mode:
            length = self.legacy_layout().size
            mode, settings = self._legacy_output_mode, self._legacy_settings
            period, skip = self._legacy_period, self._legacy_skip
        else:
            length, mode, settings = 0, 0, 0
            period, skip = int(round(LEGACY_PERIOD_CLOCK_HZ / self._plan.rate_hz)), 0
        return Configuration(
            master_device_id=self.settings.device_id,
            sampling_period=period,
            output_skip_factor=skip,
            date=_CONFIGURATION_DATE,
            time=_CONFIGURATION_TIME,
            number_of_devices=1,
            device_id=self.settings.device_id,
            mtdata2_length=length,
            output_mode=mode,
            output_settings=settings,
        )

    def legacy_layout(self) -> LegacyLayout:
        """The legacy MTData layout of the current output mode and settings."""
        return LegacyLayout(output_mode=self._legacy_output_mode, output_settings=self._legacy_settings)

    # --- the protocol

    def _event(self, text: str) -> None:
        log.info("emulator: %s", text)
        if self._on_event is not None:
            self._on_event(text)

    def _reply(self, frame: bytes) -> None:
        self._out.append(frame)
        self.stats.frames_sent += 1

    def _take(self) -> list[bytes]:
        out, self._out = self._out, []
        return out

    def _error(self, code: ErrorCode, bid: int) -> None:
        self._reply(error_reply(code, bid=bid))

    def _handle(self, frame: Frame, now: float) -> None:
        mid, payload, bid = frame.mid, frame.payload, frame.bid
        if bid not in BIDS_ACCEPTED or self.state == State.RESETTING:
            return
        if mid == MID.WAKEUP_ACK:
            if self.state == State.WAKEUP:
                self.state = State.CONFIG
                self._event("WakeUpAck received: Config state")
            return
        if self.state == State.WAKEUP:
            return  # the MT only listens for WakeUpAck in its wake-up window
        request = message_type(Sender.HOST, mid, payload)
        handler = None if request is None else _HANDLERS.get(request)
        if request is None or handler is None:
            self._error(ErrorCode.INVALID_MESSAGE, bid)  # e.g. SetFilterProfile, ReqData
            return
        handler(self, request, payload, bid, now)

    def _needs_config(self, bid: int) -> bool:
        if self.state != State.CONFIG:
            self._error(ErrorCode.INVALID_MESSAGE, bid)
            return False
        return True

    def _on_goto_config(self, request: MessageType, payload: bytes, bid: int, now: float) -> None:
        if self.state == State.MEASUREMENT and self._goto_config_deaf:
            return
        self.state = State.CONFIG
        self._reply(_M.GOTO_CONFIG_ACK.build(bid=bid))

    def _on_reset(self, request: MessageType, payload: bytes, bid: int, now: float) -> None:
        self._reply(_M.RESET_ACK.build(bid=bid))
        self.stats.resets += 1
        self.state = State.RESETTING
        self._state_until = now + self.settings.reset_delay_s
        self._goto_config_deaf = False

    def _on_identity(self, request: MessageType, payload: bytes, bid: int, now: float) -> None:
        s = self.settings
        if request is _M.REQ_DID:
            self._reply(device_id_reply(s.device_id, bid=bid))
        elif request is _M.REQ_PRODUCT_CODE:
            self._reply(product_code_reply(s.product_code, bid=bid))
        elif request is _M.REQ_FW_REV:
            major, minor, rev = s.firmware
            if self.legacy_mode and s.legacy:  # an old MTi: the 3-byte form
                self._reply(firmware_rev_reply(FirmwareRevision(major, minor, rev), bid=bid))
            else:
                fw = FirmwareRevision(major, minor, rev, _FIRMWARE_BUILD, _FIRMWARE_SCM)
                self._reply(firmware_rev_reply(fw, bid=bid))
        elif request is _M.REQ_HARDWARE_VERSION:
            self._reply(hardware_version_reply(HardwareVersion(*s.hardware), bid=bid))
        else:
            self._reply(configuration_reply(self.configuration(), bid=bid))

    def _on_baudrate(self, request: MessageType, payload: bytes, bid: int, now: float) -> None:
        if request is _M.REQ_BAUDRATE:
            self._reply(_M.REQ_BAUDRATE_ACK.build(self.baud, bid=bid))
            return
        try:
            rate = request.parse(payload)
        except FrameError:
            self._error(ErrorCode.INVALID_PARAMETER, bid)
            return
        except XbusError:  # a code no baud rate has
            self._error(ErrorCode.BAUD_RATE_INVALID, bid)
            return
        self._pending_baud = rate  # applied after the next Reset (LLCP §4.1)
        self._reply(_M.SET_BAUDRATE_ACK.build(bid=bid))

    def _on_goto_measurement(self, request: MessageType, payload: bytes, bid: int, now: float) -> None:
        if not self._needs_config(bid):
            return
        self._reply(_M.GOTO_MEASUREMENT_ACK.build(bid=bid))
        self._enter_measurement(now)

    def _on_output_configuration(self, request: MessageType, payload: bytes, bid: int, now: float) -> None:
        if self.settings.legacy:
            self._error(ErrorCode.INVALID_MESSAGE, bid)  # a legacy MTi does not know it (ethz-asl issue #66)
            return
        if request is _M.REQ_OUTPUT_CONFIGURATION:
            self._reply(output_configuration_reply(self._plan.entries, bid=bid))
            return
        if not self._needs_config(bid):
            return
        try:
            requested = request.parse(payload)
        except XbusError:
            requested = None
        if requested is None or len(requested) > MAX_OUTPUT_CONFIGURATION_ENTRIES:
            self._error(ErrorCode.INVALID_PARAMETER, bid)
            return
        if tuple(requested) == LEGACY_MODE_OUTPUT_CONFIGURATION:  # mark-IV firmware: legacy MTData
            self.legacy_mode = True
            self._reply(output_configuration_reply(requested, bid=bid))
            return
        if any((did & DATA_ID_FULL_TYPE_MASK) not in DATA_IDS for did, _ in requested):
            self._error(ErrorCode.INVALID_PARAMETER, bid)
            return
        self.legacy_mode = False
        self._plan = plan_output([(int(d), int(f)) for d, f in requested], self.settings.mag_max_hz)
        self.world.discard()
        self._reply(output_configuration_reply(self._plan.entries, bid=bid))

    def _legacy_value(self, request: MessageType) -> int:
        return {
            _M.REQ_OUTPUT_MODE: self._legacy_output_mode,
            _M.REQ_OUTPUT_SETTINGS: self._legacy_settings,
            _M.REQ_PERIOD: self._legacy_period,
            _M.REQ_OUTPUT_SKIP_FACTOR: self._legacy_skip,
        }[request]

    def _on_legacy_setting(self, request: MessageType, payload: bytes, bid: int, now: float) -> None:
        if request in _LEGACY_REQ_ACKS:  # a Req: report the current value
            self._reply(_LEGACY_REQ_ACKS[request].build(self._legacy_value(request), bid=bid))
            return
        if not self._needs_config(bid):
            return
        try:
            value = request.parse(payload)
        except XbusError:
            self._error(ErrorCode.INVALID_PARAMETER, bid)
            return
        if request is _M.SET_PERIOD:
            if value < LEGACY_MIN_PERIOD:
                self._error(ErrorCode.INVALID_PERIOD, bid)
                return
            self._legacy_period = value
        elif request is _M.SET_OUTPUT_MODE:
            self._legacy_output_mode = value
        elif request is _M.SET_OUTPUT_SETTINGS:
            self._legacy_settings = value
        else:
            self._legacy_skip = 0 if value == LEGACY_SKIP_POLL else value
        self.legacy_mode = True
        self.world.discard()
        self._reply(_LEGACY_SET_ACKS[request].build(bid=bid))

    # --- measurement

    def _enter_measurement(self, now: float) -> None:
        self.state = State.MEASUREMENT
        if self.first_measurement is None:
            self.first_measurement = now
            if self.settings.walk:
                self.world.start_walk()
        self.restart_stream(now)

    def _stalled(self, now: float) -> bool:
        f = self.settings.faults
        if f.stall_at_s < 0 or self.first_measurement is None:
            return False
        t = now - self.first_measurement
        return f.stall_at_s <= t < f.stall_at_s + f.stall_for_s

    def stream(self, now: float) -> list[bytes]:
        """The data messages due by ``now`` (a burst after a stall; at most ``_CATCH_UP_S`` of them)."""
        if self.state != State.MEASUREMENT or self._stalled(now):
            return []
        rate = self.rate_hz
        due = int((now - self._stream_t0) * rate) + 1
        n = min(due - self._stream_sent, int(rate * _CATCH_UP_S) + 1)
        if n <= 0:
            return []
        samples = self.world.samples(n, rate)
        if samples is None:
            self._stream_sent = due
            return []
        acc, gyr, mag = samples
        n = acc.shape[0]
        k0 = self._stream_sent
        self._stream_sent = k0 + n
        out: list[bytes] = []
        f = self.settings.faults
        for j in range(n):
            k = k0 + j
            ticks = (self._stream_tick0 + int(round(k * TICKS_PER_S / rate))) % SAMPLE_TIME_FINE_WRAP
            counter = self._counter
            self._counter = (self._counter + 1) % PACKET_COUNTER_WRAP
            self.stats.data_messages += 1
            index = self.stats.data_messages
            if f.drop_every and index % f.drop_every == 0:
                self.stats.dropped += 1
                continue
            if self.legacy_mode:
                frame = self._legacy_frame(counter, acc[j], gyr[j], mag[j])
            else:
                frame = self._mtdata2_frame(counter, ticks, k, acc[j], gyr[j], mag[j])
            if f.bad_checksum_every and index % f.bad_checksum_every == 0:
                frame = frame[:-1] + bytes([frame[-1] ^ 0x5A])  # any change of the checksum byte
                self.stats.bad_checksums += 1
            out.append(frame)
            self.stats.frames_sent += 1
            if f.junk_every and index % f.junk_every == 0:
                junk = bytearray(self._rng.integers(0, 256, int(self._rng.integers(1, 17)), dtype=np.uint8))
                junk[0] = PREAMBLE  # a false preamble
                out.append(bytes(junk))
                self.stats.junk_bytes += len(junk)
        return [] if self.settings.faults.silent else out

    def _mtdata2_frame(
        self, counter: int, ticks: int, k: int, acc: np.ndarray, gyr: np.ndarray, mag: np.ndarray
    ) -> bytes:
        values: dict[str, object] = {
            "PacketCounter": counter,
            "SampleTimeFine": ticks,
            "SampleTimeCoarse": ticks // TICKS_PER_S,
            "StatusWord": _STATUS,
            "StatusByte": _STATUS & 0xFF,
            "Temperature": _TEMPERATURE_C,
            "Acceleration": acc,
            "RateOfTurn": gyr,
            "MagneticField": mag,
        }
        packets: list[tuple[int, object]] = []
        for did, every in self._plan.every:
            if k % every:
                continue
            value = values[DATA_IDS[did & DATA_ID_FULL_TYPE_MASK].name]
            packets.append((did, tuple(float(v) for v in value) if isinstance(value, np.ndarray) else value))
        return mtdata2_frame(packets)

    def _legacy_frame(self, counter: int, acc: np.ndarray, gyr: np.ndarray, mag: np.ndarray) -> bytes:
        values: dict[str, object] = {
            "Temperature": _TEMPERATURE_C,
            "Acceleration": tuple(float(v) for v in acc),
            "RateOfTurn": tuple(float(v) for v in gyr),
            "MagneticField": tuple(float(v) for v in mag),
            "Quaternion": (1.0, 0.0, 0.0, 0.0),
            "EulerAngles": (0.0, 0.0, 0.0),
            "RotationMatrix": (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
            "Status": 0,
            "SampleCounter": counter,
        }
        return mtdata_frame(values, self.legacy_layout())


_Handler = Callable[[MtiDevice, MessageType, bytes, int, float], None]

_HANDLERS: dict[MessageType, _Handler] = {
    _M.GOTO_CONFIG: MtiDevice._on_goto_config,
    _M.RESET: MtiDevice._on_reset,
    _M.REQ_DID: MtiDevice._on_identity,
    _M.REQ_PRODUCT_CODE: MtiDevice._on_identity,
    _M.REQ_FW_REV: MtiDevice._on_identity,
    _M.REQ_HARDWARE_VERSION: MtiDevice._on_identity,
    _M.REQ_CONFIGURATION: MtiDevice._on_identity,
    _M.REQ_BAUDRATE: MtiDevice._on_baudrate,
    _M.SET_BAUDRATE: MtiDevice._on_baudrate,
    _M.GOTO_MEASUREMENT: MtiDevice._on_goto_measurement,
    _M.REQ_OUTPUT_CONFIGURATION: MtiDevice._on_output_configuration,
    _M.SET_OUTPUT_CONFIGURATION: MtiDevice._on_output_configuration,
    _M.REQ_PERIOD: MtiDevice._on_legacy_setting,
    _M.SET_PERIOD: MtiDevice._on_legacy_setting,
    _M.REQ_OUTPUT_MODE: MtiDevice._on_legacy_setting,
    _M.SET_OUTPUT_MODE: MtiDevice._on_legacy_setting,
    _M.REQ_OUTPUT_SETTINGS: MtiDevice._on_legacy_setting,
    _M.SET_OUTPUT_SETTINGS: MtiDevice._on_legacy_setting,
    _M.REQ_OUTPUT_SKIP_FACTOR: MtiDevice._on_legacy_setting,
    _M.SET_OUTPUT_SKIP_FACTOR: MtiDevice._on_legacy_setting,
}
"""Host request -> handler; every other message (ReqData, SetStringOutputType, an unknown MID) gets
Error 0x04, as a real MTi answers what it does not implement."""

_LEGACY_REQ_ACKS = {
    _M.REQ_PERIOD: _M.REQ_PERIOD_ACK,
    _M.REQ_OUTPUT_MODE: _M.REQ_OUTPUT_MODE_ACK,
    _M.REQ_OUTPUT_SETTINGS: _M.REQ_OUTPUT_SETTINGS_ACK,
    _M.REQ_OUTPUT_SKIP_FACTOR: _M.REQ_OUTPUT_SKIP_FACTOR_ACK,
}
_LEGACY_SET_ACKS = {
    _M.SET_PERIOD: _M.SET_PERIOD_ACK,
    _M.SET_OUTPUT_MODE: _M.SET_OUTPUT_MODE_ACK,
    _M.SET_OUTPUT_SETTINGS: _M.SET_OUTPUT_SETTINGS_ACK,
    _M.SET_OUTPUT_SKIP_FACTOR: _M.SET_OUTPUT_SKIP_FACTOR_ACK,
}
