"""Xbus control messages: the records they carry (Configuration, FirmwareRevision, HardwareVersion), the
host's requests, the reply parsers and the device's replies (for the emulator). No I/O.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from .errors import FrameError, XbusError
from .frames import build_frame
from .protocol import BAUD_CODES, BAUD_RATES, CONFIGURATION_SIZE, ERROR_CODES, MID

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


def parse_configuration(payload: bytes) -> Configuration:
    """Parse the Configuration (0x0D) reply payload."""
    return Configuration.from_payload(payload)


# ============================================================================================ messages


@dataclass(frozen=True)
class FirmwareRevision:
    """FirmwareRev (0x13) reply: major.minor.revision, plus build and SCM reference on 2020.A firmware."""

    major: int
    minor: int
    revision: int
    build: int | None = None
    scm_reference: int | None = None

    def __str__(self) -> str:
        tail = f" build {self.build} rev {self.scm_reference}" if self.build is not None else ""
        return f"{self.major}.{self.minor}.{self.revision}{tail}"


@dataclass(frozen=True)
class HardwareVersion:
    """HardwareVersion (0x1F) reply."""

    major: int
    minor: int


def _u(payload: bytes, fmt: str, what: str) -> tuple[Any, ...]:
    st = struct.Struct(">" + fmt)
    if len(payload) != st.size:
        raise FrameError(
            f"{what} payload has {len(payload)} bytes, expected {st.size}: {bytes(payload).hex()}"
        )
    return st.unpack(payload)


def _u16(value: int, what: str) -> bytes:
    if not 0 <= value <= 0xFFFF:
        raise XbusError(f"{what} must be 0..65535, got {value!r}")
    return struct.pack(">H", value)


def _u32(value: int, what: str) -> bytes:
    if not 0 <= value <= 0xFFFFFFFF:
        raise XbusError(f"{what} must be 0..0xFFFFFFFF, got {value!r}")
    return struct.pack(">I", value)


# --- host -> device


def wakeup_ack() -> bytes:
    """WakeUpAck (0x3F): keeps the MT in Config after its WakeUp."""
    return build_frame(MID.WAKEUP_ACK)


def goto_config() -> bytes:
    """GoToConfig (0x30); valid in both states, acked by 0x31."""
    return build_frame(MID.GOTO_CONFIG)


def goto_measurement() -> bytes:
    """GoToMeasurement (0x10), acked by 0x11."""
    return build_frame(MID.GOTO_MEASUREMENT)


def reset() -> bytes:
    """Reset (0x40), acked by 0x41; the MT then sends WakeUp again."""
    return build_frame(MID.RESET)


def restore_factory_defaults() -> bytes:
    """RestoreFactoryDef (0x0E), acked by 0x0F."""
    return build_frame(MID.RESTORE_FACTORY_DEF)


def req_device_id() -> bytes:
    """ReqDID (0x00); reply DeviceID (0x01), parse with ``parse_device_id``."""
    return build_frame(MID.REQ_DID)


def req_product_code() -> bytes:
    """ReqProductCode (0x1C); reply 0x1D, parse with ``parse_product_code``."""
    return build_frame(MID.REQ_PRODUCT_CODE)


def req_firmware_rev() -> bytes:
    """ReqFWRev (0x12); reply 0x13, parse with ``parse_firmware_rev``."""
    return build_frame(MID.REQ_FW_REV)


def req_hardware_version() -> bytes:
    """ReqHardwareVersion (0x1E); reply 0x1F, parse with ``parse_hardware_version``."""
    return build_frame(MID.REQ_HARDWARE_VERSION)


def req_configuration() -> bytes:
    """ReqConfiguration (0x0C); reply 0x0D, parse with ``Configuration.from_payload``."""
    return build_frame(MID.REQ_CONFIGURATION)


def req_baudrate() -> bytes:
    """ReqBaudrate (0x18, LEN 0); reply 0x19 with the code, parse with ``parse_baudrate``."""
    return build_frame(MID.REQ_BAUDRATE)


def set_baudrate(rate: int) -> bytes:
    """SetBaudrate (0x18, LEN 1) to ``rate`` bit/s; applied after the next Reset.

    Raises
    ------
    XbusError
        If ``rate`` has no baud code (see ``recorder.protocol.BAUD_CODES``).
    """
    if rate not in BAUD_CODES:
        raise XbusError(f"baud rate {rate!r} has no Xsens code; supported: {sorted(BAUD_CODES)}")
    return build_frame(MID.REQ_BAUDRATE, bytes((BAUD_CODES[rate],)))


def req_output_configuration() -> bytes:
    """ReqOutputConfiguration (0xC0, LEN 0); reply 0xC1, parse with ``parse_output_configuration``."""
    return build_frame(MID.SET_OUTPUT_CONFIGURATION)


def encode_output_configuration(entries: Sequence[tuple[int, int]]) -> bytes:
    """Payload of SetOutputConfiguration / its ack: ``DataID (U2) Frequency (U2)`` per entry."""
    if len(entries) > 32:
        raise XbusError(f"at most 32 output configuration entries, got {len(entries)}")
    out = bytearray()
    for data_id, freq in entries:
        if not 0 <= data_id <= 0xFFFF or not 0 <= freq <= 0xFFFF:
            raise XbusError(f"output configuration entry ({data_id!r}, {freq!r}) must be two U2 values")
        out += struct.pack(">HH", data_id, freq)
    return bytes(out)


def set_output_configuration(entries: Sequence[tuple[int, int]]) -> bytes:
    """SetOutputConfiguration (0xC0) with ``[(data_id, frequency_hz), ...]`` (0xFFFF: max / every message)."""
    payload = encode_output_configuration(entries)
    if not payload:
        raise XbusError("SetOutputConfiguration needs at least one entry (an empty list is the request)")
    return build_frame(MID.SET_OUTPUT_CONFIGURATION, payload)


def req_data() -> bytes:
    """ReqData (0x34): poll one data message."""
    return build_frame(MID.REQ_DATA)


def set_period(period: int) -> bytes:
    """Legacy SetPeriod (0x04), in 1/115200 s (1152 = 100 Hz)."""
    return build_frame(MID.SET_PERIOD, _u16(period, "period"))


def set_output_mode(mode: int) -> bytes:
    """Legacy SetOutputMode (0xD0), U2 bit mask."""
    return build_frame(MID.SET_OUTPUT_MODE, _u16(mode, "output mode"))


def set_output_settings(settings: int) -> bytes:
    """Legacy SetOutputSettings (0xD2), U4."""
    return build_frame(MID.SET_OUTPUT_SETTINGS, _u32(settings, "output settings"))


def set_output_skip_factor(skip: int) -> bytes:
    """Legacy SetOutputSkipFactor (0xD4), U2 (0xFFFF: only on ReqData)."""
    return build_frame(MID.SET_OUTPUT_SKIP_FACTOR, _u16(skip, "skip factor"))


def set_string_output_type(output_type: int = 0) -> bytes:
    """SetStringOutputType (0x8E), U2; 0 switches NMEA strings off (back to MTData2)."""
    return build_frame(MID.SET_STRING_OUTPUT_TYPE, _u16(output_type, "string output type"))


# --- reply parsers


def parse_device_id(payload: bytes) -> int:
    """DeviceID (0x01) payload (4 or 8 bytes, big-endian) -> device id."""
    if len(payload) not in (4, 8):
        raise FrameError(
            f"DeviceID payload has {len(payload)} bytes, expected 4 or 8: {bytes(payload).hex()}"
        )
    return int.from_bytes(payload, "big")


def parse_product_code(payload: bytes) -> str:
    """ProductCode (0x1D) payload (ASCII, at most 20 bytes, space or NUL padded) -> product code."""
    if len(payload) > 20:
        raise FrameError(f"ProductCode payload has {len(payload)} bytes, at most 20 expected")
    return bytes(payload).decode("ascii", errors="replace").rstrip(" \x00")


def parse_firmware_rev(payload: bytes) -> FirmwareRevision:
    """FirmwareRev (0x13) payload: 11 bytes (2020.A: major, minor, rev, build U4, SCM U4) or 3 bytes."""
    if len(payload) == 3:
        return FirmwareRevision(*_u(payload, "BBB", "FirmwareRev"))
    return FirmwareRevision(*_u(payload, "BBBII", "FirmwareRev"))


def parse_hardware_version(payload: bytes) -> HardwareVersion:
    """HardwareVersion (0x1F) payload: major, minor."""
    return HardwareVersion(*_u(payload, "BB", "HardwareVersion"))


def parse_baudrate(payload: bytes) -> int:
    """ReqBaudrateAck (0x19) or SetBaudrate (0x18) payload: 1-byte code -> rate in bit/s."""
    (code,) = _u(payload, "B", "baud rate")
    if code not in BAUD_RATES:
        raise XbusError(f"unknown baud code 0x{code:02X}; known: {sorted(BAUD_RATES)}")
    return BAUD_RATES[code]


def parse_output_configuration(payload: bytes) -> list[tuple[int, int]]:
    """SetOutputConfiguration / its ack (0xC1) payload -> ``[(data_id, frequency_hz), ...]``."""
    if len(payload) % 4:
        raise FrameError(f"output configuration payload of {len(payload)} bytes is not a multiple of 4")
    return [struct.unpack_from(">HH", payload, k) for k in range(0, len(payload), 4)]  # type: ignore[misc]


def parse_u16(payload: bytes) -> int:
    """A U2 reply or setting (period, output mode, skip factor, string output type)."""
    return int(_u(payload, "H", "U2")[0])


def parse_u32(payload: bytes) -> int:
    """A U4 reply or setting (output settings)."""
    return int(_u(payload, "I", "U4")[0])


def parse_error(payload: bytes) -> tuple[int, str, bytes]:
    """Error (0x42) payload -> ``(code, meaning, extra bytes)``; unknown codes get a generic meaning."""
    if not payload:
        raise FrameError("Error message without an error code")
    code = payload[0]
    meaning = ERROR_CODES.get(code, f"unknown error code {code}")
    return code, meaning, bytes(payload[1:])


# --- device -> host (emulator)


def wakeup() -> bytes:
    """WakeUp (0x3E), sent by the MT at power-up and after Reset."""
    return build_frame(MID.WAKEUP)


def ack(mid: int, payload: bytes = b"") -> bytes:
    """The acknowledge of a request with ``mid``: MID + 1."""
    return build_frame((mid + 1) & 0xFF, payload)


def device_id_reply(device_id: int, size: int = 4) -> bytes:
    """DeviceID (0x01) with a 4-byte (1/10/100-series) or 8-byte (600-series) id."""
    if size not in (4, 8) or not 0 <= device_id < 1 << (8 * size):
        raise XbusError(f"device id {device_id!r} does not fit {size} bytes (4 or 8)")
    return build_frame(MID.DEVICE_ID, device_id.to_bytes(size, "big"))


def product_code_reply(code: str) -> bytes:
    """ProductCode (0x1D), space padded to 20 bytes as real devices send it."""
    raw = code.encode("ascii")
    if len(raw) > 20:
        raise XbusError(f"product code {code!r} longer than 20 characters")
    return build_frame(MID.PRODUCT_CODE, raw.ljust(20, b" "))


def firmware_rev_reply(rev: FirmwareRevision) -> bytes:
    """FirmwareRev (0x13): 11 bytes if ``build`` is set, else the 3-byte form."""
    try:
        if rev.build is None:
            payload = struct.pack(">BBB", rev.major, rev.minor, rev.revision)
        else:
            payload = struct.pack(
                ">BBBII", rev.major, rev.minor, rev.revision, rev.build, rev.scm_reference or 0
            )
    except struct.error as exc:
        raise XbusError(f"cannot encode {rev!r}: {exc}") from exc
    return build_frame(MID.FIRMWARE_REV, payload)


def hardware_version_reply(version: HardwareVersion) -> bytes:
    """HardwareVersion (0x1F)."""
    if not (0 <= version.major <= 255 and 0 <= version.minor <= 255):
        raise XbusError(f"hardware version parts must be 0..255, got {version!r}")
    return build_frame(MID.HARDWARE_VERSION, bytes((version.major, version.minor)))


def configuration_reply(config: Configuration) -> bytes:
    """Configuration (0x0D), 118 bytes."""
    return build_frame(MID.CONFIGURATION, config.to_payload())


def baudrate_reply(rate: int) -> bytes:
    """ReqBaudrateAck (0x19) carrying the code of ``rate``."""
    if rate not in BAUD_CODES:
        raise XbusError(f"baud rate {rate!r} has no Xsens code")
    return build_frame(MID.REQ_BAUDRATE_ACK, bytes((BAUD_CODES[rate],)))


def output_configuration_reply(entries: Sequence[tuple[int, int]]) -> bytes:
    """OutputConfiguration (0xC1): the list the device actually uses."""
    return build_frame(MID.OUTPUT_CONFIGURATION, encode_output_configuration(entries))


def error_reply(code: int, extra: bytes = b"") -> bytes:
    """Error (0x42) with ``code`` and optional extra bytes (4 after code 0x28)."""
    if not 0 <= code <= 255:
        raise XbusError(f"error code must be 0..255, got {code!r}")
    return build_frame(MID.ERROR, bytes((code,)) + bytes(extra))
