"""``magloc xbus dump FILE [--json]``: decode a raw Xbus capture, one line per frame."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from sessions.cli_values import add_json, print_json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("xbus", help="inspect raw Xsens Xbus byte streams")
    xsub = p.add_subparsers(dest="xbus_command", metavar="ACTION", required=True)
    dump = xsub.add_parser(
        "dump",
        help="decode a raw capture to one line per frame (summary on stderr)",
        description="Decode a raw Xbus capture (bytes as read from the serial port) to one line per frame. "
        "Junk and bad frames are skipped and counted; a summary goes to stderr.",
    )
    dump.add_argument("file", help="raw capture (e.g. output.bin)")
    add_json(dump, 'one JSON object per frame: {"mid": int, "data": {...}}')
    dump.add_argument("--limit", type=int, default=None, metavar="N", help="print at most N frames")
    dump.set_defaults(func=_dump)


def _jsonable(value: Any) -> Any:
    if isinstance(value, bytes | bytearray):
        return bytes(value).hex()
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


def frame_contents(mid: int, payload: bytes) -> dict[str, Any]:
    """Decoded contents of one frame's payload where the MID is known, else ``{"payload": hex}``.

    Payloads that do not decode as their MID says are reported as ``{"payload": hex, "error": "..."}``.
    """
    from dataclasses import asdict

    from . import codec
    from .errors import XbusError
    from .protocol import MID

    decoders: dict[int, Any] = {
        MID.MTDATA2: codec.decode_mtdata2,
        MID.DEVICE_ID: lambda p: {"DeviceID": f"{codec.parse_device_id(p):08X}"},
        MID.PRODUCT_CODE: lambda p: {"ProductCode": codec.parse_product_code(p)},
        MID.FIRMWARE_REV: lambda p: asdict(codec.parse_firmware_rev(p)),
        MID.HARDWARE_VERSION: lambda p: asdict(codec.parse_hardware_version(p)),
        MID.CONFIGURATION: lambda p: asdict(codec.Configuration.from_payload(p)),
        MID.ERROR: lambda p: dict(zip(("code", "meaning", "extra"), codec.parse_error(p), strict=True)),
        MID.SET_OUTPUT_CONFIGURATION: _output_configuration,
        MID.OUTPUT_CONFIGURATION: _output_configuration,
    }
    if mid == MID.REQ_BAUDRATE_ACK and payload:
        decoders[mid] = lambda p: {"baudrate": codec.parse_baudrate(p)}
    decoder = decoders.get(mid)
    if decoder is None or (not payload and mid != MID.MTDATA2):
        return {"payload": payload.hex()} if payload else {}
    try:
        return dict(decoder(payload))
    except XbusError as exc:
        return {"payload": payload.hex(), "error": str(exc)}


def _output_configuration(payload: bytes) -> dict[str, Any]:
    from . import codec

    return {
        "entries": [
            {"id": f"0x{did:04X}", "name": codec.describe_data_id(did), "freq": freq}
            for did, freq in codec.parse_output_configuration(payload)
        ]
    }


def _mid_name(mid: int) -> str:
    from .protocol import MID

    try:
        return MID(mid).name
    except ValueError:
        return f"0x{mid:02X}"


def _iso(t: dict[str, Any]) -> str:
    date = f"{t['Year']:04d}-{t['Month']:02d}-{t['Day']:02d}"
    return f"{date}T{t['Hour']:02d}:{t['Minute']:02d}:{t['Second']:02d}.{t['Nanoseconds']:09d}Z"


def _text_line(index: int, mid: int, data: dict[str, Any]) -> str:
    parts = []
    for key, value in data.items():
        v = _jsonable(value)
        if key == "UtcTime" and isinstance(value, dict):
            v = _iso(value)
        elif key in ("StatusWord", "StatusByte") and isinstance(value, int):
            v = f"0x{value:08X}" if key == "StatusWord" else f"0x{value:02X}"
        elif isinstance(v, dict):
            v = "{" + ",".join(f"{k}:{x}" for k, x in v.items()) + "}"
        elif isinstance(v, list):
            v = "(" + ", ".join(f"{x:.6g}" if isinstance(x, float) else str(x) for x in v) + ")"
        elif isinstance(v, float):
            v = f"{v:.6g}"
        parts.append(f"{key}={v}")
    return f"{index:6d} {_mid_name(mid):<24s} " + " ".join(parts)


def _dump(args: argparse.Namespace) -> int:
    from pathlib import Path

    from . import codec
    from .errors import XbusError

    path = Path(args.file)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise XbusError(f"cannot read {path}: {exc.strerror or exc}") from exc
    frames, stats = codec.split_stream(data, codec.ErrorPolicy.COUNT)
    if stats.frames == 0 and data:
        raise XbusError(
            f"{path}: no Xbus frame in {len(data)} bytes ({stats.checksum_errors} bad checksums, "
            f"{stats.length_errors} bad lengths, {stats.false_preambles} false preambles)"
        )
    out = sys.stdout
    for index, frame in enumerate(frames if args.limit is None else frames[: args.limit]):
        contents = frame_contents(frame.mid, frame.payload)
        if args.json:
            print_json({"mid": frame.mid, "data": _jsonable(contents)})
        else:
            out.write(_text_line(index, frame.mid, contents) + "\n")
    print(
        f"{path}: {len(data)} bytes, {stats.frames} frames, {stats.checksum_errors} bad checksums, "
        f"{stats.length_errors} bad lengths, {stats.bytes_skipped} bytes skipped, {stats.resyncs} resyncs, "
        f"{stats.false_preambles} false preambles, {stats.false_frames} false frames",
        file=sys.stderr,
    )
    return 0
