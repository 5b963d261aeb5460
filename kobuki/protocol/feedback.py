"""Feedback: the sub-payloads the base streams (50 Hz sensor data) or sends when asked (versions, id, gains).

Each record holds the raw fields as sent and offers SI values (V, A, rad, rad/s) as properties;
:func:`battery_percent` turns the battery voltage into a charge estimate. :data:`FEEDBACK` is the
decoding table of this direction and :func:`decode_feedback` reads one packet's records by name.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field

from kobuki.protocol.commands import ControllerGains
from kobuki.protocol.records import Record, by_id, decode, scaled

BATTERY_EMPTY_V = 13.2
BATTERY_FULL_V = 16.5
ADC_V_PER_COUNT = 3.3 / 4096  # 12-bit ADC over 0..3.3 V
GYRO_DEG_S_PER_DIGIT = 0.00875


def battery_percent(volts: float) -> float:
    """Charge estimate of the 4S Li-ion pack: 5 + 95 (V - 13.2) / (16.5 - 13.2), clamped 0..100."""
    percent = 5.0 + 95.0 * (volts - BATTERY_EMPTY_V) / (BATTERY_FULL_V - BATTERY_EMPTY_V)
    return min(100.0, max(0.0, percent))


@dataclass(frozen=True)
class BasicSensorData(Record, id=1, name="basic_sensor_data", format="<HBBBHHbbBBBB"):
    """The core 50 Hz feedback: timestamp, contact sensors, encoders, PWM, buttons, power."""

    # Bits of the bumper, wheel_drop and cliff masks, and the charger states.
    BUMPER_RIGHT, BUMPER_CENTRE, BUMPER_LEFT = 0x01, 0x02, 0x04
    WHEEL_DROP_RIGHT, WHEEL_DROP_LEFT = 0x01, 0x02
    CLIFF_RIGHT, CLIFF_CENTRE, CLIFF_LEFT = 0x01, 0x02, 0x04
    DISCHARGING, DOCKING_CHARGED, DOCKING_CHARGING, ADAPTER_CHARGED, ADAPTER_CHARGING = 0, 2, 6, 18, 22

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
class DockingIR(Record, id=3, name="docking_ir", format="<BBB"):
    """Docking-station IR signals seen by the right, central and left receivers."""

    right: int
    central: int
    left: int


@dataclass(frozen=True)
class Inertial(Record, id=4, name="inertial", format="<hh3s"):
    """Gyro heading (0.01 deg) and its rate (0.01 deg/s)."""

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
class CliffADC(Record, id=5, name="cliff_adc", format="<HHH"):
    """Cliff sensor readings (12-bit ADC counts)."""

    right: int
    centre: int
    left: int

    right_v = scaled("right", ADC_V_PER_COUNT)
    centre_v = scaled("centre", ADC_V_PER_COUNT)
    left_v = scaled("left", ADC_V_PER_COUNT)


@dataclass(frozen=True)
class Current(Record, id=6, name="current", format="<BB"):
    """Wheel motor currents in 10 mA units."""

    left: int
    right: int

    left_a = scaled("left", 0.01)
    right_a = scaled("right", 0.01)


@dataclass(frozen=True)
class _Version(Record, format="<BBBB"):
    """A version as sent: patch, minor, major, then a zero byte. Pre-release firmware sent only
    two bytes (patch, minor), decoded with major 0."""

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
class HardwareVersion(_Version, id=10, name="hardware_version"):
    """The board's hardware version (answer to request-extra)."""


@dataclass(frozen=True)
class FirmwareVersion(_Version, id=11, name="firmware_version"):
    """The firmware version (answer to request-extra); the driver needs major 1."""


@dataclass(frozen=True)
class RawGyro(Record, id=13, name="raw_gyro"):
    """Raw gyro samples (2 or 3 per packet) of (x, y, z) in the sensor's axes, 0.00875 deg/s per digit.

    On the wire: frame id, count = 3 x samples, then each sample as three int16."""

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
class GeneralPurposeInput(Record, id=16, name="general_purpose_input"):
    """Digital inputs (bits 0-3) and four 12-bit analog inputs."""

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
class UniqueDeviceId(Record, id=19, name="unique_device_id", format="<III"):
    """The base's 96-bit unique id as three uint32."""

    udid0: int
    udid1: int
    udid2: int

    @property
    def text(self) -> str:
        return f"{self.udid0:08X}-{self.udid1:08X}-{self.udid2:08X}"


@dataclass(frozen=True)
class ControllerInfo(ControllerGains, id=21, name="controller_info"):
    """The wheel PID gains in use (answer to get-controller-gain)."""


FEEDBACK: Mapping[int, type[Record]] = by_id(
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


def decode_feedback(payload: bytes) -> dict[str, Record]:
    """Feedback records of one packet by sub-payload name."""
    return {record.NAME: record for record in decode(payload, FEEDBACK)}
