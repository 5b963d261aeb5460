"""Framing: the checksum, frame(), and the stream parser fuzzed (split points, garbage, refused packets)."""

from __future__ import annotations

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


# ---- stream parser -----------------------------------------------------------------------------------

UINT16 = st.integers(0, 0xFFFF)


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
