"""Evaluation speed: the 169-track segments suite (no-noise track) for pursuit and exported TD3 / DQN.

The learned networks are freshly initialised (paper sizes) and exported to a temporary directory, so
their episodes end early and differently; the figure to read is robot-steps per second, which covers
simulator and policy runtime together.
"""

import tempfile
import time
from pathlib import Path

from bench_learning_runtime_policy import networks  # benches/ is on sys.path when run as a script

from offline.learning.evaluate import Episode, EvaluationSetting, run_batch, segment_specs
from offline.learning.export import export_module
from onboard import contract as C
from onboard.control.policy import load_policy


def main():
    episodes = [Episode(s, "C") for s in segment_specs()]
    with tempfile.TemporaryDirectory() as tmp:
        policies = {"pursuit": load_policy("pursuit")}
        for algo, net in networks().items():
            path = export_module(net, Path(tmp) / f"{algo}.onnx", C.PolicyContract(algo))
            policies[algo] = load_policy(path)
        for name, policy in policies.items():
            start = time.perf_counter()
            rows = run_batch(policy, episodes, noise=False, condition=EvaluationSetting(), seed=0,
                             max_steps=2000)
            seconds = time.perf_counter() - start
            steps = sum(r["steps"] for r in rows)
            print(f"{name:8s} segments suite: {len(rows)} episodes, {steps} robot-steps in {seconds:6.2f} s "
                  f"({steps / seconds:8.0f} robot-steps/s)")


if __name__ == "__main__":
    main()
