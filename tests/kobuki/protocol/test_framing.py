"""Wire protocol: byte-exact vectors from the reference, round trips of every record, parser fuzzing."""

from __future__ import annotations

import struct
from functools import reduce

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kobuki import protocol as p


def xor(data: bytes) -> int:
    return reduce(lambda a, b: a ^ b, data, 0)


def packet(payload: bytes) -> bytes:
    """Framing written out independently of the module under test."""
    return b"\xaa\x55" + bytes([len(payload)]) + payload + bytes([xor(bytes([len(payload)]) + payload)])


@given(st.binary(max_size=300))
@settings(max_examples=300, deadline=None)
def test_checksum_is_the_xor_of_every_byte(data):
    assert p.checksum(data) == xor(data)


def test_frame_refuses_payloads_that_cannot_be_framed():
    with pytest.raises(ValueError):
        p.frame(b"\x01")
    with pytest.raises(ValueError):
        p.frame(bytes(256))
    assert p.frame(bytes(255))[2] == 255


# ---- byte-exact vectors ------------------------------------------------------------------------------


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


def test_basic_sensor_data_layout():
    data = bytes.fromhex("34 12 04 02 01 FE FF 02 01 F6 0A 02 06 A5 01")
    record = p.decode_feedback(packet(bytes([1, 15]) + data)[3:-1])["basic_sensor_data"]
    assert record == p.BasicSensorData(
        timestamp_ms=0x1234,
        bumper=4,
        wheel_drop=2,
        cliff=1,
        left_encoder=0xFFFE,
        right_encoder=0x0102,
        left_pwm=-10,
        right_pwm=10,
        buttons=2,
        charger=6,
        battery=0xA5,
        overcurrent=1,
    )
    assert record.battery_v == pytest.approx(16.5)
    assert record.battery_percent == pytest.approx(100.0)


def test_feedback_layouts():
    payload = bytes.fromhex(
        "03 03 01 02 04"  # docking IR right, central, left
        "04 07 10 27 F0 D8 00 00 00"  # inertial: angle 100.00 deg, rate -100.00 deg/s
        "05 06 01 00 02 00 FF 0F"  # cliff ADC
        "06 02 0A 14"  # current 0.1 A, 0.2 A
        "0D 0E 07 06 01 00 02 00 03 00 FF FF 00 00 FF 7F"  # raw gyro, 2 samples
        "10 10 05 00 01 00 02 00 03 00 04 00 00 00 00 00 00 00"  # GPI
        "0A 04 03 02 01 00"  # hardware 1.2.3
        "0B 04 00 02 01 00"  # firmware 1.2.0
        "13 0C 01 00 00 00 02 00 00 00 03 00 00 00"  # UDID
        "15 0D 00 A0 86 01 00 64 00 00 00 D0 07 00 00"  # controller info
    )
    records = p.decode_feedback(payload)
    assert records["docking_ir"] == p.DockingIR(1, 2, 4)
    assert records["inertial"].angle == 10000 and records["inertial"].angle_rate == -10000
    assert records["inertial"].angle_rad == pytest.approx(1.7453292519943295)
    assert records["cliff_adc"] == p.CliffADC(1, 2, 4095)
    assert (records["current"].left_a, records["current"].right_a) == pytest.approx((0.1, 0.2))
    assert records["raw_gyro"] == p.RawGyro(7, ((1, 2, 3), (-1, 0, 32767)))
    x, y, z = records["raw_gyro"].samples_rad_s[0]
    k = 0.00875 * 3.141592653589793 / 180
    assert (x, y, z) == pytest.approx((-2 * k, 1 * k, 3 * k))
    assert records["general_purpose_input"] == p.GeneralPurposeInput(5, (1, 2, 3, 4))
    assert records["hardware_version"].text == "1.2.3"
    assert records["firmware_version"] == p.FirmwareVersion(patch=0, minor=2, major=1)
    assert records["unique_device_id"] == p.UniqueDeviceId(1, 2, 3)
    assert records["controller_info"] == p.ControllerInfo(0, 100000, 100, 2000)


def test_old_two_byte_hardware_version():
    assert p.decode_feedback(bytes.fromhex("0A 02 04 03"))["hardware_version"] == p.HardwareVersion(4, 3, 0)


def test_unknown_and_malformed_subpayloads_are_skipped():
    cliff = p.CliffADC(10, 20, 30).to_subpayload()
    unknown, malformed_current = bytes.fromhex("63 03 AA 55 00"), bytes.fromhex("06 01 00")
    payload = unknown + cliff + malformed_current + p.DockingIR(1, 1, 1).to_subpayload()
    records = p.decode_feedback(payload)
    assert set(records) == {"cliff_adc", "docking_ir"}  # 0x63 unknown, current with 1 byte malformed


def test_tables_cover_the_reference():
    assert sorted(p.COMMANDS) == [1, 3, 4, 9, 12, 13, 14]
    assert sorted(p.FEEDBACK) == [1, 3, 4, 5, 6, 10, 11, 13, 16, 19, 21]


# ---- round trips -------------------------------------------------------------------------------------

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


# ---- stream parser -----------------------------------------------------------------------------------


def feedback_packet(timestamp_ms: int, left_encoder: int = 0) -> bytes:
    basic = p.BasicSensorData(timestamp_ms, 0, 0, 0, left_encoder, 0x55AA, -3, 3, 0, 0, 160, 0)
    return p.encode(basic, p.Inertial(-1234, 55), p.RawGyro(1, ((0xAA55 - 0x10000, 0x55AA, 0),) * 2))


def feed_all(parser: p.StreamParser, chunks) -> list[bytes]:
    return [payload for chunk in chunks for payload in parser.feed(chunk)]


def test_payloads_containing_the_header_at_every_split_point():
    packets = [feedback_packet(t, left_encoder=0x55AA) for t in (0xAA55, 0x55AA, 7)]
    assert all(b"\xaa\x55" in pk[2:] for pk in packets)
    stream = b"".join(packets)
    expected = [pk[3:-1] for pk in packets]
    for split in range(len(stream) + 1):
        parser = p.StreamParser()
        assert feed_all(parser, [stream[:split], stream[split:]]) == expected
        assert parser.stats.rejected_bytes == 0 and parser.stats.rejected_packets == 0
    parser = p.StreamParser()
    assert feed_all(parser, [bytes([b]) for b in stream]) == expected


def test_bad_checksum_and_cut_short_packets_do_not_hide_the_next_packet():
    good = [feedback_packet(t, left_encoder=0x55AA) for t in range(4)]
    bad_checksum = good[0][:-1] + bytes([good[0][-1] ^ 0xFF])
    cut_short = good[1][: len(good[1]) // 2]
    header_inside = bytes.fromhex("AA 55 50") + good[2]  # a LEN that reaches past the good packet
    stream = bad_checksum + good[0] + cut_short + good[1] + header_inside + good[3] + b"\xaa"
    parser = p.StreamParser()
    got = feed_all(parser, [stream])
    # A candidate is judged once LEN + 4 bytes are in: the long one holds the last packets until then.
    got += parser.feed(bytes(300))
    assert got == [pk[3:-1] for pk in good]
    assert parser.stats.packets == 4
    assert parser.stats.rejected_packets >= 3


def test_impossible_lengths_are_rejected():
    parser = p.StreamParser()
    good = feedback_packet(1)
    assert parser.feed(bytes.fromhex("AA 55 00 00 AA 55 01 07 07") + good) == [good[3:-1]]
    assert parser.stats.rejected_packets == 2
    # A checksum that holds but a sub-payload chain that overruns LEN: refused as well.
    chain_overrun = packet(bytes.fromhex("01 09 00 00"))
    assert parser.feed(chain_overrun + good) == [good[3:-1]]


@st.composite
def noisy_stream(draw):
    """Good packets with garbage (no 0xAA, so it cannot start a candidate) and refused packets between."""
    pieces, expected = [], []
    for _ in range(draw(st.integers(1, 6))):
        kind = draw(st.sampled_from(["good", "garbage", "bad_checksum", "cut_short"]))
        pk = feedback_packet(draw(UINT16), draw(UINT16))
        if kind == "good":
            pieces.append(pk)
            expected.append(pk[3:-1])
        elif kind == "garbage":
            pieces.append(draw(st.binary(max_size=40)).replace(b"\xaa", b"\x00"))
        elif kind == "bad_checksum":
            pieces.append(pk[:-1] + bytes([pk[-1] ^ draw(st.integers(1, 255))]))
        else:
            pieces.append(pk[: draw(st.integers(1, len(pk) - 1))])
    stream = b"".join(pieces)
    cuts = sorted(draw(st.lists(st.integers(0, len(stream)), max_size=8)))
    chunks = [stream[a:b] for a, b in zip([0, *cuts], [*cuts, len(stream)], strict=True)]
    return chunks, expected


@given(noisy_stream())
@settings(max_examples=300, deadline=None, derandomize=True)
def test_every_intact_packet_is_recovered(case):
    chunks, expected = case
    parser = p.StreamParser()
    got = feed_all(parser, chunks)
    # A refused packet's inner header may announce up to 255 bytes, holding later packets until that
    # many more arrive: the stream goes on with more good packets.
    more = [feedback_packet(0xFFFF - i) for i in range(7)]
    got += feed_all(parser, more)
    assert got == expected + [pk[3:-1] for pk in more]


@given(st.lists(st.binary(max_size=300), max_size=10))
@settings(max_examples=300, deadline=None)
def test_random_bytes_never_raise_and_every_byte_is_accounted(chunks):
    parser = p.StreamParser()
    payloads = feed_all(parser, chunks)
    accepted_bytes = sum(len(payload) + 4 for payload in payloads)
    total = sum(len(c) for c in chunks)
    assert accepted_bytes + parser.stats.rejected_bytes + parser.pending_bytes == total
    for payload in payloads:
        assert xor(bytes([len(payload)]) + payload) == xor(packet(payload)[-1:])
        assert p.subpayloads_fill(payload)
        p.decode_feedback(payload)
        p.decode_commands(payload)
