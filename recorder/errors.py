"""Exceptions of the recorder package, rooted at :class:`RecorderError` (itself a ``MaglocError``).

``RecorderError``
    ``XbusError`` -- bytes that are not valid Xbus (codec, pure functions)
        ``ChecksumError`` -- a frame whose checksum does not sum to zero (``expected``, ``actual``)
        ``FrameError`` -- bad preamble or length, truncated frame or packet, trailing bytes
    ``DeviceError`` -- the MT answered Error 0x42 (``code``, ``meaning``, ``extra``)
    ``DeviceTimeout`` -- no (expected) answer within the time allowed
    ``PortError`` -- the serial port cannot be opened, read or written
"""

from __future__ import annotations

from sessions.errors import MaglocError


class RecorderError(MaglocError):
    """Root of every error raised by the recorder package (codec, driver, emulator, recorder)."""


class XbusError(RecorderError):
    """Bytes that are not a valid Xbus frame or message payload."""


class ChecksumError(XbusError):
    """A frame whose bytes after the preamble do not sum to 0 mod 256.

    Parameters
    ----------
    expected : int
        The checksum byte that would make the frame valid (0..255).
    actual : int
        The checksum byte found in the frame (0..255).
    mid : int, optional
        The message id of the frame, if known.
    """

    def __init__(self, expected: int, actual: int, mid: int | None = None) -> None:
        self.expected = expected
        self.actual = actual
        self.mid = mid
        where = "" if mid is None else f" in frame MID 0x{mid:02X}"
        super().__init__(f"bad checksum{where}: expected 0x{expected:02X}, got 0x{actual:02X}")


class FrameError(XbusError):
    """A malformed frame: wrong preamble, length out of range, truncated data or trailing bytes."""


class DeviceError(RecorderError):
    """The device answered with an Error message (MID 0x42).

    Parameters
    ----------
    code : int
        The ERRORCODE byte (see ``recorder.protocol.ERROR_CODES``).
    meaning : str
        Its description.
    extra : bytes
        Bytes that followed the code (e.g. the 4 device-error bytes after code 0x28).
    """

    def __init__(self, code: int, meaning: str, extra: bytes = b"") -> None:
        self.code = code
        self.meaning = meaning
        self.extra = bytes(extra)
        tail = f" (extra bytes {self.extra.hex()})" if self.extra else ""
        super().__init__(f"device error 0x{code:02X}: {meaning}{tail}")


class DeviceTimeout(RecorderError):
    """The device did not send the expected message within the time allowed."""


class PortError(RecorderError):
    """The serial port could not be opened, configured, read or written."""
