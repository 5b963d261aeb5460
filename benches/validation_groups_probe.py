"""Which kind of tight-bend track tells policies apart: finish % of policies on 48 tracks of each kind.

    python benches/validation_groups_probe.py POLICY [POLICY ...] [--finish seen|line]

Kinds: "S-bends" (a 5-pair straight, an S of two opposite turns of 45-90 degrees, inner radius 4-6),
"single turns" (a 5-pair straight, one turn of 90-180 degrees, a 6-pair straight; the two halves of
offline/learning/training_tracks.py random_bend_specs, the validation's tight-bends group since 0.7.0)
and "two tight turns" (random_tight_specs, the group before it), in the ideal world, starts L / C / R
in turn, seeded apart from the validation's own tracks. docs/training.md chose the validation group
with it, on the exported policies of the studies before 0.7.0 (runs/sweeps/*/trials/*/policy.onnx).
"""

from __future__ import annotations

import argparse
import platform

import numpy as np

from offline.learning.evaluate import Episode, EvaluationSetting, run_batch
from offline.learning.training_tracks import random_bend_specs, random_tight_specs
from onboard.control.policy import load_policy

PROBE_SEED = 20_260_001
TRACKS = 48


def kinds() -> dict[str, list[str]]:
    bends = random_bend_specs(np.random.default_rng(PROBE_SEED), 2 * TRACKS)
    return {"S-bends": bends[0::2], "single turns": bends[1::2],
            "two tight turns": random_tight_specs(np.random.default_rng(PROBE_SEED), TRACKS)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policies", nargs="+")
    parser.add_argument("--finish", choices=("seen", "line"), default="seen")
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, Python {platform.python_version()}")
    for name, specs in kinds().items():
        episodes = [Episode(spec, "LCR"[i % 3]) for i, spec in enumerate(specs)]
        finished = []
        for policy in args.policies:
            rows = run_batch(load_policy(policy), episodes, noise=False, condition=EvaluationSetting(),
                             seed=1, max_steps=1500, finish=args.finish)
            finished.append(100.0 * np.mean([r["finished"] for r in rows]))
        print(f"{name:>16}: finish % per policy {np.round(finished, 1).tolist()}, "
              f"range {min(finished):.0f}-{max(finished):.0f}")


if __name__ == "__main__":
    main()
