"""Commands: the sub-payloads the host sends the base (drive, sounds, requests, outputs, gains).

The firmware keeps executing the last :class:`BaseControl` forever; the driver's keepalive and command
timeout are what make that safe. :data:`COMMANDS` is the decoding table of this direction (the base's
feedback reuses some of the same ids for other sub-payloads).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from kobuki.protocol.records import Record, by_id, decode


@dataclass(frozen=True)
class BaseControl(Record, id=1, name="base_control", format="<hh"):
    """Drive command: speed mm/s and turn radius mm (0 straight, 1 pure rotation, > 0 centre on the left)."""

    speed_mm_s: int
    radius_mm: int


@dataclass(frozen=True)
class Sound(Record, id=3, name="sound", format="<HB"):
    """A tone: note = 1 / (frequency_hz * 0.00000275), for duration_ms."""

    NOTE_PERIOD_S = 0.00000275
    note: int
    duration_ms: int

    @classmethod
    def from_frequency(cls, frequency_hz: float, duration_ms: int) -> Sound:
        return cls(round(1.0 / (frequency_hz * cls.NOTE_PERIOD_S)), duration_ms)

    @property
    def frequency_hz(self) -> float:
        return 1.0 / (self.note * self.NOTE_PERIOD_S) if self.note else 0.0


@dataclass(frozen=True)
class SoundSequence(Record, id=4, name="sound_sequence", format="<B"):
    """One of the base's built-in tunes."""

    ON, OFF, RECHARGE, BUTTON, ERROR, CLEANING_START, CLEANING_END = range(7)  # the tunes, by number
    sequence: int


@dataclass(frozen=True)
class RequestExtra(Record, id=9, name="request_extra", format="<H"):
    """Ask the base to send version and id sub-payloads once."""

    HARDWARE_VERSION, FIRMWARE_VERSION, UDID = 0x01, 0x02, 0x08  # flag bits
    ALL = HARDWARE_VERSION | FIRMWARE_VERSION | UDID
    flags: int


@dataclass(frozen=True)
class GeneralPurposeOutput(Record, id=12, name="general_purpose_output", format="<H"):
    """Digital outputs (bits 0-3), power rails (0x10 3.3 V, 0x20 5 V, 0x40 12 V/5 A, 0x80 12 V/1.5 A) and
    LEDs (0x100 LED1 red, 0x200 LED1 green, 0x400 LED2 red, 0x800 LED2 green). Each command sets all bits."""

    DEFAULT = 0x00F0  # every power rail on, as kobuki_core starts
    flags: int


@dataclass(frozen=True)
class ControllerGains(Record, format="<BIII"):
    """Wheel PID gains: type 0 factory / 1 user, P, I, D as gain x 1000."""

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
class SetControllerGain(ControllerGains, id=13, name="set_controller_gain"):
    """Set the wheel PID gains."""

    DEFAULT_P, DEFAULT_I, DEFAULT_D = 100000, 100, 2000  # the firmware's factory gains, x 1000


@dataclass(frozen=True)
class GetControllerGain(Record, id=14, name="get_controller_gain", format="<B"):
    """Ask for the controller gains (answered with a controller_info sub-payload)."""

    reserved: int = 0


COMMANDS: Mapping[int, type[Record]] = by_id(
    BaseControl,
    Sound,
    SoundSequence,
    RequestExtra,
    GeneralPurposeOutput,
    SetControllerGain,
    GetControllerGain,
)


def decode_commands(payload: bytes) -> list[Record]:
    """Command records of one packet, in order."""
    return decode(payload, COMMANDS)
