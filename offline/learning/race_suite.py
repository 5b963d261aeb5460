"""`racer evaluate POLICY --suite race`: lap times at the policy's own speed.

The race suite drives the ovals in both directions, the stress suite's tight S-bends and hairpins and the
169 segment tracks, every track from every start, under the simulator's ``finish="line"`` rule: a run
ends when the robot crosses the line through the finish marker across the track, and its lap time is
the time from the start to that crossing (offline/world/rules.py decides the crossing). Each robot's
speed is the policy's: ``command(state, theta, has_pair) -> (w rad/s, v units/s)`` of
onboard/control/policy.py, the contract's mapping (``contract.speeds``); a steering-only (contract
version 1) policy drives at its constant training speed.

Per group: Finish % (runs that crossed the line), AVG Distance %, lap time (mean over the finished runs,
s), average speed (mean over the finished runs of the distance driven to the crossing over the lap
time, m/s), jitter (mean |w_t - w_(t-1)| per step, rad/s), speed jitter (mean |v_t - v_(t-1)| per
step, m/s), deviation and mean steps, with the finishes per start.
"""

from __future__ import annotations

import numpy as np

from offline.learning.evaluate import (
    STARTS,
    Episode,
    EvaluationSetting,
    finishes_per_start,
    group_by,
    hairpin_specs,
    run_batch,
    segment_specs,
    summarise,
    tight_specs,
)
from onboard import contract as C

# (group name, track specs or None for the 169 segment tracks, runs per run of the suite); every track
# from every start. The ovals run 10 times as often: a group of 2 tracks needs the runs to say much.
RACE_GROUPS = (
    ("oval CW", ("oval-cw",), 10),
    ("oval ACW", ("oval-acw",), 10),
    *((f"tight S-bends, inner radius {r}", tight_specs(r), 1) for r in (6, 5, 4)),
    *((f"hairpins 120-180 deg, inner radius {r}", hairpin_specs(r), 1) for r in (10, 6)),
    ("segments", None, 1),
)
RACE_FINISH = "line"


def race_episodes(groups, runs: int) -> list[Episode]:
    """Every track of every group from every start, `runs` times the group's factor, labelled with its
    group."""
    return [Episode(spec, start, {"group": name}) for name, specs, factor in groups
            for spec in (specs if specs is not None else segment_specs()) for start in STARTS
            for _ in range(runs * factor)]


def summarise_race(rows: list[dict]) -> dict:
    """summarise's fields, the finishes per start, and lap_time_s, avg_speed_m_s (None without a finished
    run) and speed_jitter_m_s."""
    done = [r for r in rows if r["finished"]]
    transitions = sum(max(r["steps"] - 1, 0) for r in rows)
    lap = float(np.mean([r["lap_time_s"] for r in done])) if done else None
    speed = (float(np.mean([r["distance_units"] / r["lap_time_s"] for r in done])) * C.UNIT_LENGTH_M
             if done else None)
    return summarise(rows) | {
        "finishes_per_start": finishes_per_start(rows),
        "lap_time_s": lap,
        "avg_speed_m_s": speed,
        "speed_jitter_m_s": sum(r["sum_abs_dv"] for r in rows) / max(transitions, 1) * C.UNIT_LENGTH_M,
    }


def race_groups(batches, label: str, noise: bool, condition: EvaluationSetting, runs: int) -> dict[str, dict]:
    """The race suite's groups (evaluate.py's suite interface): one batch of every RACE_GROUPS episode."""
    groups = RACE_GROUPS
    rows = run_batch(batches.policy, race_episodes(groups, runs), noise=noise, condition=condition,
                     seed=batches.next_seed(), max_steps=batches.max_steps, desc=f"race, {label}",
                     conditions=batches.conditions, speed_scale=batches.speed_scale, finish=RACE_FINISH)
    by_group = group_by(rows, "group")
    return {f"{label}, {name}": summarise_race(by_group[(name,)]) for name, *_ in groups}


def race_markdown(data: dict) -> list[str]:
    """The race suite's table: one row per group."""
    head = ("| group | episodes | L | C | R | Finish % | lap time s | avg speed m/s | AVG Distance % | "
            "jitter rad/s | speed jitter m/s | deviation units | mean steps |")
    lines = [f"### race ({data['runs']} run(s) per track and start, the ovals 10 times as many; finish line, "
             "the policy's speed)", "",
             head, "|" + "---|" * (head.count("|") - 1)]
    for name, g in data["groups"].items():
        starts = g["finishes_per_start"]
        cells = [name, str(g["episodes"]), *(str(starts[s]) for s in STARTS), f"{g['finish_pct']:.2f}",
                 _maybe(g["lap_time_s"], ".2f"), _maybe(g["avg_speed_m_s"], ".3f"),
                 f"{g['avg_distance_pct']:.2f}", f"{g['jitter']:.4f}", f"{g['speed_jitter_m_s']:.4f}",
                 f"{g['deviation']:.3f}", f"{g['mean_steps']:.1f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return [*lines, ""]


def _maybe(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)
