"""Legacy MTData (0x32) of the pre-2012 MTi, MTi-G and MTx: a fixed field order chosen by the output mode
and settings (MT0100P p.32-34; ethz-asl ``parse_MTData``). No I/O.

``LegacyLayout(output_mode, output_settings)`` (or ``.from_configuration(cfg)``) gives ``.fields`` and
``.size``; ``decode_mtdata(payload, layout)`` / ``encode_mtdata(values, layout)``; ``mtdata_frame``.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .errors import FrameError, XbusError
from .frames import build_frame
from .protocol import (
    LEGACY_DATA_FORMATS,
    LEGACY_FIELDS,
    LEGACY_RECORD_FIELDS,
    MID,
    OUTPUT_SETTINGS_DATA_FORMAT_MASK,
    PRECISIONS,
    LegacyField,
    Precision,
    ValueKind,
)

if TYPE_CHECKING:
    from .messages import Configuration


@dataclass(frozen=True)
class LegacyLayout:
    """Layout of legacy MTData (0x32) messages, from the output mode and settings (SetOutputMode 0xD0,
    SetOutputSettings 0xD2; Configuration offsets 104 and 106).

    Attributes
    ----------
    output_mode : int
        U2 bit mask (``recorder.protocol.OUTPUT_MODE_BITS``).
    output_settings : int
        U4 settings (timestamp bits 1-0, orientation bits 3-2, disable acc/gyr/mag bits 4/5/6,
        data format bits 9-8, disable AIN1/AIN2 bits 10/11, NED bit 31).
    """

    output_mode: int
    output_settings: int

    @classmethod
    def from_configuration(cls, config: Configuration) -> LegacyLayout:
        """The layout a device in legacy mode uses, from its Configuration reply."""
        return cls(config.output_mode, config.output_settings)

    @property
    def precision(self) -> int:
        """MTData2 precision code of the real fields (0 Float32, 1 Fp12.20)."""
        bits = self.output_settings & OUTPUT_SETTINGS_DATA_FORMAT_MASK
        if bits not in LEGACY_DATA_FORMATS:
            raise XbusError(f"legacy data format bits 0x{bits:04X} are not supported (only float and 12.20)")
        return LEGACY_DATA_FORMATS[bits]

    @property
    def fields(self) -> tuple[LegacyField, ...]:
        """The fields present, in wire order."""
        mode, settings = self.output_mode, self.output_settings
        return tuple(
            f
            for f in LEGACY_FIELDS
            if (f.mode_bit == 0 or mode & f.mode_bit) and (settings & f.settings_mask) == f.settings_value
        )

    def _real_precision(self) -> Precision:
        return PRECISIONS[self.precision]

    def _struct(self) -> struct.Struct:
        real = self._real_precision().struct_format
        parts = [">"]
        for f in self.fields:
            parts.append(real * f.count if f.kind is ValueKind.REAL else f.fmt)
        return struct.Struct("".join(parts))

    @property
    def size(self) -> int:
        """Payload length of one MTData message, bytes."""
        return self._struct().size


def decode_mtdata(payload: bytes, layout: LegacyLayout) -> dict[str, object]:
    """Decode a legacy MTData (0x32) payload with ``layout``.

    Returns ``{name: value}`` with the names of ``recorder.protocol.LEGACY_FIELDS`` (reals as float
    or tuple of floats, ``Raw`` as a tuple of 10 ints, records as dicts).

    Raises
    ------
    FrameError
        If the payload length differs from the layout's.
    """
    st = layout._struct()
    if len(payload) != st.size:
        raise FrameError(
            f"legacy MTData of {len(payload)} bytes, layout mode 0x{layout.output_mode:04X} "
            f"settings 0x{layout.output_settings:08X} needs {st.size}"
        )
    vals = st.unpack(payload)
    precision = layout._real_precision()
    out: dict[str, object] = {}
    i = 0
    for f in layout.fields:
        if f.kind is ValueKind.REAL:
            reals = precision.decode(vals[i : i + f.count])
            i += f.count
            out[f.name] = reals[0] if f.count == 1 else reals
        elif f.kind is ValueKind.RECORD:
            names = LEGACY_RECORD_FIELDS[f.name]
            out[f.name] = dict(zip(names, vals[i : i + len(names)], strict=True))
            i += len(names)
        else:
            out[f.name] = vals[i] if f.count == 1 else vals[i : i + f.count]
            i += f.count
    return out


def encode_mtdata(values: dict[str, object], layout: LegacyLayout) -> bytes:
    """Legacy MTData payload from ``{name: value}`` (every field of ``layout`` required)."""
    precision = layout._real_precision()
    flat: list[object] = []
    for f in layout.fields:
        if f.name not in values:
            raise XbusError(f"legacy MTData layout needs {f.name}; got {sorted(values)}")
        v = values[f.name]
        if f.kind is ValueKind.REAL:
            comps = (v,) if isinstance(v, int | float) else tuple(v)  # type: ignore[arg-type]
            if len(comps) != f.count:
                raise XbusError(f"{f.name} takes {f.count} components, got {v!r}")
            flat += precision.encode(comps)
        elif f.kind is ValueKind.RECORD:
            if not isinstance(v, dict):
                raise XbusError(f"{f.name} takes a dict, got {v!r}")
            flat += [v[n] for n in LEGACY_RECORD_FIELDS[f.name]]
        else:
            flat += [v] if isinstance(v, int) else list(v)  # type: ignore[call-overload]
    try:
        return layout._struct().pack(*flat)
    except struct.error as exc:
        raise XbusError(f"cannot encode legacy MTData {values!r}: {exc}") from exc


def mtdata_frame(values: dict[str, object], layout: LegacyLayout) -> bytes:
    """A complete legacy MTData (0x32) frame."""
    return build_frame(MID.MTDATA, encode_mtdata(values, layout))
