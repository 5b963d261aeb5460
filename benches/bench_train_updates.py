"""Gradient steps per second of each agent and preset on random transitions (one torch thread).

    python benches/bench_train_updates.py
"""

from __future__ import annotations

import time

import numpy as np
import torch

from offline.learning.agents import ALGORITHMS
from onboard import contract as C


def bench(algo: str, preset: str, seconds: float = 3.0) -> float:
    config = ALGORITHMS[algo].presets[preset]
    agent = ALGORITHMS[algo].agent_class(config, seed=0)
    rng = np.random.default_rng(0)
    n = 4096
    obs = rng.uniform(-2, 2, (n, C.OBS_SIZE)).astype(np.float32)
    agent.observe(obs, agent.act(obs, explore=True, episodes_done=10**6), rng.uniform(0, 10, n), obs,
                  np.zeros(n, np.float32))
    for _ in range(20):
        agent.update()
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        agent.update()
        steps += 1
    return steps / (time.perf_counter() - start)


if __name__ == "__main__":
    torch.set_num_threads(1)
    for algo in ("td3", "dqn"):
        for preset in ("fast", "paper"):
            batch = ALGORITHMS[algo].presets[preset].batch_size
            print(f"{algo:4s} {preset:6s} batch {batch:4d}: {bench(algo, preset):8.0f} gradient steps/s")
