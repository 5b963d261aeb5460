"""Batched env-steps per second of BatchSim on random two-segment tracks (the paper's training).

N = 1, 64, 1024, 4096 robots, random steering in [-0.4, 0.4] rad/s (short episodes: auto-reset is
part of the cost) and the pursuit baseline (long episodes), plus the Gymnasium VectorEnv at N = 4096;
then the same for the process-parallel core (ParallelBatchSim, WORKERS processes; N = 1 has nothing
to shard). Prints the median and the best of several timed runs, and the load average before each
part: the parallel core needs WORKERS free cores.

    python benches/bench_sim_batched.py          # all sizes
    python benches/bench_sim_batched.py 4096     # only these sizes (and the VectorEnv at 4096)
"""

import os
import statistics
import sys
import time

import gymnasium as gym
import numpy as np

import offline  # noqa: F401  (registers the environments)
from offline.world.parallel import ParallelBatchSim
from offline.world.sim import BatchSim
from onboard.control.pursuit import pursuit_angular_velocity

SIZES = tuple(int(a) for a in sys.argv[1:]) or (1, 64, 1024, 4096)
REPEATS, SECONDS = 5, 1.5  # timed runs per figure, and the least time each run takes
WORKERS = 2


def time_sim(n: int, policy: str, workers: int = 1) -> list[float]:
    sim = BatchSim(n, seed=0) if workers == 1 else ParallelBatchSim(n, workers=workers, seed=0)
    sim.reset()
    rng = np.random.default_rng(0)
    theta, has_pair = np.zeros(n), np.zeros(n, bool)
    for _ in range(50):  # warm up: episodes at all stages
        _, _, _, _, info = sim.step(pursuit_angular_velocity(theta, has_pair))
        theta, has_pair = info["theta"], info["has_pair"]
    rates = []
    for _ in range(REPEATS):
        t0, steps = time.perf_counter(), 0
        while time.perf_counter() - t0 < SECONDS:
            for _ in range(10):
                if policy == "random":
                    w = rng.uniform(-0.4, 0.4, n)
                else:
                    w = pursuit_angular_velocity(theta, has_pair)
                _, _, _, _, info = sim.step(w)
                theta, has_pair = info["theta"], info["has_pair"]
            steps += 10
        rates.append(n * steps / (time.perf_counter() - t0))
    if workers > 1:
        sim.close()
    return rates


def time_vector_env(n: int, workers: int = 1) -> list[float]:
    envs = gym.make_vec("racer/ArucoTrack-v0", num_envs=n, workers=workers)
    envs.reset(seed=0)
    envs.action_space.seed(0)
    rates = []
    for _ in range(REPEATS):
        t0, steps = time.perf_counter(), 0
        while time.perf_counter() - t0 < SECONDS:
            envs.step(envs.action_space.sample())
            steps += 1
        rates.append(n * steps / (time.perf_counter() - t0))
    envs.close()
    return rates


def report(name: str, rates: list[float]) -> None:
    print(f"{name:50s} median {statistics.median(rates):10.0f} env-steps/s   best {max(rates):10.0f}")


def print_load() -> None:
    print("load average (1, 5, 15 min): {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))


def main() -> None:
    print_load()
    for n in SIZES:
        report(f"BatchSim N={n:5d}, random steering", time_sim(n, "random"))
        report(f"BatchSim N={n:5d}, pursuit baseline", time_sim(n, "pursuit"))
    report("VectorEnv (gymnasium) N= 4096, random", time_vector_env(4096))
    print_load()
    for n in (n for n in SIZES if n >= WORKERS):
        report(f"ParallelBatchSim x{WORKERS} N={n:5d}, random steering", time_sim(n, "random", WORKERS))
        report(f"ParallelBatchSim x{WORKERS} N={n:5d}, pursuit baseline", time_sim(n, "pursuit", WORKERS))
    report(f"VectorEnv (gymnasium) x{WORKERS} N= 4096, random", time_vector_env(4096, WORKERS))


if __name__ == "__main__":
    main()
