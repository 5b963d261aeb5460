"""Benchmark: one 90-pair oval lap in software in the loop, wall time against virtual time.

    python benches/bench_sil_lap.py [--policy P] [--track SPEC] [--start L|C|R] [--conditions NAME]

Runs the whole onboard stack as `racer demo` does (daemon, detector on rendered frames, driver on a
pty to the stepped emulator) and prints the wall time of the lap, the virtual time it covered, the
speed-up over real time, the process CPU time, and the mean per-cycle cost of each stage from the
field log (capture = the sim camera's render). The goal and the measured figures: docs/sil.md.
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time

import numpy as np

from offline.sil import session as sil
from onboard.daemon.fieldlog import read_log


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default=None, help="default: models/td3.onnx, else pursuit")
    parser.add_argument("--track", default="oval-acw")
    parser.add_argument("--start", default="C")
    parser.add_argument("--conditions", default="ideal", help="world conditions (docs/conditions.md)")
    args = parser.parse_args()
    policy = args.policy or str(sil.shipped_policy() or "pursuit")

    with tempfile.TemporaryDirectory() as logs:
        cpu0 = time.process_time()
        result = sil.run_once(policy, args.track, args.start, log_dir=logs, conditions=args.conditions)
        cpu_s = time.process_time() - cpu0
        log = read_log(result.log_path)

    timing = {k: np.mean([vars(c.timing_ms)[k] for c in log.cycles]) for k in vars(log.cycles[0].timing_ms)}
    per_cycle_ms = 1e3 * result.wall_s / result.cycles
    print(f"machine: {platform.machine()}, Python {platform.python_version()}")
    print(f"policy {policy} on {args.track} from {args.start}, {args.conditions}: {sil.describe(result)}")
    print(
        f"lap: {result.wall_s:.2f} s wall for {result.virtual_s:.1f} s virtual "
        f"= {result.speedup:.1f}x real time (goal >= 20x); CPU {cpu_s:.2f} s"
    )
    print(
        f"per cycle: {per_cycle_ms:.2f} ms wall; daemon stages (mean ms): "
        + ", ".join(f"{k} {v:.2f}" for k, v in timing.items())
    )
    print(f"world stepping, driver hand-overs and logging: {per_cycle_ms - timing['total']:.2f} ms per cycle")


if __name__ == "__main__":
    main()
