"""What auto-resets cost BatchSim, with the first views from the starts remembered (the default when a
reset draws nothing at random) and worked out at every reset.

N = 2048 robots (one shard of ParallelBatchSim at N = 4096) on random two-segment tracks; random
steering (short episodes, many resets) and the pursuit baseline (~316-step episodes), after enough
steps for the episodes to be spread over all their stages. The two variants alternate, so the
machine's drift hits both alike.

    python benches/bench_sim_resets.py
"""

import statistics
import time

import numpy as np

from offline.world.sim import BatchSim
from onboard.control.pursuit import pursuit_angular_velocity

N, WARMUP_STEPS, TIMED_STEPS, REPEATS = 2048, 400, 200, 4


def steady_sim(policy: str, remember: bool):
    sim = BatchSim(N, seed=0)
    if not remember:
        sim._first_views = None  # every reset runs the camera and the state functions for its rows
    sim.reset()
    rng = np.random.default_rng(0)
    theta, has_pair = np.zeros(N), np.zeros(N, bool)

    def step():
        nonlocal theta, has_pair
        w = rng.uniform(-0.4, 0.4, N) if policy == "random" else pursuit_angular_velocity(theta, has_pair)
        _, _, _, _, info = sim.step(w)
        theta, has_pair = info["theta"], info["has_pair"]

    for _ in range(WARMUP_STEPS):
        step()
    return step


def main() -> None:
    for policy in ("random", "pursuit"):
        steps = {remember: steady_sim(policy, remember) for remember in (True, False)}
        ms = {True: [], False: []}
        for _ in range(REPEATS):
            for remember, step in steps.items():
                t0 = time.perf_counter()
                for _ in range(TIMED_STEPS):
                    step()
                ms[remember].append((time.perf_counter() - t0) / TIMED_STEPS * 1e3)
        remembered, worked_out = statistics.median(ms[True]), statistics.median(ms[False])
        print(f"N={N} {policy:8s} step {remembered:.2f} ms with first views remembered, "
              f"{worked_out:.2f} ms worked out at every reset ({1e3 * (worked_out - remembered):+.0f} us)")


if __name__ == "__main__":
    main()
