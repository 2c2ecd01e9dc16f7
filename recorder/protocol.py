"""The Xsens Xbus protocol as data: message ids, error and baud codes, MTData2 data ids, legacy layout.

Everything the codec (``recorder.codec`` and the modules behind it), the driver, the emulator, the docs and
the tests know about the protocol lives in the tables of this module; no other module hard-codes an id, a
size or a bit mask.

Sources (public):

- LLCP: Xsens, *MT Low Level Communication Protocol Documentation*, document MT0101P, Rev. 2020.A
  (https://mtidocs.movella.com; a copy is in github.com/markvilar/xsensmti-py,
  ``docs/xsens/xsens_mti_low_level_documentation.pdf``).
- The Xsens SDK headers ``xsxbusmessageid.h``, ``xsdataidentifier.h``, ``xsbaudcode.h`` and
  ``xsresultvalue.h`` (github.com/xsenssupport/Xsens_MTi_ROS_Driver_and_Ntrip_Client,
  ``src/xsens_ros_mti_driver/lib/xspublic/xstypes/``).
- ethz-asl: github.com/ethz-asl/ethzasl_xsens_driver, ``src/xsens_driver/mtdef.py`` and ``mtdevice.py``.
- MT0100P: Xsens, *MTi and MTx User Manual and Technical Documentation*, Rev. N (the legacy MTData
  layout); MT0605P: *MTi 10-series and MTi 100-series User Manual* (rate limits).

Tables
------
``MID``                  message ids (``@unique IntEnum``; a Req and its Set share a MID)
``ErrorCode``            Error 0x42 codes (``@unique IntEnum``); ``ERROR_CODES`` their meanings
``BAUD_CODES``           baud rate (bit/s) -> SetBaudrate code; ``BAUD_RATES`` the inverse
``PRECISIONS``           bits 1-0 of a real-valued data id -> ``Precision`` (struct format, dtype, scale)
``COORDINATE_SYSTEMS``   bits 3-2 of a data id -> "ENU" / "NED" / "NWU"
``DATA_IDS``             data id with its format bits cleared (``id & 0xFFF0``) -> ``DataType``
``LEGACY_FIELDS``        legacy MTData (0x32) fields in wire order, with the bits that select them

Which payload each control message carries is the table of ``recorder.messages``.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum, IntEnum, unique
from typing import Any

PREAMBLE = 0xFA
"""First byte of every frame."""
BID_MASTER = 0xFF
"""Bus identifier of the master device; what a stand-alone MT uses for its own messages."""
BIDS_ACCEPTED = (BID_MASTER, 0x01)
"""BIDs a stand-alone MT sends: 0xFF, or 0x01 when it was addressed as 0x01 (LLCP §5.1). A
preamble followed by any other byte is a false preamble: this rejects 254 of 256 random candidates
before their 8-bit checksum is even tried, so junk rarely passes for a frame and swallows a real one."""
EXTENDED_LENGTH = 0xFF
"""LEN value announcing a 2-byte big-endian extended length."""
MAX_PAYLOAD = 2048
"""Largest payload of one frame (bytes), LLCP §5.1."""
MAX_SHORT_PAYLOAD = 254
"""Largest payload carried with a 1-byte LEN."""
MAX_FRAME = MAX_PAYLOAD + 7
"""Largest frame on the wire: PRE BID MID LEN EXTH EXTL payload CS."""

FREQ_MAX = 0xFFFF
"""SetOutputConfiguration frequency meaning "as fast as possible / with every message"."""
DATA_ID_FULL_TYPE_MASK = 0xFFF0
"""Mask removing the format bits (precision and coordinate system) from a data id."""
DATA_ID_PRECISION_MASK = 0x0003
DATA_ID_COORDINATE_MASK = 0x000C
CONFIGURATION_SIZE = 118
"""Payload length of the Configuration (0x0D) reply of the 1/10/100-series (LLCP Table 13)."""
RESTORE_COMMUNICATION_BYTE = 0xDE
"""Byte sent repeatedly at 115 200 bit/s while powering up to restore communication (LLCP §7.2)."""
MAX_OUTPUT_CONFIGURATION_ENTRIES = 32
"""Longest SetOutputConfiguration list (LLCP §5.3.5)."""
PRODUCT_CODE_SIZE = 20
"""ProductCode payload: ASCII, at most 20 bytes; real devices pad it with spaces (ethz-asl issue #33)."""

TICKS_PER_S = 10_000
"""SampleTimeFine ticks per second (0.1 ms ticks, LLCP Table 16)."""
SAMPLE_TIME_FINE_WRAP = 864_000_000
"""SampleTimeFine wraps after exactly one day on the 10/100-series (LLCP p.47; 1- and 600-series: 2**32)."""
PACKET_COUNTER_WRAP = 65_536
"""PacketCounter is a U2 that wraps."""
WAKEUP_WINDOW_S = 0.5
"""After power-up or Reset, the MT waits this long for WakeUpAck before it starts measuring (LLCP §4)."""
MAG_MAX_HZ = 100
"""Highest magnetometer rate of an MTi (LLCP Table 16-17; MT0605P)."""
LEGACY_PERIOD_CLOCK_HZ = 115_200
"""Legacy SetPeriod and the Configuration's sampling period count in 1/115200 s (MT0100P)."""
LEGACY_DEFAULT_PERIOD = 1152
"""Legacy default period: 100 Hz (MT0100P p.30)."""
LEGACY_MIN_PERIOD = 225
"""Shortest legacy period, about 512 Hz (ethz-asl usage text)."""
LEGACY_SKIP_POLL = 0xFFFF
"""Legacy SetOutputSkipFactor value meaning "send only on ReqData"."""
LEGACY_MODE_OUTPUT_CONFIGURATION: tuple[tuple[int, int], ...] = ((0x0000, 0),)
"""SetOutputConfiguration list switching mark-IV firmware to legacy MTData (ethz-asl ``configure_legacy``)."""


@unique
class MID(IntEnum):
    """Xbus message identifiers (LLCP §5.3, §8). An acknowledge is the request's MID + 1."""

    REQ_DID = 0x00
    DEVICE_ID = 0x01
    SET_PERIOD = 0x04
    SET_PERIOD_ACK = 0x05
    REQ_CONFIGURATION = 0x0C
    CONFIGURATION = 0x0D
    RESTORE_FACTORY_DEF = 0x0E
    RESTORE_FACTORY_DEF_ACK = 0x0F
    GOTO_MEASUREMENT = 0x10
    GOTO_MEASUREMENT_ACK = 0x11
    REQ_FW_REV = 0x12
    FIRMWARE_REV = 0x13
    REQ_BAUDRATE = 0x18
    REQ_BAUDRATE_ACK = 0x19
    REQ_PRODUCT_CODE = 0x1C
    PRODUCT_CODE = 0x1D
    REQ_HARDWARE_VERSION = 0x1E
    HARDWARE_VERSION = 0x1F
    GOTO_CONFIG = 0x30
    GOTO_CONFIG_ACK = 0x31
    MTDATA = 0x32
    REQ_DATA = 0x34
    REQ_DATA_ACK = 0x35
    MTDATA2 = 0x36
    WAKEUP = 0x3E
    WAKEUP_ACK = 0x3F
    RESET = 0x40
    RESET_ACK = 0x41
    ERROR = 0x42
    WARNING = 0x43
    REQ_OPTION_FLAGS = 0x48
    REQ_OPTION_FLAGS_ACK = 0x49
    SET_FILTER_PROFILE = 0x64
    SET_FILTER_PROFILE_ACK = 0x65
    SET_STRING_OUTPUT_TYPE = 0x8E
    SET_STRING_OUTPUT_TYPE_ACK = 0x8F
    SET_OUTPUT_CONFIGURATION = 0xC0
    OUTPUT_CONFIGURATION = 0xC1
    SET_OUTPUT_MODE = 0xD0
    SET_OUTPUT_MODE_ACK = 0xD1
    SET_OUTPUT_SETTINGS = 0xD2
    SET_OUTPUT_SETTINGS_ACK = 0xD3
    SET_OUTPUT_SKIP_FACTOR = 0xD4
    SET_OUTPUT_SKIP_FACTOR_ACK = 0xD5
    SET_ERROR_MODE = 0xDA
    SET_ERROR_MODE_ACK = 0xDB


@unique
class ErrorCode(IntEnum):
    """The ERRORCODE byte of an Error (0x42) message (LLCP Table 5; ``XsResultValue`` of the SDK)."""

    NO_BUS = 0x01
    BUS_NOT_READY = 0x02
    INVALID_PERIOD = 0x03
    INVALID_MESSAGE = 0x04
    PERIOD_TOO_SHORT = 0x18
    NO_MEASUREMENT_RESPONSE = 0x1D
    TIMER_OVERFLOW = 0x1E
    BAUD_RATE_INVALID = 0x20
    INVALID_PARAMETER = 0x21
    TX_BUFFER_FULL = 0x23
    TX_BUFFER_OVERFLOW = 0x24
    DEVICE_ERROR = 0x28
    DATA_OVERFLOW = 0x29
    BUFFER_OVERFLOW = 0x2A
    EXTERNAL_TRIGGER_ERROR = 0x2B
    SAMPLE_STREAM_ERROR = 0x2C
    POWER_DIP = 0x2D
    POWER_OVERCURRENT = 0x2E
    OVERHEATING = 0x2F
    BATTERY_LOW = 0x30
    INVALID_FILTER_PROFILE = 0x31
    OUTPUT_CONFIGURATION_ERROR = 0x35

    @property
    def meaning(self) -> str:
        """What the code means, as the Xsens documents say it."""
        return ERROR_CODES[self]


ERROR_CODES: dict[int, str] = {
    # LLCP Table 5 (p.20)
    ErrorCode.INVALID_PERIOD: "period out of range",
    ErrorCode.INVALID_MESSAGE: "message invalid or not implemented",
    ErrorCode.TIMER_OVERFLOW: (
        "timer overflow (output rate too high, or too much data sent to the MT while measuring)"
    ),
    ErrorCode.BAUD_RATE_INVALID: "baud rate out of range",
    ErrorCode.INVALID_PARAMETER: "invalid parameter",
    ErrorCode.DEVICE_ERROR: "device error (followed by 4 device-error bytes)",
    # XsResultValue extras (xstypes/xsresultvalue.h)
    ErrorCode.NO_BUS: "no bus communication possible",
    ErrorCode.BUS_NOT_READY: "bus not ready",
    ErrorCode.PERIOD_TOO_SHORT: "timer overflow: period too short to collect all data",
    ErrorCode.NO_MEASUREMENT_RESPONSE: "no correct response from motion tracker during measurement",
    ErrorCode.TX_BUFFER_FULL: "TX PC buffer is full",
    ErrorCode.TX_BUFFER_OVERFLOW: "TX PC buffer overflow, cannot fit full message",
    ErrorCode.DATA_OVERFLOW: "device generates more data than the bus can handle (baud rate may be too low)",
    ErrorCode.BUFFER_OVERFLOW: "sample buffer of the device was full during a communication outage",
    ErrorCode.EXTERNAL_TRIGGER_ERROR: "external trigger is not behaving as configured",
    ErrorCode.SAMPLE_STREAM_ERROR: "sample stream detected an error in the ordering of sample data",
    ErrorCode.POWER_DIP: "a dip in the power supply was detected and recovered from",
    ErrorCode.POWER_OVERCURRENT: "a current limiter has been activated, shutting down the device",
    ErrorCode.OVERHEATING: "device temperature is not within operational limits",
    ErrorCode.BATTERY_LOW: "battery level reached lower limit",
    ErrorCode.INVALID_FILTER_PROFILE: (
        "filter profile not available on the device, or a duplicate filter profile type"
    ),
    ErrorCode.OUTPUT_CONFIGURATION_ERROR: "erroneous output configuration, device can not go to measurement",
}
"""Error 0x42 ERRORCODE byte -> meaning (the keys are ``ErrorCode`` members, equal to their ints)."""

DEVICE_ERROR_TYPES: dict[int, str] = {
    0: "unknown",
    1: "IMCU timeout",
    2: "IMCU settings invalid",
    3: "IMCU settings failure",
    4: "IMCU eMTS write failure",
    5: "IMCU eMTS read failure",
    6: "DSP crashed",
    7: "DSP booting timeout",
}
"""XsDeviceErrorType: the U4 that follows error code 0x28."""

BAUD_CODES: dict[int, int] = {
    4_000_000: 0x0D,
    3_686_400: 0x0E,
    2_000_000: 0x0C,
    921_600: 0x80,
    460_800: 0x00,
    230_400: 0x01,
    115_200: 0x02,
    76_800: 0x03,
    57_600: 0x04,
    38_400: 0x05,
    28_800: 0x06,
    19_200: 0x07,
    14_400: 0x08,
    9_600: 0x09,
    4_800: 0x0B,
}
"""Baud rate (bit/s) -> SetBaudrate code (LLCP Table 7); 921 600 -> legacy code 0x80 (LLCP §6 example)."""

BAUD_RATES: dict[int, int] = {code: rate for rate, code in BAUD_CODES.items()} | {0x0A: 921_600}
"""SetBaudrate / ReqBaudrateAck code -> baud rate (bit/s); accepts both 921 600 codes (0x80 and 0x0A)."""

DEFAULT_BAUD = 115_200


@dataclass(frozen=True)
class Precision:
    """Encoding of one real component in MTData2 (bits 1-0 of the data id) and legacy MTData.

    Every codec path (per frame, numpy batch, legacy, encoder) reads these attributes; none branches on
    the precision code itself.

    Attributes
    ----------
    code : int
        Bits 1-0 of the data id (0 Float32, 1 Fp12.20, 2 Fp16.32, 3 Float64).
    name : str
        Xsens name: Float32, Fp1220, Fp1632, Float64.
    struct_format : str
        Big-endian ``struct`` items of one component: ``"f"``, ``"i"`` (value * 2**20), ``"Ih"`` (Fp16.32:
        the U32 fraction, then the I16 integer part) or ``"d"``.
    dtype : str
        The same items as a numpy dtype: ``">f4"``, ``">i4"``, ``">u4,>i2"`` (fraction, integer) or ``">f8"``.
    scale : float
        Fixed point: value = integer / scale, or integer part + fraction / scale for Fp16.32 (two items);
        1.0 for the floating-point formats.
    """

    code: int
    name: str
    struct_format: str
    dtype: str
    scale: float = 1.0

    @property
    def size(self) -> int:
        """Bytes per component (4, 4, 6, 8)."""
        return struct.calcsize(">" + self.struct_format)

    @property
    def fixed_point(self) -> bool:
        """Whether the wire carries scaled integers rather than IEEE floats."""
        return self.scale != 1.0

    @property
    def items(self) -> int:
        """``struct`` items per component: 2 for Fp16.32 (fraction, integer part), else 1."""
        return len(self.struct_format)

    def decode(self, items: Sequence[Any]) -> tuple[float, ...]:
        """The components from the ``struct`` items of any number of them (``items`` per component)."""
        if self.items == 2:
            return tuple(items[k + 1] + items[k] / self.scale for k in range(0, len(items), 2))
        if self.fixed_point:
            return tuple(v / self.scale for v in items)
        return tuple(items)

    def encode(self, components: Sequence[Any]) -> list[Any]:
        """The ``struct`` items of ``components``, rounded to the nearest fixed-point step.

        Raises ``TypeError``, ``ValueError`` or ``OverflowError`` for values that are not finite numbers
        (``struct.pack`` then raises ``struct.error`` for those out of range).
        """
        if self.items == 2:
            out: list[Any] = []
            for c in components:
                x = round(float(c) * self.scale)
                out += (x & 0xFFFFFFFF, x >> 32)  # two's complement over 48 bits: fraction, integer part
            return out
        if self.fixed_point:
            return [round(float(c) * self.scale) for c in components]
        return list(components)


PRECISIONS: dict[int, Precision] = {
    0x0: Precision(0x0, "Float32", "f", ">f4"),
    0x1: Precision(0x1, "Fp1220", "i", ">i4", float(1 << 20)),
    0x2: Precision(0x2, "Fp1632", "Ih", ">u4,>i2", float(1 << 32)),
    0x3: Precision(0x3, "Float64", "d", ">f8"),
}
"""Precision bits (``id & 0x3``) -> encoding of each real component."""


def precision_of(data_id: int) -> Precision:
    """The ``Precision`` selected by bits 1-0 of ``data_id`` (meaningful for real-valued types)."""
    return PRECISIONS[data_id & DATA_ID_PRECISION_MASK]


COORDINATE_SYSTEMS: dict[int, str] = {0x0: "ENU", 0x4: "NED", 0x8: "NWU"}
"""Coordinate-system bits (``id & 0xC``) -> name; meaningful for orientation and velocity ids only."""


class ValueKind(Enum):
    """How the bytes of an MTData2 packet become a value."""

    INTEGER = "integer"
    """One unsigned/signed integer, struct format ``fmt``; decoded to ``int``."""
    REAL = "real"
    """``count`` real components in the precision of the id's low bits; tuple of floats (float if count 1)."""
    RECORD = "record"
    """Named integer fields (struct ``fmt``, names ``fields``), optionally followed by repeated items."""


@dataclass(frozen=True)
class DataType:
    """One MTData2 output type (LLCP Table 16-17, Xsens SDK ``xsdataidentifier.h``).

    Attributes
    ----------
    name : str
        Xsens name (``Acceleration``, ``MagneticField``, ...), the key in decoded dicts.
    kind : ValueKind
        How the payload decodes.
    unit : str
        Unit of the value (or its components); ``""`` if none.
    fmt : str
        Big-endian struct format (without the ``>``) for INTEGER and RECORD kinds.
    count : int
        Number of real components for REAL kinds (1 for the other kinds).
    fields : tuple of str
        Component labels (REAL: X/Y/Z, Q0..Q3, A..I, Lat/Lon) or record field names (RECORD).
    item_fmt, item_fields
        RECORD kinds with a repeated tail (GnssSatInfo): format and names of one item; items go in a
        list under the key ``items_key``.
    items_key : str
        Key of the list of repeated items.
    coordinate_system : bool
        Whether bits 3-2 of the id select ENU/NED/NWU for this type (orientation and velocity).
    """

    name: str
    kind: ValueKind
    unit: str = ""
    fmt: str = ""
    count: int = 1
    fields: tuple[str, ...] = ()
    item_fmt: str = ""
    item_fields: tuple[str, ...] = ()
    items_key: str = ""
    coordinate_system: bool = False


_XYZ = ("X", "Y", "Z")
_Q = ("Q0", "Q1", "Q2", "Q3")
_R = ValueKind.REAL
_I = ValueKind.INTEGER


def _real(name: str, count: int, unit: str, fields: tuple[str, ...], coord: bool = False) -> DataType:
    return DataType(name, _R, unit, count=count, fields=fields, coordinate_system=coord)


def _int(name: str, fmt: str, unit: str = "") -> DataType:
    return DataType(name, _I, unit, fmt=fmt)


_PVT_FIELDS = (
    "ITOW Year Month Day Hour Min Sec Valid TAcc Nano FixType Flags NumSV Reserved1 Lon Lat Height HMSL "
    "HAcc VAcc VelN VelE VelD GSpeed HeadMot SAcc HeadAcc HeadVeh GDOP PDOP TDOP VDOP HDOP NDOP EDOP"
).split()

DATA_IDS: dict[int, DataType] = {
    0x0810: _real("Temperature", 1, "degC", ("T",)),
    0x1010: DataType(
        "UtcTime",
        ValueKind.RECORD,
        fmt="IHBBBBBB",
        fields=("Nanoseconds", "Year", "Month", "Day", "Hour", "Minute", "Second", "Flags"),
    ),
    0x1020: _int("PacketCounter", "H"),
    0x1030: _int("Itow", "I", "ms"),
    0x1060: _int("SampleTimeFine", "I", "0.1 ms"),
    0x1070: _int("SampleTimeCoarse", "I", "s"),
    0x2010: _real("Quaternion", 4, "", _Q, coord=True),
    0x2020: _real("RotationMatrix", 9, "", tuple("ABCDEFGHI"), coord=True),
    0x2030: _real("EulerAngles", 3, "deg", _XYZ, coord=True),
    0x3010: _int("BaroPressure", "I", "Pa"),
    0x4010: _real("DeltaV", 3, "m/s", _XYZ),
    0x4020: _real("Acceleration", 3, "m/s^2", _XYZ),
    0x4030: _real("FreeAcceleration", 3, "m/s^2", _XYZ),
    0x4040: _real("AccelerationHR", 3, "m/s^2", _XYZ),
    0x5010: _real("AltitudeMsl", 1, "m", ("H",)),
    0x5020: _real("AltitudeEllipsoid", 1, "m", ("H",)),
    0x5030: _real("PositionEcef", 3, "m", _XYZ),
    0x5040: _real("LatLon", 2, "deg", ("Lat", "Lon")),
    0x7010: DataType(
        "GnssPvtData", ValueKind.RECORD, fmt="IHBBBBBBIiBBBBiiiiIIiiiiiIIiHHHHHHH", fields=tuple(_PVT_FIELDS)
    ),
    0x7020: DataType(
        "GnssSatInfo",
        ValueKind.RECORD,
        fmt="IBBBB",
        fields=("ITOW", "NumSVS", "Res1", "Res2", "Res3"),
        item_fmt="BBBB",
        item_fields=("GnssId", "SvId", "Cno", "Flags"),
        items_key="Satellites",
    ),
    0x8020: _real("RateOfTurn", 3, "rad/s", _XYZ),
    0x8030: _real("DeltaQ", 4, "", _Q),
    0x8040: _real("RateOfTurnHR", 3, "rad/s", _XYZ),
    0xC020: _real("MagneticField", 3, "a.u.", _XYZ),
    0xC030: _real("MagneticFieldCorrected", 3, "a.u.", _XYZ),
    0xD010: _real("VelocityXYZ", 3, "m/s", _XYZ, coord=True),
    0xE010: _int("StatusByte", "B"),
    0xE020: _int("StatusWord", "I"),
}
"""MTData2 data id with format bits cleared (``id & 0xFFF0``) -> its ``DataType``."""

DATA_IDS_BY_NAME: dict[str, int] = {t.name: did for did, t in DATA_IDS.items()}
"""Xsens name -> base data id (format bits 0)."""

STATUS_WORD_BITS: dict[int, str] = {
    0: "SelfTest",
    1: "FilterValid",
    2: "GnssFix",
    5: "RepresentativeMotion",
    6: "ClockSync",
    8: "ClipAccX",
    9: "ClipAccY",
    10: "ClipAccZ",
    11: "ClipGyrX",
    12: "ClipGyrY",
    13: "ClipGyrZ",
    14: "ClipMagX",
    15: "ClipMagY",
    16: "ClipMagZ",
    19: "Clipping",
    21: "SyncInMarker",
    22: "SyncOutMarker",
    26: "HaveGnssTimePulse",
}
"""Single-bit flags of StatusWord (LLCP Table 27); bits 3-4, 23-25, 27-28 are multi-bit fields."""


# --- Legacy MTData (0x32) ---------------------------------------------------------------------------

OUTPUT_MODE_BITS: dict[str, int] = {
    "Temperature": 0x0001,
    "Calibrated": 0x0002,
    "Orientation": 0x0004,
    "Auxiliary": 0x0008,
    "Position": 0x0010,
    "Velocity": 0x0020,
    "Status": 0x0800,
    "RawGps": 0x1000,
    "Raw": 0x4000,
}
"""SetOutputMode (0xD0) bits, legacy MTi/MTi-G (MT0100P; ethz-asl ``OutputMode``)."""

OUTPUT_SETTINGS_DATA_FORMAT_MASK = 0x0300
OUTPUT_SETTINGS_NED = 0x80000000
LEGACY_DATA_FORMATS: dict[int, int] = {0x0000: 0x0, 0x0100: 0x1}
"""SetOutputSettings bits 9-8 -> MTData2 precision code (only Float32 and Fp12.20 exist in legacy mode)."""


@dataclass(frozen=True)
class LegacyField:
    """One field of a legacy MTData message, present when its mode bit and settings condition hold.

    The field is present when ``output_mode & mode_bit`` (or ``mode_bit == 0``) and
    ``output_settings & settings_mask == settings_value``. REAL fields use the data format of the
    settings (bits 9-8); INTEGER fields have a fixed struct ``fmt``.
    """

    name: str
    mode_bit: int
    settings_mask: int
    settings_value: int
    kind: ValueKind
    fmt: str = ""
    count: int = 1


LEGACY_FIELDS: tuple[LegacyField, ...] = (
    LegacyField("Raw", 0x4000, 0, 0, _I, fmt="10H", count=10),
    LegacyField("RawGps", 0x1000, 0, 0, ValueKind.RECORD, fmt="HBI6i3IB"),
    LegacyField("Temperature", 0x0001, 0, 0, _R, count=1),
    LegacyField("Acceleration", 0x0002, 0x0010, 0x0000, _R, count=3),
    LegacyField("RateOfTurn", 0x0002, 0x0020, 0x0000, _R, count=3),
    LegacyField("MagneticField", 0x0002, 0x0040, 0x0000, _R, count=3),
    LegacyField("Quaternion", 0x0004, 0x000C, 0x0000, _R, count=4),
    LegacyField("EulerAngles", 0x0004, 0x000C, 0x0004, _R, count=3),
    LegacyField("RotationMatrix", 0x0004, 0x000C, 0x0008, _R, count=9),
    LegacyField("AnalogIn1", 0x0008, 0x0400, 0x0000, _I, fmt="H"),
    LegacyField("AnalogIn2", 0x0008, 0x0800, 0x0000, _I, fmt="H"),
    LegacyField("Position", 0x0010, 0, 0, _R, count=3),
    LegacyField("Velocity", 0x0020, 0, 0, _R, count=3),
    LegacyField("Status", 0x0800, 0, 0, _I, fmt="B"),
    LegacyField("SampleCounter", 0, 0x0001, 0x0001, _I, fmt="H"),
    LegacyField("UtcTime", 0, 0x0002, 0x0002, ValueKind.RECORD, fmt="IHBBBBBB"),
)
"""Legacy MTData fields in their fixed wire order (MT0100P p.32-34; ethz-asl ``parse_MTData``)."""

LEGACY_RECORD_FIELDS: dict[str, tuple[str, ...]] = {
    "RawGps": (
        "Press",
        "bPrs",
        "ITOW",
        "Lat",
        "Lon",
        "Alt",
        "VelN",
        "VelE",
        "VelD",
        "Hacc",
        "Vacc",
        "Sacc",
        "bGps",
    ),
    "UtcTime": ("Nanoseconds", "Year", "Month", "Day", "Hour", "Minute", "Second", "Flags"),
}
"""Field names of the legacy RECORD fields."""
