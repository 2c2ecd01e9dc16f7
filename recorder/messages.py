"""Xbus control messages as a table: one row per message, one generic build and one generic parse. No I/O.

Every message is a row of ``MessageType``: its Xsens name, MID, who sends it (``Sender.HOST`` or
``Sender.DEVICE``) and the type of its payload (``EMPTY``, an unsigned integer, a baud code, text, a list
of output-configuration entries, or a record dataclass that reads and writes itself). A new message is a
new row, not a new function::

    MessageType.SET_PERIOD.build(1152)                  # -> frame bytes (FA FF 04 02 04 80 77)
    parse(frame, Sender.HOST)                           # -> Message(MessageType.SET_PERIOD, 1152, bid=0xFF)
    MessageType.FIRMWARE_REV.parse(payload)             # -> FirmwareRevision(1, 8, 2, 42, 305441741)

A Req and its Set share a MID; so do a ReqX acknowledge (with the value) and a SetX acknowledge (empty):
``message_type(sender, mid, payload)`` tells them apart by whether the payload is empty.

The named helpers below (``goto_config()``, ``set_baudrate(rate)``, ``parse_firmware_rev(payload)``,
``error_reply(code)``, ...) are one-line uses of the table, kept for their callers. MTData2 and legacy
MTData are data messages with codecs of their own (``recorder.mtdata2``, ``recorder.legacy``).
Sources: LLCP MT0101P 2020.A §5.2-5.3 and Tables 4, 5, 7, 13; the Xsens SDK's ``xsxbusmessageid.h``.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum, unique
from typing import Any, Protocol

from .errors import FrameError, XbusError
from .frames import Frame, build_frame
from .protocol import (
    BAUD_CODES,
    BAUD_RATES,
    BID_MASTER,
    CONFIGURATION_SIZE,
    ERROR_CODES,
    MAX_OUTPUT_CONFIGURATION_ENTRIES,
    MID,
    PRODUCT_CODE_SIZE,
)

# ================================================================================= records (payloads)


@dataclass(frozen=True)
class FirmwareRevision:
    """FirmwareRev (0x13) reply: major.minor.revision, plus build and SCM reference on 2020.A firmware.

    11 bytes (LLCP Table 4: three U1, build U4, SCM reference U4) when ``build`` is set, else the 3-byte
    form of older firmware.
    """

    major: int
    minor: int
    revision: int
    build: int | None = None
    scm_reference: int | None = None

    def __str__(self) -> str:
        tail = f" build {self.build} rev {self.scm_reference}" if self.build is not None else ""
        return f"{self.major}.{self.minor}.{self.revision}{tail}"

    @classmethod
    def from_payload(cls, payload: bytes) -> FirmwareRevision:
        """Parse 11 bytes (2020.A) or 3 bytes (older firmware)."""
        if len(payload) == 3:
            return cls(*_unpack(payload, "BBB", "FirmwareRev"))
        return cls(*_unpack(payload, "BBBII", "FirmwareRev"))

    def to_payload(self) -> bytes:
        """The 11-byte payload if ``build`` is set, else the 3-byte one."""
        try:
            if self.build is None:
                return struct.pack(">BBB", self.major, self.minor, self.revision)
            return struct.pack(
                ">BBBII", self.major, self.minor, self.revision, self.build, self.scm_reference or 0
            )
        except struct.error as exc:
            raise XbusError(f"cannot encode {self!r}: {exc}") from exc


@dataclass(frozen=True)
class HardwareVersion:
    """HardwareVersion (0x1F) reply: major, minor (U1 each)."""

    major: int
    minor: int

    @classmethod
    def from_payload(cls, payload: bytes) -> HardwareVersion:
        return cls(*_unpack(payload, "BB", "HardwareVersion"))

    def to_payload(self) -> bytes:
        if not (0 <= self.major <= 255 and 0 <= self.minor <= 255):
            raise XbusError(f"hardware version parts must be 0..255, got {self!r}")
        return bytes((self.major, self.minor))


_CONFIG = struct.Struct(">IHHHHI8s8s32s32sHIHHI8s")


@dataclass(frozen=True)
class Configuration:
    """The 118-byte Configuration (0x0D) reply of the 1/10/100-series (LLCP Table 13).

    Attributes
    ----------
    master_device_id : int
        Device id of the master (U4).
    sampling_period : int
        In units of 1/115200 s (1152 = 100 Hz).
    output_skip_factor, syncin_mode, syncin_skip_factor : int
        U2 each.
    syncin_offset : int
        U4.
    date, time : bytes
        8 bytes each, as sent.
    reserved_host, reserved_client : bytes
        32 bytes each.
    number_of_devices : int
        U2 (1 for a stand-alone MT).
    device_id : int
        U4.
    mtdata2_length : int
        U2, length of the data message (legacy: MTData length).
    output_mode : int
        U2, legacy output mode (offset 104).
    output_settings : int
        U4, legacy output settings (offset 106).
    reserved : bytes
        Last 8 bytes.
    """

    master_device_id: int = 0
    sampling_period: int = 1152
    output_skip_factor: int = 0
    syncin_mode: int = 0
    syncin_skip_factor: int = 0
    syncin_offset: int = 0
    date: bytes = bytes(8)
    time: bytes = bytes(8)
    reserved_host: bytes = bytes(32)
    reserved_client: bytes = bytes(32)
    number_of_devices: int = 1
    device_id: int = 0
    mtdata2_length: int = 0
    output_mode: int = 0
    output_settings: int = 0
    reserved: bytes = bytes(8)

    @classmethod
    def from_payload(cls, payload: bytes) -> Configuration:
        """Parse a Configuration payload (118 bytes)."""
        if len(payload) != CONFIGURATION_SIZE:
            raise FrameError(f"Configuration payload has {len(payload)} bytes, expected {CONFIGURATION_SIZE}")
        return cls(*_CONFIG.unpack(payload))

    def to_payload(self) -> bytes:
        """The 118-byte payload."""
        try:
            return _CONFIG.pack(
                self.master_device_id,
                self.sampling_period,
                self.output_skip_factor,
                self.syncin_mode,
                self.syncin_skip_factor,
                self.syncin_offset,
                self.date,
                self.time,
                self.reserved_host,
                self.reserved_client,
                self.number_of_devices,
                self.device_id,
                self.mtdata2_length,
                self.output_mode,
                self.output_settings,
                self.reserved,
            )
        except struct.error as exc:
            raise XbusError(f"cannot encode {self!r}: {exc}") from exc

    @property
    def output_rate_hz(self) -> float:
        """Legacy output rate: 115200 / (period * (skip + 1)), Hz."""
        return 115200.0 / (max(self.sampling_period, 1) * (self.output_skip_factor + 1))


@dataclass(frozen=True)
class ErrorReport:
    """Error (0x42) payload: the ERRORCODE byte (``recorder.protocol.ErrorCode``) and any bytes after it
    (4 device-error bytes after code 0x28, LLCP Table 5)."""

    code: int
    extra: bytes = b""

    @property
    def meaning(self) -> str:
        """What the code means (``ERROR_CODES``), or ``"unknown error code N"``."""
        return ERROR_CODES.get(self.code, f"unknown error code {self.code}")

    @classmethod
    def from_payload(cls, payload: bytes) -> ErrorReport:
        if not payload:
            raise FrameError("Error message without an error code")
        return cls(payload[0], bytes(payload[1:]))

    def to_payload(self) -> bytes:
        if not isinstance(self.code, int) or not 0 <= self.code <= 255:
            raise XbusError(f"error code must be 0..255, got {self.code!r}")
        return bytes((self.code,)) + bytes(self.extra)


def _unpack(payload: bytes, fmt: str, what: str) -> tuple[Any, ...]:
    st = struct.Struct(">" + fmt)
    if len(payload) != st.size:
        raise FrameError(
            f"{what} payload has {len(payload)} bytes, expected {st.size}: {bytes(payload).hex()}"
        )
    return st.unpack(payload)


# ===================================================================================== payload types


class PayloadType(Protocol):
    """How one message's value becomes its payload and back; ``what`` names the message in errors."""

    def encode(self, value: Any, what: str) -> bytes: ...

    def decode(self, payload: bytes, what: str) -> Any: ...


@dataclass(frozen=True)
class Empty:
    """No payload; the value is ``None``."""

    def encode(self, value: Any, what: str) -> bytes:
        if value is not None:
            raise XbusError(f"{what} has no payload, got {value!r}")
        return b""

    def decode(self, payload: bytes, what: str) -> None:
        if payload:
            raise FrameError(f"{what} payload has {len(payload)} bytes, expected none")


@dataclass(frozen=True)
class Unsigned:
    """A big-endian unsigned integer (``label`` names it in errors) of one of ``sizes`` bytes.

    Encoding uses the first size that holds the value, or ``size=`` when given (``build(..., size=8)``).
    """

    label: str
    sizes: tuple[int, ...]

    def encode(self, value: Any, what: str, size: int | None = None) -> bytes:
        if size is not None and size not in self.sizes:
            sizes = " or ".join(map(str, self.sizes))
            raise XbusError(f"{what}: {self.label} takes {sizes} bytes, got {size!r}")
        largest = size or self.sizes[-1]
        if not isinstance(value, int) or not 0 <= value < 1 << (8 * largest):
            top = (1 << (8 * largest)) - 1
            shown = str(top) if largest <= 2 else f"0x{top:X}"
            raise XbusError(f"{self.label} must be 0..{shown}, got {value!r}")
        width = size or next(n for n in self.sizes if value < 1 << (8 * n))
        return value.to_bytes(width, "big")

    def decode(self, payload: bytes, what: str) -> int:
        if len(payload) not in self.sizes:
            expected = " or ".join(map(str, self.sizes))
            raise FrameError(
                f"{what} payload has {len(payload)} bytes, expected {expected}: {bytes(payload).hex()}"
            )
        return int.from_bytes(payload, "big")


@dataclass(frozen=True)
class BaudCode:
    """A baud rate in bit/s, sent as its 1-byte code (LLCP Table 7; ``recorder.protocol.BAUD_CODES``)."""

    def encode(self, value: Any, what: str) -> bytes:
        if value not in BAUD_CODES:
            raise XbusError(f"baud rate {value!r} has no Xsens code; supported: {sorted(BAUD_CODES)}")
        return bytes((BAUD_CODES[value],))

    def decode(self, payload: bytes, what: str) -> int:
        (code,) = _unpack(payload, "B", "baud rate")
        if code not in BAUD_RATES:
            raise XbusError(f"unknown baud code 0x{code:02X}; known: {sorted(BAUD_RATES)}")
        return BAUD_RATES[code]


@dataclass(frozen=True)
class Text:
    """ASCII text of at most ``size`` bytes, sent space padded to ``size``; NUL or space padding is
    stripped when read."""

    label: str
    size: int

    def encode(self, value: Any, what: str) -> bytes:
        try:
            raw = str(value).encode("ascii")
        except UnicodeEncodeError as exc:
            raise XbusError(f"{self.label} {value!r} is not ASCII") from exc
        if len(raw) > self.size:
            raise XbusError(f"{self.label} {value!r} longer than {self.size} characters")
        return raw.ljust(self.size, b" ")

    def decode(self, payload: bytes, what: str) -> str:
        if len(payload) > self.size:
            raise FrameError(f"{what} payload has {len(payload)} bytes, at most {self.size} expected")
        return bytes(payload).decode("ascii", errors="replace").rstrip(" \x00")


@dataclass(frozen=True)
class OutputEntries:
    """A SetOutputConfiguration list: ``DataID (U2) OutputFrequency (U2)`` per entry (LLCP §5.3.5).

    At most 32 entries are written and ``min_entries`` required (an empty Set would be the Req); reading
    accepts any whole number of entries.
    """

    min_entries: int = 0

    def encode(self, value: Any, what: str) -> bytes:
        entries = list(value)
        if len(entries) > MAX_OUTPUT_CONFIGURATION_ENTRIES:
            raise XbusError(
                f"at most {MAX_OUTPUT_CONFIGURATION_ENTRIES} output configuration entries, got {len(entries)}"
            )
        if len(entries) < self.min_entries:
            raise XbusError(f"{what} needs at least one entry (an empty list is the request)")
        out = bytearray()
        for data_id, freq in entries:
            if not 0 <= data_id <= 0xFFFF or not 0 <= freq <= 0xFFFF:
                raise XbusError(f"output configuration entry ({data_id!r}, {freq!r}) must be two U2 values")
            out += struct.pack(">HH", data_id, freq)
        return bytes(out)

    def decode(self, payload: bytes, what: str) -> list[tuple[int, int]]:
        if len(payload) % 4:
            raise FrameError(f"output configuration payload of {len(payload)} bytes is not a multiple of 4")
        return [struct.unpack_from(">HH", payload, k) for k in range(0, len(payload), 4)]  # type: ignore[misc]


@dataclass(frozen=True)
class Record:
    """A dataclass that reads and writes itself (``cls.from_payload(payload)``, ``value.to_payload()``)."""

    cls: type[Any]

    def encode(self, value: Any, what: str) -> bytes:
        if not isinstance(value, self.cls):
            raise XbusError(f"{what} takes a {self.cls.__name__}, got {value!r}")
        return bytes(value.to_payload())

    def decode(self, payload: bytes, what: str) -> Any:
        return self.cls.from_payload(payload)


EMPTY = Empty()
_BAUD = BaudCode()
_ENTRIES = OutputEntries()
_DEVICE_ID = Unsigned("device id", (4, 8))
_PERIOD = Unsigned("period", (2,))
_MODE = Unsigned("output mode", (2,))
_SETTINGS = Unsigned("output settings", (4,))
_SKIP = Unsigned("skip factor", (2,))
_STRING = Unsigned("string output type", (2,))


# ========================================================================================= the table


class Sender(Enum):
    """Who sends a message."""

    HOST = "host"
    """The host (driver) sends it to the MT."""
    DEVICE = "device"
    """The MT sends it."""


_H, _D = Sender.HOST, Sender.DEVICE


@unique
class MessageType(Enum):
    """Every Xbus control message magloc speaks: ``(Xsens name, MID, sender, payload type)`` per row."""

    # fmt: off
    # --- host -> MT (LLCP §5.3)
    WAKEUP_ACK =                 ("WakeUpAck",                MID.WAKEUP_ACK,                 _H, EMPTY)
    GOTO_CONFIG =                ("GoToConfig",               MID.GOTO_CONFIG,                _H, EMPTY)
    GOTO_MEASUREMENT =           ("GoToMeasurement",          MID.GOTO_MEASUREMENT,           _H, EMPTY)
    RESET =                      ("Reset",                    MID.RESET,                      _H, EMPTY)
    RESTORE_FACTORY_DEF =        ("RestoreFactoryDef",        MID.RESTORE_FACTORY_DEF,        _H, EMPTY)
    REQ_DID =                    ("ReqDID",                   MID.REQ_DID,                    _H, EMPTY)
    REQ_PRODUCT_CODE =           ("ReqProductCode",           MID.REQ_PRODUCT_CODE,           _H, EMPTY)
    REQ_FW_REV =                 ("ReqFWRev",                 MID.REQ_FW_REV,                 _H, EMPTY)
    REQ_HARDWARE_VERSION =       ("ReqHardwareVersion",       MID.REQ_HARDWARE_VERSION,       _H, EMPTY)
    REQ_CONFIGURATION =          ("ReqConfiguration",         MID.REQ_CONFIGURATION,          _H, EMPTY)
    REQ_BAUDRATE =               ("ReqBaudrate",              MID.REQ_BAUDRATE,               _H, EMPTY)
    SET_BAUDRATE =               ("SetBaudrate",              MID.REQ_BAUDRATE,               _H, _BAUD)
    REQ_OUTPUT_CONFIGURATION =   ("ReqOutputConfiguration",   MID.SET_OUTPUT_CONFIGURATION,   _H, EMPTY)
    SET_OUTPUT_CONFIGURATION =   ("SetOutputConfiguration",   MID.SET_OUTPUT_CONFIGURATION,   _H,
                                  OutputEntries(min_entries=1))
    REQ_DATA =                   ("ReqData",                  MID.REQ_DATA,                   _H, EMPTY)
    SET_STRING_OUTPUT_TYPE =     ("SetStringOutputType",      MID.SET_STRING_OUTPUT_TYPE,     _H, _STRING)
    # legacy settings (MT0100P): LEN 0 is the Req, and the ack of a Req carries the value
    REQ_PERIOD =                 ("ReqPeriod",                MID.SET_PERIOD,                 _H, EMPTY)
    SET_PERIOD =                 ("SetPeriod",                MID.SET_PERIOD,                 _H, _PERIOD)
    REQ_OUTPUT_MODE =            ("ReqOutputMode",            MID.SET_OUTPUT_MODE,            _H, EMPTY)
    SET_OUTPUT_MODE =            ("SetOutputMode",            MID.SET_OUTPUT_MODE,            _H, _MODE)
    REQ_OUTPUT_SETTINGS =        ("ReqOutputSettings",        MID.SET_OUTPUT_SETTINGS,        _H, EMPTY)
    SET_OUTPUT_SETTINGS =        ("SetOutputSettings",        MID.SET_OUTPUT_SETTINGS,        _H, _SETTINGS)
    REQ_OUTPUT_SKIP_FACTOR =     ("ReqOutputSkipFactor",      MID.SET_OUTPUT_SKIP_FACTOR,     _H, EMPTY)
    SET_OUTPUT_SKIP_FACTOR =     ("SetOutputSkipFactor",      MID.SET_OUTPUT_SKIP_FACTOR,     _H, _SKIP)
    # --- MT -> host
    WAKEUP =                     ("WakeUp",                   MID.WAKEUP,                     _D, EMPTY)
    GOTO_CONFIG_ACK =            ("GoToConfigAck",            MID.GOTO_CONFIG_ACK,            _D, EMPTY)
    GOTO_MEASUREMENT_ACK =       ("GoToMeasurementAck",       MID.GOTO_MEASUREMENT_ACK,       _D, EMPTY)
    RESET_ACK =                  ("ResetAck",                 MID.RESET_ACK,                  _D, EMPTY)
    RESTORE_FACTORY_DEF_ACK =    ("RestoreFactoryDefAck",     MID.RESTORE_FACTORY_DEF_ACK,    _D, EMPTY)
    DEVICE_ID =                  ("DeviceID",                 MID.DEVICE_ID,                  _D, _DEVICE_ID)
    PRODUCT_CODE =               ("ProductCode",              MID.PRODUCT_CODE,               _D,
                                  Text("product code", PRODUCT_CODE_SIZE))
    FIRMWARE_REV =               ("FirmwareRev",              MID.FIRMWARE_REV,               _D,
                                  Record(FirmwareRevision))
    HARDWARE_VERSION =           ("HardwareVersion",          MID.HARDWARE_VERSION,           _D,
                                  Record(HardwareVersion))
    CONFIGURATION =              ("Configuration",            MID.CONFIGURATION,              _D,
                                  Record(Configuration))
    REQ_BAUDRATE_ACK =           ("ReqBaudrateAck",           MID.REQ_BAUDRATE_ACK,           _D, _BAUD)
    SET_BAUDRATE_ACK =           ("SetBaudrateAck",           MID.REQ_BAUDRATE_ACK,           _D, EMPTY)
    OUTPUT_CONFIGURATION =       ("OutputConfiguration",      MID.OUTPUT_CONFIGURATION,       _D, _ENTRIES)
    SET_STRING_OUTPUT_TYPE_ACK = ("SetStringOutputTypeAck",   MID.SET_STRING_OUTPUT_TYPE_ACK, _D, EMPTY)
    REQ_PERIOD_ACK =             ("ReqPeriodAck",             MID.SET_PERIOD_ACK,             _D, _PERIOD)
    SET_PERIOD_ACK =             ("SetPeriodAck",             MID.SET_PERIOD_ACK,             _D, EMPTY)
    REQ_OUTPUT_MODE_ACK =        ("ReqOutputModeAck",         MID.SET_OUTPUT_MODE_ACK,        _D, _MODE)
    SET_OUTPUT_MODE_ACK =        ("SetOutputModeAck",         MID.SET_OUTPUT_MODE_ACK,        _D, EMPTY)
    REQ_OUTPUT_SETTINGS_ACK =    ("ReqOutputSettingsAck",     MID.SET_OUTPUT_SETTINGS_ACK,    _D, _SETTINGS)
    SET_OUTPUT_SETTINGS_ACK =    ("SetOutputSettingsAck",     MID.SET_OUTPUT_SETTINGS_ACK,    _D, EMPTY)
    REQ_OUTPUT_SKIP_FACTOR_ACK = ("ReqOutputSkipFactorAck",   MID.SET_OUTPUT_SKIP_FACTOR_ACK, _D, _SKIP)
    SET_OUTPUT_SKIP_FACTOR_ACK = ("SetOutputSkipFactorAck",   MID.SET_OUTPUT_SKIP_FACTOR_ACK, _D, EMPTY)
    ERROR =                      ("Error",                    MID.ERROR,                      _D,
                                  Record(ErrorReport))
    # fmt: on

    xsens_name: str
    mid: MID
    sender: Sender
    payload: PayloadType

    def __init__(self, xsens_name: str, mid: MID, sender: Sender, payload: PayloadType) -> None:
        self.xsens_name = xsens_name
        self.mid = mid
        self.sender = sender
        self.payload = payload

    def __repr__(self) -> str:
        return f"MessageType.{self.name}"

    def encode(self, value: Any = None, **options: Any) -> bytes:
        """The payload carrying ``value`` (``options``: ``size=8`` for an 8-byte DeviceID)."""
        return self.payload.encode(value, self.xsens_name, **options)  # type: ignore[call-arg]

    def parse(self, payload: bytes) -> Any:
        """The value carried by ``payload``.

        Raises
        ------
        FrameError
            The payload has the wrong size for this message.
        XbusError
            A value the protocol does not define (e.g. an unknown baud code).
        """
        return self.payload.decode(bytes(payload), self.xsens_name)

    def build(self, value: Any = None, *, bid: int = BID_MASTER, **options: Any) -> bytes:
        """The complete frame of this message carrying ``value``, addressed with ``bid``."""
        return build_frame(self.mid, self.encode(value, **options), bid)


@dataclass(frozen=True)
class Message:
    """One parsed (or to-be-sent) control message: its row, its value and the BID it carries."""

    type: MessageType
    value: Any = None
    bid: int = BID_MASTER

    def to_bytes(self) -> bytes:
        """The frame on the wire."""
        return self.type.build(self.value, bid=self.bid)


_BY_MID: dict[tuple[Sender, int], tuple[MessageType, ...]] = {}
for _row in MessageType:
    _BY_MID[(_row.sender, _row.mid)] = (*_BY_MID.get((_row.sender, _row.mid), ()), _row)
del _row


def message_type(sender: Sender, mid: int, payload: bytes = b"") -> MessageType | None:
    """The row of a message ``sender`` sends with ``mid``; a Req / Set (or ReqAck / SetAck) pair sharing
    the MID is told apart by whether ``payload`` is empty. None if the table has no such message."""
    rows = _BY_MID.get((sender, mid))
    if not rows:
        return None
    if len(rows) == 1:
        return rows[0]
    empty = not payload
    return next((row for row in rows if isinstance(row.payload, Empty) == empty), None)


def parse(frame: Frame, sender: Sender) -> Message:
    """The message in ``frame``, sent by ``sender``, with its value parsed.

    Raises
    ------
    XbusError
        No such message in the table, or a payload that does not fit it (``FrameError``).
    """
    row = message_type(sender, frame.mid, frame.payload)
    if row is None:
        raise XbusError(f"no {sender.value} message with MID 0x{frame.mid:02X} in the Xbus table")
    return Message(row, row.parse(frame.payload), frame.bid)


# ===================================================================== named helpers (one row each)

_M = MessageType


# --- host -> device


def wakeup_ack() -> bytes:
    """WakeUpAck (0x3F): keeps the MT in Config after its WakeUp."""
    return _M.WAKEUP_ACK.build()


def goto_config() -> bytes:
    """GoToConfig (0x30); valid in both states, acked by 0x31."""
    return _M.GOTO_CONFIG.build()


def goto_measurement() -> bytes:
    """GoToMeasurement (0x10), acked by 0x11."""
    return _M.GOTO_MEASUREMENT.build()


def reset() -> bytes:
    """Reset (0x40), acked by 0x41; the MT then sends WakeUp again."""
    return _M.RESET.build()


def restore_factory_defaults() -> bytes:
    """RestoreFactoryDef (0x0E), acked by 0x0F."""
    return _M.RESTORE_FACTORY_DEF.build()


def req_device_id() -> bytes:
    """ReqDID (0x00); reply DeviceID (0x01), parse with ``parse_device_id``."""
    return _M.REQ_DID.build()


def req_product_code() -> bytes:
    """ReqProductCode (0x1C); reply 0x1D, parse with ``parse_product_code``."""
    return _M.REQ_PRODUCT_CODE.build()


def req_firmware_rev() -> bytes:
    """ReqFWRev (0x12); reply 0x13, parse with ``parse_firmware_rev``."""
    return _M.REQ_FW_REV.build()


def req_hardware_version() -> bytes:
    """ReqHardwareVersion (0x1E); reply 0x1F, parse with ``parse_hardware_version``."""
    return _M.REQ_HARDWARE_VERSION.build()


def req_configuration() -> bytes:
    """ReqConfiguration (0x0C); reply 0x0D, parse with ``Configuration.from_payload``."""
    return _M.REQ_CONFIGURATION.build()


def req_baudrate() -> bytes:
    """ReqBaudrate (0x18, LEN 0); reply 0x19 with the code, parse with ``parse_baudrate``."""
    return _M.REQ_BAUDRATE.build()


def set_baudrate(rate: int) -> bytes:
    """SetBaudrate (0x18, LEN 1) to ``rate`` bit/s; applied after the next Reset.

    Raises
    ------
    XbusError
        If ``rate`` has no baud code (see ``recorder.protocol.BAUD_CODES``).
    """
    return _M.SET_BAUDRATE.build(rate)


def req_output_configuration() -> bytes:
    """ReqOutputConfiguration (0xC0, LEN 0); reply 0xC1, parse with ``parse_output_configuration``."""
    return _M.REQ_OUTPUT_CONFIGURATION.build()


def encode_output_configuration(entries: Sequence[tuple[int, int]]) -> bytes:
    """Payload of SetOutputConfiguration / its ack: ``DataID (U2) Frequency (U2)`` per entry."""
    return _M.OUTPUT_CONFIGURATION.encode(entries)


def set_output_configuration(entries: Sequence[tuple[int, int]]) -> bytes:
    """SetOutputConfiguration (0xC0) with ``[(data_id, frequency_hz), ...]`` (0xFFFF: max / every message)."""
    return _M.SET_OUTPUT_CONFIGURATION.build(entries)


def req_data() -> bytes:
    """ReqData (0x34): poll one data message."""
    return _M.REQ_DATA.build()


def set_period(period: int) -> bytes:
    """Legacy SetPeriod (0x04), in 1/115200 s (1152 = 100 Hz)."""
    return _M.SET_PERIOD.build(period)


def set_output_mode(mode: int) -> bytes:
    """Legacy SetOutputMode (0xD0), U2 bit mask."""
    return _M.SET_OUTPUT_MODE.build(mode)


def set_output_settings(settings: int) -> bytes:
    """Legacy SetOutputSettings (0xD2), U4."""
    return _M.SET_OUTPUT_SETTINGS.build(settings)


def set_output_skip_factor(skip: int) -> bytes:
    """Legacy SetOutputSkipFactor (0xD4), U2 (0xFFFF: only on ReqData)."""
    return _M.SET_OUTPUT_SKIP_FACTOR.build(skip)


def set_string_output_type(output_type: int = 0) -> bytes:
    """SetStringOutputType (0x8E), U2; 0 switches NMEA strings off (back to MTData2)."""
    return _M.SET_STRING_OUTPUT_TYPE.build(output_type)


# --- reply parsers


def parse_device_id(payload: bytes) -> int:
    """DeviceID (0x01) payload (4 or 8 bytes, big-endian) -> device id."""
    return int(_M.DEVICE_ID.parse(payload))


def parse_product_code(payload: bytes) -> str:
    """ProductCode (0x1D) payload (ASCII, at most 20 bytes, space or NUL padded) -> product code."""
    return str(_M.PRODUCT_CODE.parse(payload))


def parse_firmware_rev(payload: bytes) -> FirmwareRevision:
    """FirmwareRev (0x13) payload: 11 bytes (2020.A: major, minor, rev, build U4, SCM U4) or 3 bytes."""
    return FirmwareRevision.from_payload(payload)


def parse_hardware_version(payload: bytes) -> HardwareVersion:
    """HardwareVersion (0x1F) payload: major, minor."""
    return HardwareVersion.from_payload(payload)


def parse_configuration(payload: bytes) -> Configuration:
    """Parse the Configuration (0x0D) reply payload."""
    return Configuration.from_payload(payload)


def parse_baudrate(payload: bytes) -> int:
    """ReqBaudrateAck (0x19) or SetBaudrate (0x18) payload: 1-byte code -> rate in bit/s."""
    return int(_M.REQ_BAUDRATE_ACK.parse(payload))


def parse_output_configuration(payload: bytes) -> list[tuple[int, int]]:
    """SetOutputConfiguration / its ack (0xC1) payload -> ``[(data_id, frequency_hz), ...]``."""
    return list(_M.OUTPUT_CONFIGURATION.parse(payload))


def parse_u16(payload: bytes) -> int:
    """A U2 reply or setting (period, output mode, skip factor, string output type)."""
    return int(_unpack(payload, "H", "U2")[0])


def parse_u32(payload: bytes) -> int:
    """A U4 reply or setting (output settings)."""
    return int(_unpack(payload, "I", "U4")[0])


def parse_error(payload: bytes) -> tuple[int, str, bytes]:
    """Error (0x42) payload -> ``(code, meaning, extra bytes)``; unknown codes get a generic meaning."""
    report = ErrorReport.from_payload(payload)
    return report.code, report.meaning, report.extra


# --- device -> host (the emulator)


def wakeup() -> bytes:
    """WakeUp (0x3E), sent by the MT at power-up and after Reset."""
    return _M.WAKEUP.build()


def ack(mid: int, payload: bytes = b"", *, bid: int = BID_MASTER) -> bytes:
    """The acknowledge of a request with ``mid``: MID + 1, with raw ``payload``."""
    return build_frame((mid + 1) & 0xFF, payload, bid)


def device_id_reply(device_id: int, size: int = 4, *, bid: int = BID_MASTER) -> bytes:
    """DeviceID (0x01) with a 4-byte (1/10/100-series) or 8-byte (600-series) id."""
    return _M.DEVICE_ID.build(device_id, bid=bid, size=size)


def product_code_reply(code: str, *, bid: int = BID_MASTER) -> bytes:
    """ProductCode (0x1D), space padded to 20 bytes as real devices send it."""
    return _M.PRODUCT_CODE.build(code, bid=bid)


def firmware_rev_reply(rev: FirmwareRevision, *, bid: int = BID_MASTER) -> bytes:
    """FirmwareRev (0x13): 11 bytes if ``build`` is set, else the 3-byte form."""
    return _M.FIRMWARE_REV.build(rev, bid=bid)


def hardware_version_reply(version: HardwareVersion, *, bid: int = BID_MASTER) -> bytes:
    """HardwareVersion (0x1F)."""
    return _M.HARDWARE_VERSION.build(version, bid=bid)


def configuration_reply(config: Configuration, *, bid: int = BID_MASTER) -> bytes:
    """Configuration (0x0D), 118 bytes."""
    return _M.CONFIGURATION.build(config, bid=bid)


def baudrate_reply(rate: int, *, bid: int = BID_MASTER) -> bytes:
    """ReqBaudrateAck (0x19) carrying the code of ``rate``."""
    return _M.REQ_BAUDRATE_ACK.build(rate, bid=bid)


def output_configuration_reply(entries: Sequence[tuple[int, int]], *, bid: int = BID_MASTER) -> bytes:
    """OutputConfiguration (0xC1): the list the device actually uses."""
    return _M.OUTPUT_CONFIGURATION.build(entries, bid=bid)


def error_reply(code: int, extra: bytes = b"", *, bid: int = BID_MASTER) -> bytes:
    """Error (0x42) with ``code`` (an ``ErrorCode``) and optional extra bytes (4 after code 0x28)."""
    return _M.ERROR.build(ErrorReport(code, bytes(extra)), bid=bid)
