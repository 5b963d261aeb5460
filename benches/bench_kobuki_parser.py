"""Kobuki stream parser throughput (MB/s) and decode cost per packet, pure Python.

Run: python benches/bench_kobuki_parser.py. The goal (fast enough to replay captures) and the figures
measured are in docs/kobuki.md, "Benchmark".
"""

from __future__ import annotations

import platform
import random
import time

from kobuki import protocol as p
from kobuki.emulator import KobukiEmulator

PACKETS = 20000


def encode_us(packets: int) -> float:
    """The emulator's cost of one feedback packet (build 7 records, encode, frame), us."""
    emulator = KobukiEmulator(stepped=True)
    start = time.perf_counter()
    for _ in range(packets):
        emulator.feedback_packet()
    return (time.perf_counter() - start) / packets * 1e6


def base_stream(packets: int) -> list[bytes]:
    """Packets exactly as the emulator streams them (2 or 3 raw gyro samples each)."""
    emulator = KobukiEmulator(stepped=True)
    out = []
    for _ in range(packets):
        emulator.step(0.02)
        out.append(emulator.feedback_packet())
    return out


def noisy(packets: list[bytes], seed: int = 0) -> bytes:
    """1 % of packets with a bad checksum, 1 % cut short, and garbage bursts after 1 %."""
    rng = random.Random(seed)
    pieces = []
    for packet in packets:
        roll = rng.random()
        if roll < 0.01:
            packet = packet[:-1] + bytes((packet[-1] ^ 0x5A,))
        elif roll < 0.02:
            packet = packet[: rng.randrange(1, len(packet))]
        pieces.append(packet)
        if rng.random() < 0.01:
            pieces.append(rng.randbytes(rng.randrange(1, 64)))
    return b"".join(pieces)


def parse_rate(stream: bytes, chunk: int, repeats: int = 3) -> tuple[float, int]:
    """Best MB/s over a few runs, and the packets found."""
    best = 0.0
    for _ in range(repeats):
        parser = p.StreamParser()
        found = 0
        start = time.perf_counter()
        for i in range(0, len(stream), chunk):
            found += len(parser.feed(stream[i : i + chunk]))
        elapsed = time.perf_counter() - start
        best = max(best, len(stream) / elapsed / 1e6)
    return best, found


def main() -> None:
    packets = base_stream(PACKETS)
    clean = b"".join(packets)
    print(f"machine: {platform.machine()}, Python {platform.python_version()}")
    print(
        f"stream: {PACKETS} base packets, {len(clean) / 1e6:.2f} MB, mean {len(clean) / PACKETS:.1f} B/packet"
    )
    for chunk in (4096, 256, 64):
        rate, found = parse_rate(clean, chunk)
        print(f"parse, clean stream, {chunk:>4} B reads: {rate:6.2f} MB/s ({found} packets)")
    dirty = noisy(packets)
    rate, found = parse_rate(dirty, 4096)
    print(f"parse, noisy stream, 4096 B reads: {rate:6.2f} MB/s ({found} packets)")

    payloads = p.StreamParser().feed(clean)
    start = time.perf_counter()
    for payload in payloads:
        p.decode_feedback(payload)
    decode_us = (time.perf_counter() - start) / len(payloads) * 1e6
    print(f"decode_feedback: {decode_us:.1f} us/packet (7 sub-payloads into typed records)")
    print(f"feedback_packet (emulator: 7 records built, encoded, framed): {encode_us(PACKETS):.1f} us/packet")
    parse_us = len(clean) / PACKETS / parse_rate(clean, 4096)[0]
    print(
        f"parse + decode: {parse_us + decode_us:.1f} us/packet; the base's 50 Hz stream costs "
        f"{(parse_us + decode_us) * 50 / 1e4:.3f} % of one core"
    )


if __name__ == "__main__":
    main()
