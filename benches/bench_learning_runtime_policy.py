"""Policy runtime speed: onboard.control.policy act() at batch 1 (the robot) and batch 1000 (evaluation).

Exports freshly initialised networks of the paper's sizes (TD3 actor 12-64-64-32-1, DQN 12-1024-512-2)
to a temporary directory and times Policy.act through onnxruntime. Prints microseconds per call and
per state.
"""

import tempfile
import time
from pathlib import Path

import torch
from torch import nn

from offline.learning.export import export_module, random_observations
from onboard import contract as C
from onboard.control.policy import load_policy


def networks():
    torch.manual_seed(0)
    td3 = nn.Sequential(nn.Linear(12, 64), nn.ReLU(), nn.Linear(64, 64), nn.ReLU(),
                        nn.Linear(64, 32), nn.ReLU(), nn.Linear(32, 1), nn.Tanh())
    dqn = nn.Sequential(nn.Linear(12, 1024), nn.ReLU(), nn.Linear(1024, 512), nn.ReLU(), nn.Linear(512, 2))
    return {"td3": td3, "dqn": dqn}


def time_call(fn, min_seconds=1.0):
    fn()
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < min_seconds:
        fn()
        calls += 1
    return (time.perf_counter() - start) / calls


def main():
    with tempfile.TemporaryDirectory() as tmp:
        for algo, net in networks().items():
            policy = load_policy(export_module(net, Path(tmp) / f"{algo}.onnx", C.PolicyContract(algo)))
            for batch in (1, 1000):
                obs = random_observations(batch)
                seconds = time_call(lambda obs=obs, policy=policy: policy.act(obs))
                print(f"{algo} act batch {batch:5d}: {seconds * 1e6:9.1f} us per call, "
                      f"{seconds * 1e6 / batch:7.2f} us per state")


if __name__ == "__main__":
    main()
