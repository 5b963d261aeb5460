"""Framing: packets on the wire and the sub-payload chain inside them, knowing nothing of their meaning.

A packet is ``AA 55 | LEN | payload | CS``: LEN counts the payload bytes only and CS is the XOR of LEN
and every payload byte. :func:`frame` builds one, :class:`StreamParser` finds them in a byte stream.
A payload is a chain of sub-payloads ``ID | LEN | data``; :func:`iter_subpayloads` walks it.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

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
