"""The Xbus codec: pure functions from bytes to frames and values, and back. No I/O.

One name space over the modules that hold it, each one idea (docs/xbus.md):

``recorder.frames``
    ``Frame``, ``build_frame``, ``parse_frame``, ``checksum``; ``FrameSplitter``, ``split_stream``,
    ``StreamStats``, ``ErrorPolicy``.
``recorder.mtdata2``
    MTData2 (0x36) per payload: ``decode_mtdata2``, ``encode_mtdata2``, ``encode_packet``, ``iter_packets``,
    ``mtdata2_frame``, ``describe_data_id``.
``recorder.batch``
    A whole capture to numpy arrays: ``decode_mtdata2_stream`` -> ``(MTData2Batch, StreamStats)``.
``recorder.legacy``
    Legacy MTData (0x32): ``LegacyLayout``, ``decode_mtdata``, ``encode_mtdata``, ``mtdata_frame``.
``recorder.messages``
    Control messages as a table: ``MessageType`` rows with one generic ``build`` and ``parse``,
    ``Message``, ``parse_message(frame, sender)``, and the records they carry (``Configuration``,
    ``FirmwareRevision``, ``HardwareVersion``, ``ErrorReport``); the named helpers over the table: host ->
    MT ``goto_config()``, ``set_baudrate(rate)``, ...; reply parsers ``parse_device_id``, ...; MT -> host
    ``device_id_reply``, ``error_reply``, ... (for the emulator).

The protocol itself (ids, codes, sizes, precisions) is data in ``recorder.protocol``.
"""

from __future__ import annotations

from .batch import MTData2Batch, decode_mtdata2_stream
from .frames import (
    ErrorPolicy,
    Frame,
    FrameSplitter,
    StreamStats,
    build_frame,
    checksum,
    parse_frame,
    split_stream,
)
from .legacy import LegacyLayout, decode_mtdata, encode_mtdata, mtdata_frame
from .messages import (
    Configuration,
    ErrorReport,
    FirmwareRevision,
    HardwareVersion,
    Message,
    MessageType,
    Sender,
    ack,
    baudrate_reply,
    configuration_reply,
    device_id_reply,
    encode_output_configuration,
    error_reply,
    firmware_rev_reply,
    goto_config,
    goto_measurement,
    hardware_version_reply,
    message_type,
    output_configuration_reply,
    parse_baudrate,
    parse_configuration,
    parse_device_id,
    parse_error,
    parse_firmware_rev,
    parse_hardware_version,
    parse_output_configuration,
    parse_product_code,
    parse_u16,
    parse_u32,
    product_code_reply,
    req_baudrate,
    req_configuration,
    req_data,
    req_device_id,
    req_firmware_rev,
    req_hardware_version,
    req_output_configuration,
    req_product_code,
    reset,
    restore_factory_defaults,
    set_baudrate,
    set_output_configuration,
    set_output_mode,
    set_output_settings,
    set_output_skip_factor,
    set_period,
    set_string_output_type,
    wakeup,
    wakeup_ack,
)
from .messages import parse as parse_message
from .mtdata2 import (
    decode_mtdata2,
    describe_data_id,
    encode_mtdata2,
    encode_packet,
    hex_key,
    iter_packets,
    mtdata2_frame,
)

__all__ = [
    # frames
    "Frame",
    "build_frame",
    "parse_frame",
    "checksum",
    "ErrorPolicy",
    "StreamStats",
    "FrameSplitter",
    "split_stream",
    # MTData2
    "decode_mtdata2",
    "encode_mtdata2",
    "encode_packet",
    "iter_packets",
    "mtdata2_frame",
    "describe_data_id",
    "hex_key",
    "MTData2Batch",
    "decode_mtdata2_stream",
    # legacy MTData
    "LegacyLayout",
    "decode_mtdata",
    "encode_mtdata",
    "mtdata_frame",
    # messages: the table
    "MessageType",
    "Message",
    "Sender",
    "message_type",
    "parse_message",
    "Configuration",
    "FirmwareRevision",
    "HardwareVersion",
    "ErrorReport",
    # host -> MT
    "wakeup_ack",
    "goto_config",
    "goto_measurement",
    "reset",
    "restore_factory_defaults",
    "req_device_id",
    "req_product_code",
    "req_firmware_rev",
    "req_hardware_version",
    "req_configuration",
    "req_baudrate",
    "set_baudrate",
    "req_output_configuration",
    "encode_output_configuration",
    "set_output_configuration",
    "req_data",
    "set_period",
    "set_output_mode",
    "set_output_settings",
    "set_output_skip_factor",
    "set_string_output_type",
    # reply parsers
    "parse_device_id",
    "parse_product_code",
    "parse_firmware_rev",
    "parse_hardware_version",
    "parse_configuration",
    "parse_baudrate",
    "parse_output_configuration",
    "parse_u16",
    "parse_u32",
    "parse_error",
    # MT -> host
    "wakeup",
    "ack",
    "device_id_reply",
    "product_code_reply",
    "firmware_rev_reply",
    "hardware_version_reply",
    "configuration_reply",
    "baudrate_reply",
    "output_configuration_reply",
    "error_reply",
]
