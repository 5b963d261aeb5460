"""Records: the base type of every sub-payload, its packing, and encoding and decoding whole packets.

Each kind of sub-payload is one small frozen dataclass (in :mod:`kobuki.protocol.commands` and
:mod:`kobuki.protocol.feedback`) holding the raw fields exactly as sent (integers, little-endian on the
wire) with SI values (m, rad, rad/s, V, A) as properties. ``from_data(data)`` decodes a sub-payload's
data bytes (ValueError if malformed) and ``to_data()`` encodes them, so the emulator and the driver
share one implementation of each direction. The few variable layouts override the two methods.
"""

from __future__ import annotations

import functools
import operator
import struct
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import ClassVar

from kobuki.protocol.framing import frame, iter_subpayloads


@dataclass(frozen=True)
class Record:
    """A sub-payload. A subclass states its wire identity in its class line, e.g.
    ``class BaseControl(Record, id=1, name="base_control", format="<hh")``: the sub-payload ID, the
    name it is known by (the driver's ``latest(name)``, monitor's JSON keys) and, for a fixed layout, the
    struct format of its fields in declaration order."""

    ID: ClassVar[int]
    NAME: ClassVar[str]
    FORMAT: ClassVar[str] = ""

    def __init_subclass__(cls, *, id: int | None = None, name: str | None = None, format: str | None = None):
        super().__init_subclass__()
        if id is not None:
            cls.ID = id
        if name is not None:
            cls.NAME = name
        if format is not None:
            cls.FORMAT = format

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


def scaled(field_name: str, unit_per_count: float) -> property:
    """A read-only SI value of a record: its raw field ``field_name`` times the unit per count."""
    return property(lambda record: getattr(record, field_name) * unit_per_count)


def by_id(*kinds: type[Record]) -> dict[int, type[Record]]:
    """A decoding table: record class by sub-payload id."""
    return {kind.ID: kind for kind in kinds}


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
