"""The Kobuki serial protocol, framing separate from meaning as in kobuki_core.

- :mod:`~kobuki.protocol.framing`: packets ``AA 55 | LEN | payload | CS``, the sub-payload chain, and
  the :class:`StreamParser` that finds packets in a byte stream;
- :mod:`~kobuki.protocol.records`: the :class:`Record` base of every sub-payload, :func:`encode` and
  :func:`decode`;
- :mod:`~kobuki.protocol.commands`: host -> base sub-payloads and their table :data:`COMMANDS`;
- :mod:`~kobuki.protocol.feedback`: base -> host sub-payloads and their table :data:`FEEDBACK`.

Importers use this package's names (``from kobuki import protocol as p``); the list below is its API.
"""

from kobuki.protocol.commands import (
    COMMANDS,
    BaseControl,
    ControllerGains,
    GeneralPurposeOutput,
    GetControllerGain,
    RequestExtra,
    SetControllerGain,
    Sound,
    SoundSequence,
    decode_commands,
)
from kobuki.protocol.feedback import (
    ADC_V_PER_COUNT,
    BATTERY_EMPTY_V,
    BATTERY_FULL_V,
    FEEDBACK,
    FEEDBACK_NAMES,
    GYRO_DEG_S_PER_DIGIT,
    BasicSensorData,
    CliffADC,
    ControllerInfo,
    Current,
    DockingIR,
    FirmwareVersion,
    GeneralPurposeInput,
    HardwareVersion,
    Inertial,
    RawGyro,
    UniqueDeviceId,
    battery_percent,
    decode_feedback,
)
from kobuki.protocol.framing import (
    HEADER,
    MAX_PAYLOAD_LENGTH,
    MIN_PAYLOAD_LENGTH,
    ParserStats,
    StreamParser,
    checksum,
    frame,
    iter_subpayloads,
    subpayloads_fill,
)
from kobuki.protocol.records import Record, decode, encode

__all__ = [
    # framing
    "HEADER",
    "MIN_PAYLOAD_LENGTH",
    "MAX_PAYLOAD_LENGTH",
    "checksum",
    "frame",
    "iter_subpayloads",
    "subpayloads_fill",
    "ParserStats",
    "StreamParser",
    # records
    "Record",
    "encode",
    "decode",
    # commands
    "COMMANDS",
    "decode_commands",
    "BaseControl",
    "Sound",
    "SoundSequence",
    "RequestExtra",
    "GeneralPurposeOutput",
    "ControllerGains",
    "SetControllerGain",
    "GetControllerGain",
    # feedback
    "FEEDBACK",
    "FEEDBACK_NAMES",
    "decode_feedback",
    "BATTERY_EMPTY_V",
    "BATTERY_FULL_V",
    "ADC_V_PER_COUNT",
    "GYRO_DEG_S_PER_DIGIT",
    "battery_percent",
    "BasicSensorData",
    "DockingIR",
    "Inertial",
    "CliffADC",
    "Current",
    "HardwareVersion",
    "FirmwareVersion",
    "RawGyro",
    "GeneralPurposeInput",
    "UniqueDeviceId",
    "ControllerInfo",
]
