"""Tune the racing baseline (pursuit-race, onboard/control/pursuit.py RaceProfile) over a grid.

    python benches/tune_pursuit_race.py [--stage 1|2] [--conditions lab] [--tracks 8] [--runs 1] [--json OUT]

Every grid point drives the tuning tracks - random_chain_specs and random_track_specs (inner radii of
6 and more) of offline/learning/training_tracks.py drawn from TUNING_SEED: their own tracks, none of
the race suite's ovals, S-bends, hairpins or paper segments - from every start, track noise on, to the
finish line under the named world conditions (default lab), all grid points in one batch of the
simulator (each robot its own profile). The selection rule, fixed before the grid ran: the points
whose Finish % is within FINISH_BAND points of the best; among them the lowest mean lap time over the
runs that all of them finished. The chosen point is printed last; it becomes RaceProfile's defaults
by hand.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

import numpy as np

from offline.learning.evaluate import STARTS, Episode, EvaluationSetting, run_batch
from offline.learning.race_suite import RACE_FINISH
from offline.learning.training_tracks import random_chain_specs, random_track_specs
from offline.world.track import parse_spec
from onboard.control.pursuit import RaceProfile, pursuit_race_command

TUNING_SEED = 20_261_216  # the tuning tracks' draw; validation uses 20_260_000, evaluation 0..
FINISH_BAND = 2.5  # percentage points below the best Finish % that still compete on lap time
MIN_TUNING_RADIUS = 6.0  # units: the inner radius where pursuit still takes an S-bend (docs/results.md)
GRID = {
    "gain": (1.5, 2.5, 3.5),  # rad/s per rad of heading error
    "min_speed_units_s": (0.4, 0.55, 0.7),
    "max_speed_units_s": (0.7, RaceProfile().max_speed_units_s),
    "slow_bearing_rad": (0.25, 0.5, 1.0),
    "full_horizon_units": (0.0, 3.0),  # 0: the horizon does not slow the robot
}
# The second stage (--stage 2), around the first stage's choice, which lay on the grid's edges (the
# lowest gain, the highest minimum speed, the widest bearing, no horizon term).
REFINED_GRID = {
    "gain": (0.75, 1.0, 1.5),
    "min_speed_units_s": (0.7, 0.76, RaceProfile().max_speed_units_s),
    "max_speed_units_s": (RaceProfile().max_speed_units_s,),
    "slow_bearing_rad": (1.0, 2.0),
    "full_horizon_units": (0.0,),
}


def grid_points(grid: dict) -> list[dict]:
    """Every combination of the grid's values (min speed above max speed skipped)."""
    points = [dict(zip(grid, values, strict=True)) for values in itertools.product(*grid.values())]
    return [p for p in points if p["min_speed_units_s"] <= p["max_speed_units_s"]]


def tuning_specs(count: int) -> list[str]:
    """`count` chains of paper segments, then `count` tracks of other geometry whose inner radii are all
    at least MIN_TUNING_RADIUS (tighter ones defeat pursuit at any speed: they would tune nothing)."""
    rng = np.random.default_rng(TUNING_SEED)
    chains = random_chain_specs(rng, count)
    other: list[str] = []
    while len(other) < count:
        other += [s for s in random_track_specs(rng, count)
                  if all(seg.inner_radius >= MIN_TUNING_RADIUS for seg in parse_spec(s) if seg.angle_deg)]
    return chains + other[:count]


class GridPolicy:
    """pursuit-race with one profile per robot: robot i drives points[i // episodes_per_point]."""

    def __init__(self, points: list[dict], episodes_per_point: int):
        columns = {k: np.repeat([p[k] for p in points], episodes_per_point) for k in GRID}
        self.profile = RaceProfile(**columns)

    def command(self, state, theta, has_pair):
        return pursuit_race_command(state, theta, has_pair, self.profile)


def tune(conditions: str, track_count: int, runs: int, max_steps: int, grid: dict) -> dict:
    points = grid_points(grid)
    per_point = [Episode(spec, start) for spec in tuning_specs(track_count) for start in STARTS
                 for _ in range(runs)]
    episodes = per_point * len(points)
    t0 = time.perf_counter()
    rows = run_batch(GridPolicy(points, len(per_point)), episodes, noise=True,
                     condition=EvaluationSetting(), seed=TUNING_SEED, max_steps=max_steps,
                     desc="pursuit-race grid", conditions=conditions, finish=RACE_FINISH)
    seconds = time.perf_counter() - t0
    finished = np.array([r["finished"] for r in rows]).reshape(len(points), len(per_point))
    laps = np.array([r["lap_time_s"] for r in rows]).reshape(len(points), len(per_point))
    finish_pct = 100.0 * finished.mean(axis=1)
    band = finish_pct >= finish_pct.max() - FINISH_BAND
    common = finished[band].all(axis=0)  # runs every point in the band finished
    compared = np.where(band, np.nanmean(np.where(common, laps, np.nan), axis=1), np.inf)
    chosen = int(np.argmin(compared))
    table = [p | {"finish_pct": float(finish_pct[i]),
                  "lap_time_s": float(np.nanmean(laps[i])) if finished[i].any() else None,
                  "lap_time_common_s": float(compared[i]) if band[i] else None}
             for i, p in enumerate(points)]
    return {"conditions": conditions, "track_noise": True, "tracks": tuning_specs(track_count),
            "starts": list(STARTS), "runs": runs, "seed": TUNING_SEED,
            "grid": {k: list(v) for k, v in grid.items()}, "finish_band_pct": FINISH_BAND,
            "common_runs": int(common.sum()), "episodes_per_point": len(per_point),
            "points": table, "chosen": table[chosen], "seconds": seconds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--conditions", default="lab")
    parser.add_argument("--tracks", type=int, default=8, help="tracks of each kind (default 8)")
    parser.add_argument("--runs", type=int, default=1, help="runs per track and start (default 1)")
    parser.add_argument("--max-steps", type=int, default=2000)
    parser.add_argument("--stage", type=int, choices=(1, 2), default=1, help="1: GRID, 2: REFINED_GRID")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    grid = GRID if args.stage == 1 else REFINED_GRID
    result = tune(args.conditions, args.tracks, args.runs, args.max_steps, grid)
    for p in sorted(result["points"], key=lambda p: (-p["finish_pct"], p["lap_time_common_s"] or 1e9))[:15]:
        print(p)
    print(f"{len(result['points'])} points x {result['episodes_per_point']} episodes, "
          f"{result['seconds']:.0f} s")
    print("chosen:", result["chosen"])
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
