"""Benchmark: the software in the loop in the MuJoCo world against the fast world, same lap.

    python benches/bench_sil_mujoco.py [--policy P] [--track SPEC] [--start L|C|R] [--worlds fast,mujoco]
                                       [--conditions NAME]

Runs one lap per world as `racer sil --world ...` does (daemon, detector on rendered frames, driver on
a pty to the stepped emulator; in the MuJoCo world the physics moves the base and MuJoCo renders the
D435 offscreen through EGL) and prints, per world: the outcome, wall time against virtual time (the
MuJoCo world's goal is >= 5x real time), the process CPU time, the mean per-cycle cost of the daemon's
stages (capture = the render) and the world's build time (MuJoCo: compiling the scene and opening the
renderer). Also the machine: its cores and load average, since the figures depend on what else runs.
The measured figures: docs/sil.md.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time

import numpy as np

from offline.sil import session as sil
from onboard.daemon.fieldlog import read_log

GOALS = {"fast": 20.0, "mujoco": 5.0}  # times faster than real time


def race(policy: str, track: str, start: str, world: str, conditions: str = "ideal") -> None:
    with tempfile.TemporaryDirectory() as logs:
        build0 = time.perf_counter()
        with sil.SilSession(policy, track, start, log_dir=logs, world_kind=world,
                            conditions=conditions) as session:
            build_s = time.perf_counter() - build0
            cpu0 = time.process_time()
            result = session.run()
            cpu_s = time.process_time() - cpu0
        log = read_log(result.log_path)
    timing = {k: np.mean([vars(c.timing_ms)[k] for c in log.cycles]) for k in vars(log.cycles[0].timing_ms)}
    print(f"[{world}] {sil.describe(result)}")
    print(f"[{world}] {result.wall_s:.2f} s wall for {result.virtual_s:.1f} s virtual = "
          f"{result.speedup:.1f}x real time (goal >= {GOALS[world]:.0f}x); CPU {cpu_s:.2f} s; "
          f"world built in {build_s:.2f} s")
    print(f"[{world}] per cycle {1e3 * result.wall_s / result.cycles:.2f} ms wall; daemon stages (mean ms): "
          + ", ".join(f"{k} {v:.2f}" for k, v in timing.items()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default=None, help="default: models/td3.onnx, else pursuit")
    parser.add_argument("--track", default="oval-acw")
    parser.add_argument("--start", default="C")
    parser.add_argument("--worlds", default="fast,mujoco", help="comma-separated: fast, mujoco")
    parser.add_argument("--conditions", default="ideal", help="world conditions (docs/conditions.md)")
    args = parser.parse_args()
    policy = args.policy or str(sil.shipped_policy() or "pursuit")
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, load average {load}, "
          f"Python {platform.python_version()}; policy {policy} on {args.track} from {args.start}, "
          f"conditions {args.conditions}")
    for world in args.worlds.split(","):
        race(policy, args.track, args.start, world.strip(), args.conditions)


if __name__ == "__main__":
    main()
