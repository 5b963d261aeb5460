"""Motion blur the policies cause, from the field logs of software-in-the-loop runs.

    python benches/blur_from_fieldlogs.py DIR [DIR ...] [--camera d435|paper]
    python benches/blur_from_fieldlogs.py --simulator POLICY [--simulator POLICY ...] [--conditions lab]

For each directory of field logs (e.g. runs/conditions/sil-td3-lab-fast from
benches/results_by_condition.py): the commanded turn rate |w| per control cycle (percentiles), the
horizontal blur it gives by the closed form of offline/world/imaging/formation.py blur_length_px at
the image centre for the lab's exposure range (20 and 33 ms), the same for the nearest marker of the
pair steered by (rotation and translation), the share of cycles without a marker pair and the mean
number of markers detected per cycle. Compare the blur with docs/detection_model.md (P(detect) by
distance and blur). ``--simulator POLICY``: the same turn-rate and centre-blur figures from the
simulator's 169 segment tracks (centre start, seed 0) under the conditions, for policies without logs.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from offline.sil.camera import CAMERA_INTRINSICS
from offline.world.imaging.formation import blur_length_px
from onboard import contract as C

EXPOSURES_S = (0.020, 0.033)


def cycles(directory: Path):
    for path in sorted(directory.glob("*.jsonl")):
        for line in path.read_text().splitlines():
            record = json.loads(line)
            if record.get("type") == "cycle":
                yield record


def summarise(directory: Path, fx_px: float) -> dict:
    w, v, pair_blur, no_pair, seen = [], [], [], [], []
    for c in cycles(directory):
        w.append(abs(c["w"]))
        v.append(c["v"] / C.UNIT_LENGTH_M)
        seen.append(len(c["detections"] or []))
        no_pair.append(c["pair"] is None)
        if c["pair"] is not None:
            ids = {c["pair"]["left"], c["pair"]["right"]}
            near = [d for d in c["detections"] if d[0] in ids]
            if near:
                _, x, z = min(near, key=lambda d: d[2])
                pair_blur.append(abs(blur_length_px(v[-1], c["w"], EXPOSURES_S[1], fx_px, x, z)))
    w = np.array(w)
    out = {"cycles": len(w), "w_rad_s_p50_p90_p99_max": np.percentile(w, [50, 90, 99, 100]).round(3).tolist(),
           "share_w_above_0.2": round(float((w > 0.2).mean()), 3),
           "share_without_pair": round(float(np.mean(no_pair)), 4),
           "markers_per_cycle": round(float(np.mean(seen)), 2)}
    for t in EXPOSURES_S:
        out[f"centre_blur_px_at_{t * 1000:.0f}ms_p50_p90_p99_max"] = (
            fx_px * t * np.percentile(w, [50, 90, 99, 100])).round(1).tolist()
    if pair_blur:
        out["pair_marker_blur_px_at_33ms_p50_p90_p99_max"] = np.percentile(
            pair_blur, [50, 90, 99, 100]).round(1).tolist()
    return out


def simulated(policy_name: str, conditions: str, fx_px: float) -> dict:
    """|w| of every moving robot-step on the segment tracks in the simulator, and its centre blur."""
    from offline.world.sim import BatchSim
    from offline.world.track import TWO_SEGMENT_SPECS
    from onboard.control.policy import load_policy

    policy = load_policy(policy_name)
    sim = BatchSim(len(TWO_SEGMENT_SPECS), tracks=TWO_SEGMENT_SPECS, starts="C", seed=0, autoreset=False,
                   conditions=conditions)
    obs = sim.reset(seed=0)
    has_pair, theta = sim.observed_pair()
    done = np.zeros(sim.num_envs, dtype=bool)
    turns = []
    for _ in range(C.MAX_EPISODE_STEPS):
        w = np.where(done, 0.0, policy.act(obs, theta, has_pair))
        turns.append(np.abs(w[~done]))
        obs, _, terminated, truncated, info = sim.step(w)
        done |= terminated | truncated
        theta, has_pair = info["theta"], info["has_pair"]
        if done.all():
            break
    w = np.concatenate(turns)
    out = {"steps": len(w), "w_rad_s_p50_p90_p99_max": np.percentile(w, [50, 90, 99, 100]).round(3).tolist(),
           "share_w_above_0.2": round(float((w > 0.2).mean()), 3)}
    for t in EXPOSURES_S:
        out[f"centre_blur_px_at_{t * 1000:.0f}ms_p50_p90_p99"] = (
            fx_px * t * np.percentile(w, [50, 90, 99])).round(1).tolist()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dirs", nargs="*", type=Path)
    parser.add_argument("--camera", default="d435")
    parser.add_argument("--simulator", action="append", default=[], metavar="POLICY")
    parser.add_argument("--conditions", default="lab")
    args = parser.parse_args()
    fx = CAMERA_INTRINSICS[args.camera].fx
    print(f"camera {args.camera}: fx {fx:.1f} px")
    for d in args.dirs:
        print(d, json.dumps(summarise(d, fx)))
    for name in args.simulator:
        figures = simulated(name, args.conditions, fx)
        print(f"{name} in the simulator, {args.conditions}:", json.dumps(figures))


if __name__ == "__main__":
    main()
