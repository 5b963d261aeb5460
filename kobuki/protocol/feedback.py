"""The Kobuki serial protocol: framing, typed records, and an incremental stream parser.

Framing and meaning are separate, as in kobuki_core:

- A packet on the wire is ``AA 55 | LEN | payload | CS``: LEN counts the payload bytes only and CS is
  the XOR of LEN and every payload byte. :func:`frame` builds one, :class:`StreamParser` finds them in
  a byte stream.
- A payload is a chain of sub-payloads ``ID | LEN | data``. Each kind of sub-payload is one small frozen
  dataclass holding the raw fields exactly as sent (integers, little-endian on the wire) with SI values
  (m, rad, rad/s, V, A) as properties. Every record can be encoded and decoded, so the emulator and the
  driver share one implementation of each direction.

Host -> robot records are in :data:`COMMANDS`, robot -> host records in :data:`FEEDBACK` (the two
directions reuse some ids, so each has its own table).
"""

from __future__ import annotations

import functools
import math
import operator
import struct
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, fields
from typing import ClassVar

HEADER = b"\xaa\x55"

# The smallest payload that can carry a sub-payload (its ID and LEN bytes); anything shorter is
# an impossible length and the candidate packet is rejected.
MIN_PAYLOAD_LENGTH = 2
MAX_PAYLOAD_LENGTH = 255


def checksum(length_and_payload: bytes) -> int:
    """XOR of every byte: the CS a sender appends after LEN and the payload."""
    # Folding the bytes as one big integer keeps this fast in pure Python (a few big-int operations
    # instead of one Python step per byte); the XOR of all bytes is the XOR of the two halves, folded
    # down to one byte.
    n = len(length_and_payload)
    value = int.from_bytes(length_and_payload, "little")
    width = 8 * (1 << max(0, (n - 1).bit_length()))  # bits, a power-of-two number of bytes
    while width > 8:
        width //= 2
        value = (value >> width) ^ (value & ((1 << width) - 1))
    return value


def frame(payload: bytes) -> bytes:
    """One packet on the wire: AA 55, LEN, payload, CS."""
    if not MIN_PAYLOAD_LENGTH <= len(payload) <= MAX_PAYLOAD_LENGTH:
        raise ValueError(f"payload of {len(payload)} bytes cannot be framed (2..255)")
    body = bytes((len(payload),)) + payload
    return HEADER + body + bytes((checksum(body),))


def iter_subpayloads(payload: bytes) -> Iterator[tuple[int, bytes]]:
    """(id, data) of each sub-payload in a payload; stops at a truncated last one."""
    i, n = 0, len(payload)
    while i + 2 <= n:
        end = i + 2 + payload[i + 1]
        if end > n:
            return
        yield payload[i], payload[i + 2 : end]
        i = end


def subpayloads_fill(payload: bytes) -> bool:
    """Whether the sub-payload chain (ID, LEN, data...) ends exactly at the end of the payload."""
    i, n = 0, len(payload)
    while i < n - 1:
        i += 2 + payload[i + 1]
    return i == n


# --------------------------------------------------------------------------------------------------
# Records. Each has ID and NAME; from_data(data) decodes the sub-payload's data bytes (ValueError if
# malformed) and to_data() encodes them. Fixed layouts declare a struct format over their fields in
# order; the few variable ones override the two methods.


@dataclass(frozen=True)
class Record:
    ID: ClassVar[int]
    NAME: ClassVar[str]
    FORMAT: ClassVar[str] = ""

    @classmethod
    def from_data(cls, data: bytes):
        try:
            return cls(*_packer(cls).unpack(data))
        except struct.error as exc:
            raise ValueError(f"{cls.NAME}: {len(data)} data bytes do not fit {cls.FORMAT}") from exc

    def to_data(self) -> bytes:
        return _packer(type(self)).pack(*_field_values(type(self))(self))

    def to_subpayload(self) -> bytes:
        data = self.to_data()
        return bytes((self.ID, len(data))) + data

    def as_dict(self) -> dict:
        """Raw fields and SI properties by name (JSON-ready: bytes become lists, tuples lists)."""
        out = {f.name: _jsonable(getattr(self, f.name)) for f in fields(self)}
        for name in dir(type(self)):
            if isinstance(getattr(type(self), name, None), property):
                out[name] = _jsonable(getattr(self, name))
        return out


# Per record class, built on first use: dataclasses.fields() and struct format parsing cost about as much
# as the packing itself, and the emulator encodes a few hundred records per second of emulated time.
@functools.cache
def _packer(cls: type[Record]) -> struct.Struct:
    return struct.Struct(cls.FORMAT)


@functools.cache
def _field_values(cls: type[Record]):
    """A function record -> tuple of its field values, in declaration order."""
    names = [f.name for f in fields(cls)]
    getter = operator.attrgetter(*names)
    return getter if len(names) > 1 else lambda record: (getter(record),)


def _jsonable(value):
    if isinstance(value, bytes):
        return list(value)
    if isinstance(value, tuple):
        return [_jsonable(v) for v in value]
    return value


# ---- host -> robot commands ------------------------------------------------------------------------


@dataclass(frozen=True)
class BaseControl(Record):
    """Drive command: speed mm/s and turn radius mm (0 straight, 1 pure rotation, > 0 centre on the left)."""

    ID = 1
    NAME = "base_control"
    FORMAT = "<hh"
    speed_mm_s: int
    radius_mm: int


@dataclass(frozen=True)
class Sound(Record):
    """A tone: note = 1 / (frequency_hz * 0.00000275), for duration_ms."""

    ID = 3
    NAME = "sound"
    FORMAT = "<HB"
    NOTE_PERIOD_S: ClassVar[float] = 0.00000275
    note: int
    duration_ms: int

    @classmethod
    def from_frequency(cls, frequency_hz: float, duration_ms: int) -> Sound:
        return cls(round(1.0 / (frequency_hz * cls.NOTE_PERIOD_S)), duration_ms)

    @property
    def frequency_hz(self) -> float:
        return 1.0 / (self.note * self.NOTE_PERIOD_S) if self.note else 0.0


@dataclass(frozen=True)
class SoundSequence(Record):
    """One of the base's built-in tunes."""

    ID = 4
    NAME = "sound_sequence"
    FORMAT = "<B"
    ON: ClassVar[int] = 0
    OFF: ClassVar[int] = 1
    RECHARGE: ClassVar[int] = 2
    BUTTON: ClassVar[int] = 3
    ERROR: ClassVar[int] = 4
    CLEANING_START: ClassVar[int] = 5
    CLEANING_END: ClassVar[int] = 6
    sequence: int


@dataclass(frozen=True)
class RequestExtra(Record):
    """Ask the base to send version and id sub-payloads once."""

    ID = 9
    NAME = "request_extra"
    FORMAT = "<H"
    HARDWARE_VERSION: ClassVar[int] = 0x01
    FIRMWARE_VERSION: ClassVar[int] = 0x02
    UDID: ClassVar[int] = 0x08
    ALL: ClassVar[int] = 0x0B
    flags: int


@dataclass(frozen=True)
class GeneralPurposeOutput(Record):
    """Digital outputs (bits 0-3), power rails (0x10 3.3 V, 0x20 5 V, 0x40 12 V/5 A, 0x80 12 V/1.5 A) and
    LEDs (0x100 LED1 red, 0x200 LED1 green, 0x400 LED2 red, 0x800 LED2 green). Each command sets all bits."""

    ID = 12
    NAME = "general_purpose_output"
    FORMAT = "<H"
    DEFAULT: ClassVar[int] = 0x00F0  # every power rail on, as kobuki_core starts
    flags: int


@dataclass(frozen=True)
class _ControllerGains(Record):
    """Wheel PID gains: type 0 factory / 1 user, P, I, D as gain x 1000."""

    FORMAT = "<BIII"
    gain_type: int
    p: int
    i: int
    d: int

    @property
    def p_gain(self) -> float:
        return self.p / 1000.0

    @property
    def i_gain(self) -> float:
        return self.i / 1000.0

    @property
    def d_gain(self) -> float:
        return self.d / 1000.0


@dataclass(frozen=True)
class SetControllerGain(_ControllerGains):
    ID = 13
    NAME = "set_controller_gain"
    DEFAULT_P: ClassVar[int] = 100000
    DEFAULT_I: ClassVar[int] = 100
    DEFAULT_D: ClassVar[int] = 2000


@dataclass(frozen=True)
class GetControllerGain(Record):
    """Ask for the controller gains (answered with a controller_info sub-payload)."""

    ID = 14
    NAME = "get_controller_gain"
    FORMAT = "<B"
    reserved: int = 0


# ---- robot -> host feedback ------------------------------------------------------------------------

BATTERY_EMPTY_V = 13.2
BATTERY_FULL_V = 16.5
ADC_V_PER_COUNT = 3.3 / 4096  # 12-bit ADC over 0..3.3 V
GYRO_DEG_S_PER_DIGIT = 0.00875


def battery_percent(volts: float) -> float:
    """Charge estimate of the 4S Li-ion pack: 5 + 95 (V - 13.2) / (16.5 - 13.2), clamped 0..100."""
    percent = 5.0 + 95.0 * (volts - BATTERY_EMPTY_V) / (BATTERY_FULL_V - BATTERY_EMPTY_V)
    return min(100.0, max(0.0, percent))


@dataclass(frozen=True)
class BasicSensorData(Record):
    """The core 50 Hz feedback: timestamp, contact sensors, encoders, PWM, buttons, power."""

    ID = 1
    NAME = "basic_sensor_data"
    FORMAT = "<HBBBHHbbBBBB"
    BUMPER_RIGHT: ClassVar[int] = 0x01
    BUMPER_CENTRE: ClassVar[int] = 0x02
    BUMPER_LEFT: ClassVar[int] = 0x04
    WHEEL_DROP_RIGHT: ClassVar[int] = 0x01
    WHEEL_DROP_LEFT: ClassVar[int] = 0x02
    CLIFF_RIGHT: ClassVar[int] = 0x01
    CLIFF_CENTRE: ClassVar[int] = 0x02
    CLIFF_LEFT: ClassVar[int] = 0x04
    DISCHARGING: ClassVar[int] = 0
    DOCKING_CHARGED: ClassVar[int] = 2
    DOCKING_CHARGING: ClassVar[int] = 6
    ADAPTER_CHARGED: ClassVar[int] = 18
    ADAPTER_CHARGING: ClassVar[int] = 22
    timestamp_ms: int  # wraps at 65536
    bumper: int
    wheel_drop: int
    cliff: int
    left_encoder: int  # ticks, count up going forward, wrap at 65536
    right_encoder: int
    left_pwm: int  # signed
    right_pwm: int
    buttons: int  # 0x01 B0, 0x02 B1, 0x04 B2
    charger: int
    battery: int  # 0.1 V
    overcurrent: int  # 0x01 left, 0x02 right

    @property
    def battery_v(self) -> float:
        return self.battery / 10.0

    @property
    def battery_percent(self) -> float:
        return battery_percent(self.battery_v)


@dataclass(frozen=True)
class DockingIR(Record):
    """Docking-station IR signals seen by the right, central and left receivers."""

    ID = 3
    NAME = "docking_ir"
    FORMAT = "<BBB"
    right: int
    central: int
    left: int


@dataclass(frozen=True)
class Inertial(Record):
    """Gyro heading (0.01 deg) and its rate (0.01 deg/s)."""

    ID = 4
    NAME = "inertial"
    FORMAT = "<hh3s"
    angle: int
    angle_rate: int
    unused: bytes = b"\x00\x00\x00"

    @property
    def angle_rad(self) -> float:
        return math.radians(self.angle / 100.0)

    @property
    def angle_rate_rad_s(self) -> float:
        return math.radians(self.angle_rate / 100.0)


@dataclass(frozen=True)
class CliffADC(Record):
    """Cliff sensor readings (12-bit ADC counts)."""

    ID = 5
    NAME = "cliff_adc"
    FORMAT = "<HHH"
    right: int
    centre: int
    left: int

    @property
    def right_v(self) -> float:
        return self.right * ADC_V_PER_COUNT

    @property
    def centre_v(self) -> float:
        return self.centre * ADC_V_PER_COUNT

    @property
    def left_v(self) -> float:
        return self.left * ADC_V_PER_COUNT


@dataclass(frozen=True)
class Current(Record):
    """Wheel motor currents in 10 mA units."""

    ID = 6
    NAME = "current"
    FORMAT = "<BB"
    left: int
    right: int

    @property
    def left_a(self) -> float:
        return self.left * 0.01

    @property
    def right_a(self) -> float:
        return self.right * 0.01


@dataclass(frozen=True)
class _Version(Record):
    """A version as sent: patch, minor, major, then a zero byte. Pre-release firmware sent only
    two bytes (patch, minor), decoded with major 0."""

    FORMAT = "<BBBB"
    patch: int
    minor: int
    major: int
    reserved: int = 0

    @classmethod
    def from_data(cls, data: bytes):
        if len(data) == 2:
            return cls(data[0], data[1], 0)
        return super().from_data(data)

    @property
    def text(self) -> str:
        return f"{self.major}.{self.minor}.{self.patch}"


@dataclass(frozen=True)
class HardwareVersion(_Version):
    ID = 10
    NAME = "hardware_version"


@dataclass(frozen=True)
class FirmwareVersion(_Version):
    ID = 11
    NAME = "firmware_version"


@dataclass(frozen=True)
class RawGyro(Record):
    """Raw gyro samples (2 or 3 per packet) of (x, y, z) in the sensor's axes, 0.00875 deg/s per digit.

    On the wire: frame id, count = 3 x samples, then each sample as three int16."""

    ID = 13
    NAME = "raw_gyro"
    frame_id: int
    samples: tuple[tuple[int, int, int], ...] = field(default=())

    @classmethod
    def from_data(cls, data: bytes):
        if len(data) < 2 or data[1] % 3 or len(data) != 2 + 2 * data[1]:
            raise ValueError(f"raw_gyro: {len(data)} data bytes do not hold {data[1:2]} values")
        values = struct.unpack(f"<{data[1]}h", data[2:])
        return cls(data[0], tuple(values[k : k + 3] for k in range(0, len(values), 3)))

    def to_data(self) -> bytes:
        values = [v for sample in self.samples for v in sample]
        return struct.pack(f"<BB{len(values)}h", self.frame_id, len(values), *values)

    @property
    def samples_rad_s(self) -> tuple[tuple[float, float, float], ...]:
        """Samples as angular rates in the robot frame: x = -y_raw, y = x_raw, z = z_raw (rad/s)."""
        k = math.radians(GYRO_DEG_S_PER_DIGIT)
        return tuple((-y * k, x * k, z * k) for x, y, z in self.samples)


@dataclass(frozen=True)
class GeneralPurposeInput(Record):
    """Digital inputs (bits 0-3) and four 12-bit analog inputs."""

    ID = 16
    NAME = "general_purpose_input"
    digital_in: int
    analog: tuple[int, int, int, int] = (0, 0, 0, 0)
    unused: tuple[int, int, int] = (0, 0, 0)

    @classmethod
    def from_data(cls, data: bytes):
        if len(data) != 16:
            raise ValueError(f"general_purpose_input: {len(data)} data bytes, expected 16")
        values = struct.unpack("<8H", data)
        return cls(values[0], values[1:5], values[5:8])

    def to_data(self) -> bytes:
        return struct.pack("<8H", self.digital_in, *self.analog, *self.unused)

    @property
    def analog_v(self) -> tuple[float, ...]:
        return tuple(a * ADC_V_PER_COUNT for a in self.analog)


@dataclass(frozen=True)
class UniqueDeviceId(Record):
    """The base's 96-bit unique id as three uint32."""

    ID = 19
    NAME = "unique_device_id"
    FORMAT = "<III"
    udid0: int
    udid1: int
    udid2: int

    @property
    def text(self) -> str:
        return f"{self.udid0:08X}-{self.udid1:08X}-{self.udid2:08X}"


@dataclass(frozen=True)
class ControllerInfo(_ControllerGains):
    ID = 21
    NAME = "controller_info"


def _table(*kinds: type[Record]) -> dict[int, type[Record]]:
    return {kind.ID: kind for kind in kinds}


COMMANDS: Mapping[int, type[Record]] = _table(
    BaseControl,
    Sound,
    SoundSequence,
    RequestExtra,
    GeneralPurposeOutput,
    SetControllerGain,
    GetControllerGain,
)
FEEDBACK: Mapping[int, type[Record]] = _table(
    BasicSensorData,
    DockingIR,
    Inertial,
    CliffADC,
    Current,
    HardwareVersion,
    FirmwareVersion,
    RawGyro,
    GeneralPurposeInput,
    UniqueDeviceId,
    ControllerInfo,
)
FEEDBACK_NAMES: tuple[str, ...] = tuple(kind.NAME for kind in FEEDBACK.values())


def encode(*records: Record) -> bytes:
    """A framed packet carrying the records' sub-payloads in order."""
    return frame(b"".join(record.to_subpayload() for record in records))


def decode(payload: bytes, kinds: Mapping[int, type[Record]]) -> list[Record]:
    """The records of a payload. Unknown ids are skipped by their length, malformed ones dropped."""
    records = []
    for kind_id, data in iter_subpayloads(payload):
        kind = kinds.get(kind_id)
        if kind is None:
            continue
        try:
            records.append(kind.from_data(data))
        except ValueError:
            continue
    return records


def decode_feedback(payload: bytes) -> dict[str, Record]:
    """Feedback records of one packet by sub-payload name."""
    return {record.NAME: record for record in decode(payload, FEEDBACK)}


def decode_commands(payload: bytes) -> list[Record]:
    """Command records of one packet, in order."""
    return decode(payload, COMMANDS)


# --------------------------------------------------------------------------------------------------
# Stream parsing


@dataclass
class ParserStats:
    packets: int = 0  # accepted packets
    rejected_packets: int = 0  # candidates (header + LEN) refused: bad checksum or impossible length
    rejected_bytes: int = 0  # bytes dropped: garbage between packets and refused candidates' bytes


class StreamParser:
    """Finds packets in a byte stream fed in chunks of any size; never raises on any input.

    A candidate starts at AA 55 and is valid when its checksum holds and its sub-payload chain fills
    LEN exactly. A refused candidate loses only its first byte: the search resumes right after it, so a
    good packet that starts inside refused bytes (e.g. after a packet cut short) is still found.

    While in step (each candidate starting where the last accepted packet ended) a valid candidate is
    accepted at once. Out of step (at the start, after garbage or a refusal), a valid candidate that
    contains the start of another complete valid packet is refused too: it is far likelier to be
    garbage that passed the 8-bit checksum by chance than a real packet, and accepting it would
    swallow the good packet inside it.

    Bytes held while waiting for a candidate's remainder are counted nowhere yet (pending_bytes).
    """

    def __init__(self) -> None:
        self._buffer = bytearray()
        self._in_step = False
        self.stats = ParserStats()

    @property
    def pending_bytes(self) -> int:
        return len(self._buffer)

    @staticmethod
    def _valid_at(buffer: bytearray, start: int) -> int:
        """End of the valid packet starting at ``start`` (header checked by the caller), 0 if it is not
        valid, -1 if it is not complete yet."""
        if len(buffer) - start < 3:
            return -1
        length = buffer[start + 2]
        if length < MIN_PAYLOAD_LENGTH:
            return 0
        end = start + 4 + length
        if end > len(buffer):
            return -1
        body = bytes(buffer[start + 2 : end])  # LEN, payload, CS
        return end if checksum(body) == 0 and subpayloads_fill(body[1:-1]) else 0

    def _contains_valid_packet(self, buffer: bytearray, start: int, end: int) -> bool:
        inner = buffer.find(HEADER, start + 1, end)
        while inner >= 0:
            if self._valid_at(buffer, inner) > 0:
                return True
            inner = buffer.find(HEADER, inner + 1, end)
        return False

    def feed(self, data: bytes) -> list[bytes]:
        """Append a chunk; return the payloads of the packets it completes, in stream order."""
        buffer = self._buffer
        buffer += data
        stats = self.stats
        payloads = []
        n = len(buffer)
        pos = 0
        while True:
            start = buffer.find(HEADER, pos)
            if start < 0:
                # Keep a trailing AA: it may be the first half of a header.
                keep_from = n - 1 if n > pos and buffer[n - 1] == 0xAA else n
                if keep_from > pos:
                    stats.rejected_bytes += keep_from - pos
                    self._in_step = False
                pos = keep_from
                break
            if start > pos:
                stats.rejected_bytes += start - pos
                self._in_step = False
            pos = start
            end = self._valid_at(buffer, start)
            if end < 0:
                break
            if end > 0 and (self._in_step or not self._contains_valid_packet(buffer, start, end)):
                payloads.append(bytes(buffer[start + 3 : end - 1]))
                stats.packets += 1
                self._in_step = True
                pos = end
                continue
            stats.rejected_packets += 1
            stats.rejected_bytes += 1
            self._in_step = False
            pos = start + 1
        del buffer[:pos]
        return payloads
