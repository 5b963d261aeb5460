"""The shortest lap any robot could drive on the race suite's tracks, against the racing baseline's.

    python benches/race_lap_bound.py [--baseline docs/results/race/pursuit_race_lab.json] [--json OUT]

Issue 16 asks for lap times 10 % shorter than the tuned baseline's on the stress tracks. The baseline
already drives at the Kobuki's cap (0.7 m/s), so a shorter lap needs a shorter path. This computes, per
race-suite group, a lower bound on the lap time: the shortest path from each start through every pair
(between its two markers, at least the crash distance from each) to the finish line, driven at the cap
from rest with kobuki_core's linear acceleration limit, on the designed (noise-free) track. It ignores
the camera (a real path must keep a pair in view), the turn-rate cap and the angular limiter, so no
policy can beat it; the bound's ratio to the baseline's mean lap time says how much shorter a lap can
be at all.

The shortest path through a sequence of segments (the gates) is a convex problem in the positions along
the gates: scipy's L-BFGS-B finds its optimum.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from kobuki.kinematics import KOBUKI_CORE_LIMITS
from offline.learning.evaluate import STARTS, segment_specs
from offline.learning.race_suite import RACE_GROUPS
from offline.world.rules import finish_line
from offline.world.track import build_track
from onboard import contract as C

ACCEL_UNITS_S2 = KOBUKI_CORE_LIMITS.linear_accel_m_s2 / C.UNIT_LENGTH_M
CAP_UNITS_S = C.RACE_MAX_SPEED_UNITS_S


def gates(track, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """(a, b) (G, 2): the gate segments a path must cross, in order: each pair between its markers, at
    least `margin` from both, then the finish line."""
    ids, xy = track.marker_ids, track.marker_xy
    lefts = xy[[int(np.flatnonzero(ids == 2 * k - 1)[0]) for k in range(1, track.num_pairs + 1)]]
    rights = xy[[int(np.flatnonzero(ids == 2 * k)[0]) for k in range(1, track.num_pairs + 1)]]
    across = (rights - lefts) / np.linalg.norm(rights - lefts, axis=1, keepdims=True)
    line = finish_line(track)
    side = np.array([-line.forward[1], line.forward[0]])
    a = np.vstack([lefts + margin * across, line.point + line.half_length * side])
    b = np.vstack([rights - margin * across, line.point - line.half_length * side])
    return a, b


def shortest_path(start: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[float, np.ndarray]:
    """(length, points (G + 1, 2)) of the shortest path from `start` through the gate segments a -> b."""

    def points(t):
        return np.vstack([start, a + t[:, None] * (b - a)])

    def length(t):
        p = points(t)
        steps = np.diff(p, axis=0)
        norms = np.maximum(np.linalg.norm(steps, axis=1), 1e-12)
        unit = steps / norms[:, None]
        grad_points = np.zeros_like(p)
        grad_points[:-1] -= unit
        grad_points[1:] += unit
        return float(norms.sum()), np.einsum("gj,gj->g", grad_points[1:], b - a)

    result = minimize(length, np.full(len(a), 0.5), jac=True, method="L-BFGS-B", bounds=[(0.0, 1.0)] * len(a))
    return float(result.fun), points(result.x)


def lap_time_bound_s(length_units: float) -> float:
    """The time to drive length_units from rest at the cap, accelerating at the limiter's rate."""
    ramp = CAP_UNITS_S**2 / (2 * ACCEL_UNITS_S2)
    if length_units <= ramp:
        return float(np.sqrt(2 * length_units / ACCEL_UNITS_S2))
    return CAP_UNITS_S / ACCEL_UNITS_S2 + (length_units - ramp) / CAP_UNITS_S


def group_bounds(margin: float) -> dict[str, dict]:
    """Per race-suite group: the mean over its tracks and starts of the centre line's lap at the cap and
    of the shortest path's, and the closest the shortest paths come to a marker (units)."""
    out = {}
    for name, specs, _ in RACE_GROUPS:
        centre, shortest, clearance = [], [], np.inf
        for spec in specs if specs is not None else segment_specs():
            track = build_track(spec)
            a, b = gates(track, margin)
            markers = track.marker_xy[track.marker_ids != C.FINISH_ID]
            for start in STARTS:
                x, y, _ = track.start_pose(start)
                length, path = shortest_path(np.array([x, y]), a, b)
                shortest.append(lap_time_bound_s(length))
                centre.append(lap_time_bound_s(track.length))
                dense = np.vstack([np.linspace(p, q, 20) for p, q in zip(path[:-1], path[1:], strict=True)])
                gaps = np.linalg.norm(dense[:, None, :] - markers[None], axis=2).min()
                clearance = min(clearance, float(gaps))
        out[name] = {"centre_line_lap_s": float(np.mean(centre)), "shortest_lap_s": float(np.mean(shortest)),
                     "min_marker_clearance_units": clearance}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, default=Path("docs/results/race/pursuit_race_lab.json"))
    parser.add_argument("--margin", type=float, default=C.CRASH_DISTANCE_UNITS,
                        help="clearance from every marker, units (default the crash distance)")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    baseline = json.loads(args.baseline.read_text())["suites"]["race"]["groups"]
    bounds = group_bounds(args.margin)
    print("| group | baseline finish % | baseline lap s | centre line at the cap s "
          "| shortest path at the cap s | shortest / baseline |")
    print("|---|---|---|---|---|---|")
    for name, row in bounds.items():
        base = next(v for k, v in baseline.items() if k.endswith(f", {name}"))
        lap = base["lap_time_s"]
        row |= {"baseline_finish_pct": base["finish_pct"], "baseline_lap_s": lap,
                "shortest_over_baseline": None if lap is None else row["shortest_lap_s"] / lap}
        ratio = "-" if lap is None else f"{row['shortest_over_baseline']:.3f}"
        print(f"| {name} | {base['finish_pct']:.1f} | {'-' if lap is None else f'{lap:.1f}'} | "
              f"{row['centre_line_lap_s']:.1f} | {row['shortest_lap_s']:.1f} | {ratio} |")
    if args.json:
        args.json.write_text(json.dumps({"margin_units": args.margin, "groups": bounds}, indent=1) + "\n")


if __name__ == "__main__":
    main()
