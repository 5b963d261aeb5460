"""`racer evaluate POLICY.onnx|pursuit`: the paper's simulated tables, and where the heuristic breaks.

Every episode of a suite runs in one batch of the simulator (offline/world/sim.py BatchSim, autoreset off),
one batch per track-noise setting and condition, and the policy acts through onboard/control/policy.py: the
code path of the robot, batched.

Suites (``--suite``, default ``all`` unless ``--track`` is given):

- ``segments``: each of the 169 two-segment tracks (angles -90..90 in 15-degree steps) once, from the
  centre start: the paper's Table 1. Also split into tracks turning left overall (angle sum < 0) and
  right (sum > 0), mirror images of each other, to show a turning bias.
- ``oval``: oval-cw and oval-acw x starts L / C / R x 30 runs: the paper's oval table, finishes per
  start.
- ``stress``: the conditions where steering toward the pair midpoint fails: tight S-bends (inner
  radius 6, 5, 4), hairpins (120 to 180 degrees, inner radius 10 and 6), the narrower field of view
  of the d435, detection noise, detection dropout, all three together, and a narrower track (see
  STRESS below).
- ``race`` (not part of ``all``): lap times at the policy's own speed to the finish line
  (offline/learning/race_suite.py).
- ``--track SPEC`` (repeatable): any track spec of offline/world/track.py from every start.

``--suite`` is repeatable and takes comma lists (``--suite segments,oval``); suites run in the order
given, each once.

Each suite runs once per track-noise setting (``--noise``). Every table reports Finish % (share of
episodes that saw the finish marker), AVG Distance % (mean completion: the fraction of pair midpoints
passed, 100 % on a finish), jitter (mean |w_t - w_(t-1)| per step, rad/s, over all steps of the
group), deviation (mean absolute distance to the continuous centre line per step, units) and mean
steps per episode. Results are deterministic for a given ``--seed``.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from onboard.control.policy import load_policy
from onboard.errors import ConfigError

STARTS = ("L", "C", "R")
NOISE_SETTINGS = {"off": (False,), "on": (True,), "both": (False, True)}
NOISE_LABEL = {False: "no-noise track", True: "noise track"}
OVAL_SPECS = {"CW": "oval-cw", "ACW": "oval-acw"}
DEFAULT_RUNS = {"segments": 1, "oval": 30, "stress": 3, "race": 1, "track": 10}


@dataclass(frozen=True)
class EvaluationSetting:
    """Simulator settings shared by one batch: camera, detection noise and dropout, track width."""

    camera: str = "paper"
    detection_noise: float | None = None  # std of detected x, z per unit of distance (None: the preset's)
    dropout: float | None = None  # probability that a visible marker goes undetected (None: preset's)
    width: float = 2.0  # units

    def label(self) -> str:
        parts = [f"camera {self.camera}"]
        if self.detection_noise is not None:
            parts.append(f"detection noise {self.detection_noise:g}")
        if self.dropout is not None:
            parts.append(f"dropout {self.dropout:g}")
        if self.width != 2.0:
            parts.append(f"width {self.width:g}")
        return ", ".join(parts)


@dataclass(frozen=True)
class Episode:
    """One episode to run: a track spec, a start, and the labels it is grouped by."""

    spec: str
    start: str
    labels: dict = field(default_factory=dict, hash=False, compare=False)


# The stress suite: (name, track specs or None for the 169 segment tracks, starts, condition overrides).
# Tracks of their own start with a 5-pair straight, so the robot enters the hard part from a straight,
# and run from every start; the segment tracks run from the centre, as in Table 1.


def tight_specs(radius: float) -> tuple[str, ...]:
    """S-bends of 90 and 45 degrees both ways at one inner radius, after a straight lead-in."""
    return tuple(f"0x5,{a}@{radius:g},{-a}@{radius:g}" for a in (-90, 90, -45, 45))


def hairpin_specs(radius: float) -> tuple[str, ...]:
    """Single turns of 120, 150 and 180 degrees both ways at one inner radius, straight in and out."""
    return tuple(f"0x5,{a}@{radius:g},0x10" for a in (-120, 120, -150, 150, -180, 180))


STRESS = (
    *((f"tight S-bends, inner radius {r}", tight_specs(r), STARTS, {}) for r in (6, 5, 4)),
    *((f"hairpins 120-180 deg, inner radius {r}", hairpin_specs(r), STARTS, {}) for r in (10, 6)),
    ("segments, d435 camera", None, ("C",), {"camera": "d435"}),
    ("segments, detection noise 0.1", None, ("C",), {"detection_noise": 0.1}),
    ("segments, dropout 0.3", None, ("C",), {"dropout": 0.3}),
    ("segments, d435 + noise 0.05 + dropout 0.2", None, ("C",),
     {"camera": "d435", "detection_noise": 0.05, "dropout": 0.2}),
    ("segments, width 1.5", None, ("C",), {"width": 1.5}),
)


def segment_specs() -> tuple[str, ...]:
    from offline.world.track import TWO_SEGMENT_SPECS

    return TWO_SEGMENT_SPECS


def turn_direction(spec: str) -> str:
    """'left', 'right' or 'straight' by the sum of the segments' turn angles (negative = left)."""
    from offline.world.track import parse_spec

    total = sum(s.angle_deg for s in parse_spec(spec))
    return "left" if total < 0 else "right" if total > 0 else "straight"


def run_batch(policy, episodes: list[Episode], *, noise: bool, condition: EvaluationSetting, seed: int,
              max_steps: int, desc: str = "", conditions: str = "ideal", speed_scale: float = 1.0,
              finish: str = "seen") -> list[dict]:
    """Run all episodes at once under the named world conditions (offline/world/conditions.py) with v
    and w x speed_scale; one dict per episode with its outcome and per-step sums. Under the finish rule
    "line" (the race suite) each robot drives at the speed its policy commands (``command``) to the
    finish line, and each dict also holds its lap time (s, NaN unless finished), the distance driven to
    the line (units) and the sum of |v_t - v_(t-1)|."""
    from tqdm import tqdm

    from offline.world.sim import BatchSim

    n, race = len(episodes), finish == "line"
    sim = BatchSim(
        n, tracks=[e.spec for e in episodes], starts=[e.start for e in episodes], track_noise=noise,
        camera=camera_for(condition), width=condition.width, max_steps=max_steps, seed=seed,
        autoreset=False, conditions=conditions, speed_scale=speed_scale, finish=finish,
    )
    obs = sim.reset(seed=seed)
    has_pair, theta = sim.observed_pair()
    done, finished = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    sums = {key: np.zeros(n) for key in ("abs_dw", "abs_dv", "deviation")}
    kept = {key: np.zeros(n) for key in ("progress", "lap_time_s", "distance_units")}  # at an episode's end
    steps = np.zeros(n, dtype=np.int64)
    prev_w, prev_v = np.zeros(n), np.zeros(n)
    with tqdm(total=n, desc=desc, unit="ep", file=sys.stderr, leave=False) as bar:
        for t in range(max_steps):
            w, v = policy.command(obs, theta, has_pair) if race else (policy.act(obs, theta, has_pair), None)
            w, v = np.where(done, 0.0, w), (None if v is None else np.where(done, 0.0, v))
            obs, _, terminated, truncated, info = sim.step(w, v)
            active = ~done
            if t > 0:
                sums["abs_dw"] += np.where(active, np.abs(w - prev_w), 0.0)
                if race:
                    sums["abs_dv"] += np.where(active, np.abs(v - prev_v), 0.0)
            sums["deviation"] += np.where(active, np.abs(info["deviation"]), 0.0)
            steps += active
            prev_w, prev_v = w, v
            ended = active & (terminated | truncated)
            finished |= ended & info["finished"]
            ends = {**info, "progress": np.where(info["finished"], 1.0, info["progress"])}
            kept = {key: np.where(ended, ends[key], value) for key, value in kept.items()}
            done |= ended
            theta, has_pair = info["theta"], info["has_pair"]
            bar.update(int(ended.sum()))
            if done.all():
                break
    kept = {key: np.where(done, value, info[key]) for key, value in kept.items()}  # never ended in time
    rows = []
    for i, e in enumerate(episodes):
        row = {**e.labels, "spec": e.spec, "start": e.start, "finished": bool(finished[i]),
               "progress": float(kept["progress"][i]), "steps": int(steps[i]),
               "sum_abs_dw": float(sums["abs_dw"][i]), "sum_deviation": float(sums["deviation"][i])}
        if race:
            row |= {"lap_time_s": float(kept["lap_time_s"][i]) if finished[i] else float("nan"),
                    "distance_units": float(kept["distance_units"][i]),
                    "sum_abs_dv": float(sums["abs_dv"][i])}
        rows.append(row)
    return rows


def camera_for(condition: EvaluationSetting):
    """The condition's camera preset with its detection noise and dropout replaced where given."""
    from offline.world.camera import camera_model

    camera = camera_model(condition.camera)
    changes = {}
    if condition.detection_noise is not None:
        changes["noise_per_unit"] = condition.detection_noise
    if condition.dropout is not None:
        changes["dropout"] = condition.dropout
    return dataclasses.replace(camera, **changes).validate()


def summarise(rows: list[dict]) -> dict:
    """finish_pct, avg_distance_pct, jitter (rad/s per step), deviation (units), steps, episodes."""
    steps = sum(r["steps"] for r in rows)
    transitions = sum(max(r["steps"] - 1, 0) for r in rows)
    return {
        "episodes": len(rows),
        "finished": sum(r["finished"] for r in rows),
        "finish_pct": 100.0 * float(np.mean([r["finished"] for r in rows])),
        "avg_distance_pct": 100.0 * float(np.mean([r["progress"] for r in rows])),
        "jitter": sum(r["sum_abs_dw"] for r in rows) / max(transitions, 1),
        "deviation": sum(r["sum_deviation"] for r in rows) / max(steps, 1),
        "mean_steps": steps / len(rows),
    }


def group_by(rows: list[dict], *keys: str) -> dict[tuple, list[dict]]:
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in keys), []).append(r)
    return groups


def finishes_per_start(rows: list[dict]) -> dict[str, int]:
    return {s: sum(r["finished"] for r in rows if r["start"] == s) for s in STARTS}


@dataclass
class Batches:
    """Runs the batches of one evaluation: its policy and step limit, and a distinct seed for each batch,
    drawn in the order the batches run (so results are fixed for a --seed)."""

    policy: object  # a Policy of onboard/control/policy.py, or the pursuit baseline
    max_steps: int
    seed: int
    conditions: str = "ideal"  # the world conditions of every batch (offline/world/conditions.py)
    speed_scale: float = 1.0  # v and w x this in every batch (onboard/daemon/speeds.py scale_command)

    def __post_init__(self):
        self._seeds = iter(range(self.seed * 1000, self.seed * 1000 + 1000))

    def next_seed(self) -> int:
        """The seed of the next batch."""
        return next(self._seeds)

    def run(self, episodes: list[Episode], noise: bool, condition: EvaluationSetting,
            desc: str) -> list[dict]:
        return run_batch(self.policy, episodes, noise=noise, condition=condition, seed=self.next_seed(),
                         max_steps=self.max_steps, desc=desc, conditions=self.conditions,
                         speed_scale=self.speed_scale)


def segments_groups(batches: Batches, label: str, noise: bool, condition: EvaluationSetting,
                    runs: int) -> dict[str, dict]:
    """The 169 segment tracks from the centre, all and split by turn direction."""
    episodes = [Episode(s, "C", {"direction": turn_direction(s)}) for s in segment_specs()
                for _ in range(runs)]
    rows = batches.run(episodes, noise, condition, f"segments, {label}")
    groups = {label: summarise(rows)}
    for direction in ("left", "right"):
        groups[f"{label}, turning {direction}"] = summarise([r for r in rows if r["direction"] == direction])
    return groups


def oval_groups(batches: Batches, label: str, noise: bool, condition: EvaluationSetting,
                runs: int) -> dict[str, dict]:
    """Both ovals from every start, each with its finishes per start, and their total."""
    episodes = [Episode(spec, start, {"direction": name}) for name, spec in OVAL_SPECS.items()
                for start in STARTS for _ in range(runs)]
    rows = batches.run(episodes, noise, condition, f"oval, {label}")
    groups = {}
    for name in OVAL_SPECS:
        mine = [r for r in rows if r["direction"] == name]
        groups[f"{label}, {name}"] = summarise(mine) | {"finishes_per_start": finishes_per_start(mine)}
    groups[f"{label}, total"] = summarise(rows)
    return groups


def stress_groups(batches: Batches, label: str, noise: bool, condition: EvaluationSetting,
                  runs: int) -> dict[str, dict]:
    """One batch per STRESS row, its condition overrides applied to `condition`."""
    groups = {}
    for name, specs, starts, overrides in STRESS:
        cond = dataclasses.replace(condition, **overrides)
        chosen = specs if specs is not None else segment_specs()
        episodes = [Episode(s, start) for s in chosen for start in starts for _ in range(runs)]
        rows = batches.run(episodes, noise, cond, f"stress: {name}, {label}")
        groups[f"{label}, {name}"] = summarise(rows) | {"condition": cond.label()}
    return groups


def track_groups(batches: Batches, label: str, noise: bool, condition: EvaluationSetting, runs: int, *,
                 tracks: list[str]) -> dict[str, dict]:
    """Each --track spec from every start, with its finishes per start."""
    episodes = [Episode(s, start, {"track": s}) for s in tracks for start in STARTS for _ in range(runs)]
    rows = batches.run(episodes, noise, condition, f"tracks, {label}")
    return {f"{label}, {spec}": summarise(mine) | {"finishes_per_start": finishes_per_start(mine)}
            for (spec,), mine in group_by(rows, "track").items()}


SUITE_GROUPS = {"segments": segments_groups, "oval": oval_groups, "stress": stress_groups}


def evaluate(policy_name: str, *, suites: list[str], tracks: list[str], noise: str = "both",
             condition: EvaluationSetting = EvaluationSetting(), runs: int | None = None, seed: int = 0,
             max_steps: int = 2000, conditions: str = "ideal", speed_scale: float = 1.0) -> dict:
    """All requested suites -> a JSON-ready dict {policy, settings, suites: {name: {groups, ...}}}."""
    policy = load_policy(policy_name)
    result = {
        "policy": policy_name,
        "algorithm": policy.contract.algorithm,
        "settings": {"noise": noise, "condition": dataclasses.asdict(condition), "runs": runs, "seed": seed,
                     "max_steps": max_steps, "conditions": conditions, "speed_scale": speed_scale},
        "suites": {},
    }
    batches = Batches(policy, max_steps, seed, conditions, speed_scale)
    for suite in suites:
        n_runs = runs if runs is not None else DEFAULT_RUNS[suite]
        suite_groups = groups_of(suite, tracks)
        groups = {}
        for noise_on in NOISE_SETTINGS[noise]:
            groups |= suite_groups(batches, NOISE_LABEL[noise_on], noise_on, condition, n_runs)
        result["suites"][suite] = {"runs": n_runs, "groups": groups}
    return result


def groups_of(suite: str, tracks: list[str]):
    """The function that runs a suite's groups (the race suite's lives in its own module)."""
    if suite == "race":
        from offline.learning.race_suite import race_groups

        return race_groups
    return partial(track_groups, tracks=tracks) if suite == "track" else SUITE_GROUPS[suite]


def markdown(result: dict) -> str:
    """The result as markdown tables, one per suite."""
    lines = [f"Policy `{result['policy']}` ({result['algorithm']}), seed {result['settings']['seed']}, "
             f"{EvaluationSetting(**result['settings']['condition']).label()}"
             f"{conditions_label(result['settings'].get('conditions', 'ideal'))}"
             f"{speed_label(result['settings'].get('speed_scale', 1.0))}", ""]
    for suite, data in result["suites"].items():
        if suite == "race":
            from offline.learning.race_suite import race_markdown

            lines += race_markdown(data)
            continue
        lines += [f"### {suite} ({data['runs']} run(s) per track and start)", ""]
        per_start = any("finishes_per_start" in g for g in data["groups"].values())
        head = "| group | episodes | " + ("L | C | R | " if per_start else "")
        head += "Finish % | AVG Distance % | jitter rad/s | deviation units | mean steps |"
        lines += [head, "|" + "---|" * (head.count("|") - 1)]
        for name, g in data["groups"].items():
            starts = g.get("finishes_per_start")
            cells = [name, str(g["episodes"])]
            if per_start:
                cells += [str(starts[s]) if starts else "" for s in STARTS]
            cells += [f"{g['finish_pct']:.2f}", f"{g['avg_distance_pct']:.2f}", f"{g['jitter']:.4f}",
                      f"{g['deviation']:.3f}", f"{g['mean_steps']:.1f}"]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def conditions_label(name: str) -> str:
    """The world conditions in a table's heading: nothing for the ideal world (the default)."""
    return "" if name == "ideal" else f", world conditions {name}"


def speed_label(scale: float) -> str:
    """The speed scale in a table's heading: nothing at the training speed (the default)."""
    return "" if scale == 1.0 else f", speed scale {scale:g}"


SUITES = ("segments", "oval", "stress")  # "all"
EXTRA_SUITES = ("race",)  # only by name


def suite_names(values: list[str]) -> list[str]:
    """--suite values (each a name or a comma list; 'all' = every suite) -> suites in order, each once."""
    names: list[str] = []
    for value in values:
        for name in value.split(","):
            name = name.strip()
            if name not in (*SUITES, *EXTRA_SUITES, "all"):
                raise ConfigError(f"unknown suite {name!r}: use {', '.join((*SUITES, *EXTRA_SUITES))} or all")
            names += [s for s in (SUITES if name == "all" else (name,)) if s not in names]
    return names
