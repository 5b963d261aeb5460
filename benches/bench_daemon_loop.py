"""The daemon's control loop: frame-to-command latency and deadline misses.

The unchanged Daemon with a synthetic camera (frames rendered by offline/world/render.py along the paper's
straight segment, detected by the real MarkerDetector), the policy runtime, the real KobukiDriver on
the Kobuki emulator's pseudo-terminal, and the field log on disk.

1. Virtual time: N cycles (default 10 000) on a VirtualClock that follows compute time and skips the
   sleeps, so a cycle that would overrun its 200 ms on the robot counts as a miss here too.
2. Real time: the same for S seconds (default 60; ``--realtime-s 600`` for ten minutes) on the
   monotonic clock with real sleeps, 5 Hz.

Latency is the cycle's ``timing_ms.total`` in the field log: from asking the camera for the newest
frame to the base command written to the serial port (detect, state, policy, safety included). The
goals and the measured figures are in docs/onboard.md (Benchmark).

    python benches/bench_daemon_loop.py [--cycles 10000] [--realtime-s 60] [--policy pursuit|FILE]
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time

import numpy as np

from kobuki.driver import KobukiDriver
from kobuki.emulator import KobukiEmulator
from offline.world.render import TrackRenderer
from offline.world.track import build_track
from onboard.camera.frames import Frame, FrameSource
from onboard.camera.intrinsics import D435_640X480
from onboard.clocks import MonotonicClock, VirtualClock
from onboard.config import load_config
from onboard.control.policy import load_policy
from onboard.daemon.fieldlog import find_logs, read_log
from onboard.daemon.loop import Daemon
from onboard.perception.detect import MarkerDetector

FRAME_AGE_S = 1.0 / 30.0  # a 30 fps camera's newest frame is on average half of this old; take the worst


class LoopingTrackCamera(FrameSource):
    """Frames pre-rendered along the straight segment's centre line (pairs in view, finish not), looped."""

    def __init__(self, clock, frames: int = 60):
        track = build_track("straight")
        renderer = TrackRenderer(track, D435_640X480)
        xs = np.linspace(0.0, 6.0, frames)
        self.images = [renderer.render((float(x), 0.05 * np.sin(x), 0.05 * np.cos(2 * x))) for x in xs]
        self.intrinsics = D435_640X480
        self.clock = clock
        self.seq = 0

    def latest(self) -> Frame:
        self.seq += 1
        return Frame(self.images[self.seq % len(self.images)], self.clock.now() - FRAME_AGE_S, self.seq)

    @property
    def lost(self) -> bool:
        return False


def run_loop(clock, *, cycles: int | None, policy_name: str, log_dir: str, seconds: float | None = None):
    camera = LoopingTrackCamera(clock)
    policy = load_policy(policy_name)
    detector = MarkerDetector(D435_640X480)
    config = load_config(None, {"run.autostart": True, "run.track": "bench", "policy.path": policy_name})
    with KobukiEmulator() as emulator, KobukiDriver(emulator.path) as driver:
        daemon = Daemon(
            config,
            camera=camera,
            detector=detector,
            policy=policy,
            driver=driver,
            clock=clock,
            log_dir=log_dir,
        )
        if seconds is not None:
            cycles = int(seconds / daemon.period_s)
        started = time.perf_counter()
        result = daemon.run(max_cycles=cycles)
        wall = time.perf_counter() - started
    (path,) = find_logs([log_dir])
    log = read_log(path)
    latency = np.array([c.timing_ms.total for c in log.cycles])
    stages = {k: np.array([vars(c.timing_ms)[k] for c in log.cycles]) for k in vars(log.cycles[0].timing_ms)}
    moving = sum(c.safety.move for c in log.cycles)
    return result, latency, stages, moving, wall, log.footer


def report(title: str, result, latency, stages, moving, wall, footer) -> None:
    def p(values, q):
        return np.percentile(values, q)

    print(f"\n{title}")
    print(f"  cycles {result.cycles}, moving {moving}, runs {result.runs}, stops {result.stop_reasons}")
    print(
        f"  frame-to-command latency: p50 {p(latency, 50):.2f} ms, p99 {p(latency, 99):.2f} ms, "
        f"max {latency.max():.2f} ms"
    )
    cpu = stages["cpu"]
    print(f"  its process CPU time: p50 {p(cpu, 50):.2f} ms, p99 {p(cpu, 99):.2f} ms (no waiting for a core)")
    parts = [k for k in stages if k not in ("total", "cpu")]
    print(
        "  stages p50 / p99 ms: "
        + ", ".join(f"{k} {p(stages[k], 50):.2f}/{p(stages[k], 99):.2f}" for k in parts)
    )
    print(f"  deadline misses: {result.deadline_misses} (goal 0); wall time {wall:.1f} s")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=10_000)
    parser.add_argument("--realtime-s", type=float, default=60.0, help="0 skips the real-time run")
    parser.add_argument("--policy", default="pursuit")
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {platform.processor() or 'cpu'}, Python {sys.version.split()[0]}")
    with tempfile.TemporaryDirectory() as tmp:
        out = run_loop(
            VirtualClock(follow_compute=True),
            cycles=args.cycles,
            policy_name=args.policy,
            log_dir=f"{tmp}/virtual",
        )
        report(f"virtual time, {args.cycles} cycles, policy {args.policy}", *out)
        if args.realtime_s > 0:
            out = run_loop(
                MonotonicClock(),
                cycles=None,
                seconds=args.realtime_s,
                policy_name=args.policy,
                log_dir=f"{tmp}/realtime",
            )
            report(f"real time, {args.realtime_s:.0f} s at 5 Hz, policy {args.policy}", *out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
