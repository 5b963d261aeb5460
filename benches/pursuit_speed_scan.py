"""Does slowing down finish tight bends? The pursuit steering at constant speeds on the tight tracks.

    python benches/pursuit_speed_scan.py [--conditions lab] [--json OUT]

The racing baseline's steering (onboard/control/pursuit.py, gains 1.5 and 3 rad/s per rad) at one
constant speed per run, from 0.15 units/s to the Kobuki's cap, on the race suite's tight S-bends (inner
radii 6, 5, 4, and 3 beyond the suite) and hairpins (inner radii 6 and 4), every track from every start
on the noise track, to the finish line, all runs in one batch of the simulator. Finish % per group and
speed: if slower runs finished more, a racing policy would have to learn to brake.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from offline.learning.evaluate import (
    STARTS,
    Episode,
    EvaluationSetting,
    hairpin_specs,
    run_batch,
    tight_specs,
)
from onboard import contract as C
from onboard.control.pursuit import RaceProfile, pursuit_race_command

GROUPS = {**{f"S-bends r{r}": tight_specs(r) for r in (6, 5, 4, 3)},
          **{f"hairpins r{r}": hairpin_specs(r) for r in (6, 4)}}
SPEEDS_UNITS_S = (0.15, 0.25, 0.35, 0.5, 0.65, C.RACE_MAX_SPEED_UNITS_S)
GAINS = (1.5, 3.0)


class ConstantSpeedPursuit:
    """Pursuit steering, robot i at gain gains[i] and constant speed speeds[i] units/s."""

    def __init__(self, gains: np.ndarray, speeds: np.ndarray):
        self.profile = RaceProfile(gain=gains, min_speed_units_s=speeds, max_speed_units_s=speeds)

    def command(self, state, theta, has_pair):
        return pursuit_race_command(state, theta, has_pair, self.profile)


def scan(conditions: str) -> dict:
    """{gain: {speed units/s: {group: finish %}}}."""
    episodes, keys = [], []
    for gain in GAINS:
        for speed in SPEEDS_UNITS_S:
            for name, specs in GROUPS.items():
                for spec in specs:
                    for start in STARTS:
                        episodes.append(Episode(spec, start, {}))
                        keys.append((gain, speed, name))
    policy = ConstantSpeedPursuit(np.array([k[0] for k in keys]), np.array([k[1] for k in keys]))
    rows = run_batch(policy, episodes, noise=True, condition=EvaluationSetting(), seed=0, max_steps=4000,
                     conditions=conditions, finish="line")
    finished = defaultdict(list)
    for key, row in zip(keys, rows, strict=True):
        finished[key].append(row["finished"])
    return {gain: {speed: {name: 100.0 * float(np.mean(finished[(gain, speed, name)])) for name in GROUPS}
                   for speed in SPEEDS_UNITS_S} for gain in GAINS}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--conditions", default="lab")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    result = scan(args.conditions)
    for gain, by_speed in result.items():
        print(f"\n{args.conditions}, gain {gain}: finish %\n")
        print("| speed units/s (m/s) | " + " | ".join(GROUPS) + " |")
        print("|---" * (len(GROUPS) + 1) + "|")
        for speed, by_group in by_speed.items():
            cells = " | ".join(f"{by_group[name]:.0f}" for name in GROUPS)
            print(f"| {speed:.3f} ({speed * C.UNIT_LENGTH_M:.2f}) | {cells} |")
    if args.json:
        data = {"conditions": args.conditions,
                "finish_pct": {str(g): {f"{v:.4f}": r for v, r in s.items()} for g, s in result.items()}}
        args.json.write_text(json.dumps(data, indent=1) + "\n")


if __name__ == "__main__":
    main()
