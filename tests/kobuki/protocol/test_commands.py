"""Command sub-payloads: byte-exact vectors from the reference, every layout, the table of ids."""

from __future__ import annotations

import pytest

from kobuki import protocol as p


@pytest.mark.parametrize(
    "record, wire",
    [
        (p.BaseControl(100, 0), "AA 55 06 01 04 64 00 00 00 67"),
        (p.BaseControl(-100, 0), "AA 55 06 01 04 9C FF 00 00 60"),
        (p.BaseControl(0, 0), "AA 55 06 01 04 00 00 00 00 03"),
        (p.BaseControl(115, 1), "AA 55 06 01 04 73 00 01 00 71"),
        (p.RequestExtra(p.RequestExtra.ALL), "AA 55 04 09 02 0B 00 04"),
        (p.GetControllerGain(), "AA 55 03 0E 01 00 0C"),
    ],
)
def test_reference_command_vectors(record, wire):
    assert p.encode(record) == bytes.fromhex(wire)


def test_every_command_layout():
    # Layouts from the reference table, written out byte by byte.
    assert p.Sound(0x1234, 200).to_subpayload() == bytes.fromhex("03 03 34 12 C8")
    assert p.SoundSequence(p.SoundSequence.BUTTON).to_subpayload() == bytes.fromhex("04 01 03")
    assert p.GeneralPurposeOutput(0x0AF0).to_subpayload() == bytes.fromhex("0C 02 F0 0A")
    assert p.SetControllerGain(1, 100000, 100, 2000).to_subpayload() == bytes.fromhex(
        "0D 0D 01 A0 86 01 00 64 00 00 00 D0 07 00 00"
    )
    assert p.Sound.from_frequency(440.0, 100).note == round(1 / (440 * 0.00000275))


def test_the_command_table_covers_the_reference():
    assert sorted(p.COMMANDS) == [1, 3, 4, 9, 12, 13, 14]
