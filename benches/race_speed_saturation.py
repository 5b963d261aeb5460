"""How far past the tanh's knee a racing policy's speed sits, and the speeds it commands, on a race group.

    python benches/race_speed_saturation.py [--checkpoint models/td3_race/policy.pt] [--radius 5]
                                            [--conditions lab] [--steps 150]

Drives the checkpoint's actor greedily on the race suite's tight S-bends of one inner radius (every
track from L, C and R, three times) and prints percentiles of the speed output's pre-tanh value
(Actor.preactivation: the slope of tanh there says whether a critic can still move the speed) and of
the commanded speed (m/s). The figures of docs/training.md's race preset (the pre-activation penalty)
come from it.
"""

from __future__ import annotations

import argparse
import platform

import numpy as np
import torch

from offline.learning.checkpoints import load_policy_module
from offline.learning.evaluate import STARTS, tight_specs
from offline.world.sim import BatchSim
from onboard import contract as C


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default="models/td3_race/policy.pt")
    parser.add_argument("--radius", type=float, default=5.0)
    parser.add_argument("--conditions", default="lab")
    parser.add_argument("--steps", type=int, default=150)
    args = parser.parse_args()
    torch.set_num_threads(1)
    actor, _ = load_policy_module(args.checkpoint)
    specs = [spec for spec in tight_specs(args.radius) for _ in STARTS] * 3
    starts = list(STARTS) * (len(specs) // len(STARTS))
    sim = BatchSim(len(specs), tracks=specs, starts=starts, camera="d435", autoreset=False,
                   conditions=args.conditions, finish="line", seed=0)
    obs = sim.reset(seed=0)
    pre, speeds = [], []
    for _ in range(args.steps):
        with torch.no_grad():
            o = torch.as_tensor(obs, dtype=torch.float32)
            z = actor.preactivation(o)[..., 1]  # mirror symmetric: both views
            action = actor(o).numpy()
        w, v = C.race_speeds(action)
        pre.append(z.numpy().ravel())
        speeds.append(v * C.UNIT_LENGTH_M)
        obs, *_ = sim.step(w, v)
    pre, speeds = np.concatenate(pre), np.concatenate(speeds)
    q = [0, 5, 50, 95, 100]
    print(f"machine: {platform.machine()}, Python {platform.python_version()}")
    print(f"{args.checkpoint} on the radius-{args.radius:g} S-bends under {args.conditions}, "
          f"{args.steps} steps")
    print("speed pre-activation, percentiles 0/5/50/95/100:", np.percentile(pre, q).round(2))
    slopes = 1 - np.tanh([pre.max(), pre.min()]) ** 2
    print(f"slope of tanh there (min / max): {slopes[0]:.1e} / {slopes[1]:.1e}")
    print("commanded speed m/s, percentiles 0/5/50/95/100:", np.percentile(speeds, q).round(3))


if __name__ == "__main__":
    main()
