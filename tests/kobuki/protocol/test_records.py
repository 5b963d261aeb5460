"""Records: hypothesis round trips of every record through its data, a packet and the decoder; what
decoding skips."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kobuki import protocol as p


def test_unknown_and_malformed_subpayloads_are_skipped():
    cliff = p.CliffADC(10, 20, 30).to_subpayload()
    unknown, malformed_current = bytes.fromhex("63 03 AA 55 00"), bytes.fromhex("06 01 00")
    payload = unknown + cliff + malformed_current + p.DockingIR(1, 1, 1).to_subpayload()
    records = p.decode_feedback(payload)
    assert set(records) == {"cliff_adc", "docking_ir"}  # 0x63 unknown, current with 1 byte malformed


FORMAT_STRATEGIES = {
    "B": st.integers(0, 0xFF),
    "b": st.integers(-0x80, 0x7F),
    "H": st.integers(0, 0xFFFF),
    "h": st.integers(-0x8000, 0x7FFF),
    "I": st.integers(0, 0xFFFFFFFF),
    "3s": st.binary(min_size=3, max_size=3),
}
INT16 = FORMAT_STRATEGIES["h"]
UINT16 = FORMAT_STRATEGIES["H"]


def record_strategy(kind):
    if kind is p.RawGyro:
        sample = st.tuples(INT16, INT16, INT16)
        samples = st.lists(sample, min_size=0, max_size=3).map(tuple)
        return st.builds(p.RawGyro, FORMAT_STRATEGIES["B"], samples)
    if kind is p.GeneralPurposeInput:
        return st.builds(kind, UINT16, st.tuples(*[UINT16] * 4), st.tuples(*[UINT16] * 3))
    codes = [c for c in struct.Struct(kind.FORMAT).format.lstrip("<").replace("3s", "S")]
    return st.builds(kind, *[FORMAT_STRATEGIES["3s" if c == "S" else c] for c in codes])


ALL_KINDS = sorted({*p.COMMANDS.values(), *p.FEEDBACK.values()}, key=lambda k: k.__name__)


@pytest.mark.parametrize("kind", ALL_KINDS, ids=lambda k: k.__name__)
@given(data=st.data())
@settings(max_examples=60, deadline=None)
def test_record_round_trip(kind, data):
    record = data.draw(record_strategy(kind))
    assert kind.from_data(record.to_data()) == record
    table = p.COMMANDS if kind.ID in p.COMMANDS and p.COMMANDS[kind.ID] is kind else p.FEEDBACK
    parser = p.StreamParser()
    (payload,) = parser.feed(p.encode(record))
    assert p.decode(payload, table) == [record]
