"""The goals one trained policy is held to (issue 15, docs/results.md "Goals, as measured"), checked on
a trial's evaluation, and the evaluation rows the statistics treat as tasks.

TD3: finish >= 98 % on the 169 segments, >= 95 % on the oval in both directions from every start, and
every stress row at least the pursuit baseline's (docs/results/pursuit.json); each with and without
track noise. DQN: >= 90 % on the segments. Racing (a trial evaluated on the race suite, issue 16, in
the simulator): >= 98 % finish in every race group; both ovals finished on every run at >= 0.6 m/s
on average; lap times on the stress tracks (S-bends, hairpins) >= 10 % shorter than the racing
baseline's (docs/results/race/pursuit_race_<conditions>.json) and never longer on the others. A goal
whose rows the trial's evaluation did not run is "not evaluated", never "missed"; so is a baseline
goal when the baseline was evaluated with other settings (runs, seed, condition, step limit,
conditions) than the trial.
"""

from __future__ import annotations

import json
from pathlib import Path

MET, MISSED, NOT_EVALUATED = "met", "missed", "not evaluated"
TD3_SEGMENTS_PCT, TD3_OVAL_PCT, DQN_SEGMENTS_PCT = 98.0, 95.0, 90.0
NOISE_LABELS = ("no-noise track", "noise track")
RACE_FINISH_PCT, RACE_OVAL_SPEED_M_S, RACE_STRESS_LAP_SHARE = 98.0, 0.6, 0.9
DEFAULT_BASELINE = Path(__file__).resolve().parents[2] / "docs" / "results" / "pursuit.json"
RACE_BASELINES = DEFAULT_BASELINE.parent / "race"  # pursuit_race_<conditions>.json
COMPARED_SETTINGS = ("runs", "seed", "condition", "max_steps", "conditions")  # what must match the baseline's


def task_scores(evaluation: dict) -> dict[str, float]:
    """Finish % per evaluation row that is a task of its own: the rows that split the same episodes
    again (segments turning left / right, the oval's total) are left out so no episode counts twice."""
    tasks = {}
    for suite, data in evaluation["suites"].items():
        for group, row in data["groups"].items():
            if ", turning " in group or group.endswith(", total"):
                continue
            tasks[f"{suite}: {group}"] = float(row["finish_pct"])
    return tasks


def load_baseline(path: str | Path | None = DEFAULT_BASELINE) -> dict | None:
    """The pursuit baseline's evaluation (`racer evaluate pursuit --json`), or None when there is none."""
    if path is None or not Path(path).is_file():
        return None
    return json.loads(Path(path).read_text())


def _goal(name: str, status: str, detail: str) -> dict:
    return {"goal": name, "status": status, "detail": detail}


def _threshold(evaluation: dict, suite: str, label: str, pct: float) -> dict:
    name = f"{suite}, {label}: finish >= {pct:g} %"
    row = evaluation["suites"].get(suite, {}).get("groups", {}).get(label)
    if row is None:
        return _goal(name, NOT_EVALUATED, f"no {suite} row on the {label}")
    return _goal(name, MET if row["finish_pct"] >= pct else MISSED, f"{row['finish_pct']:.2f} %")


def _oval(evaluation: dict, label: str) -> dict:
    name = f"oval, {label}: finish >= {TD3_OVAL_PCT:g} % both ways from every start"
    groups = evaluation["suites"].get("oval", {}).get("groups", {})
    rows = {d: groups.get(f"{label}, {d}") for d in ("CW", "ACW")}
    if any(row is None for row in rows.values()):
        return _goal(name, NOT_EVALUATED, f"no oval rows on the {label}")
    shares = {f"{d} {start}": 100.0 * count / (row["episodes"] / len(row["finishes_per_start"]))
              for d, row in rows.items() for start, count in row["finishes_per_start"].items()}
    worst = min(shares, key=shares.get)
    status = MET if shares[worst] >= TD3_OVAL_PCT else MISSED
    return _goal(name, status, f"worst {worst}: {shares[worst]:.2f} %")


def _stress(evaluation: dict, label: str, baseline: dict | None) -> dict:
    name = f"stress, {label}: every row >= the pursuit baseline's"
    groups = evaluation["suites"].get("stress", {}).get("groups", {})
    rows = {g: r for g, r in groups.items() if g.startswith(label + ", ")}
    if not rows:
        return _goal(name, NOT_EVALUATED, f"no stress rows on the {label}")
    base = (baseline or {}).get("suites", {}).get("stress", {}).get("groups", {})
    mine, theirs = evaluation["settings"], (baseline or {}).get("settings", {})
    differs = [k for k in COMPARED_SETTINGS if mine.get(k) != theirs.get(k)]
    if not base or differs or any(g not in base for g in rows):
        other = ", ".join(differs) or "rows"
        return _goal(name, NOT_EVALUATED, f"baseline evaluated with other {other}" if base else "no baseline")
    short = [g for g, r in rows.items() if r["finish_pct"] < base[g]["finish_pct"]]
    if not short:
        return _goal(name, MET, f"{len(rows)} rows")
    first = short[0]
    return _goal(name, MISSED, f"{len(short)} of {len(rows)} rows below, e.g. {first[len(label) + 2:]}: "
                               f"{rows[first]['finish_pct']:.2f} against {base[first]['finish_pct']:.2f} %")


def _race_finish(groups: dict) -> dict:
    name = f"race: finish >= {RACE_FINISH_PCT:g} % in every group"
    worst = min(groups, key=lambda g: groups[g]["finish_pct"])
    status = MET if groups[worst]["finish_pct"] >= RACE_FINISH_PCT else MISSED
    return _goal(name, status, f"worst {worst}: {groups[worst]['finish_pct']:.2f} %")


def _race_ovals(groups: dict) -> dict:
    name = f"race, ovals: every run finished at >= {RACE_OVAL_SPEED_M_S:g} m/s on average"
    ovals = {g: r for g, r in groups.items() if ", oval " in g}
    if not ovals:
        return _goal(name, NOT_EVALUATED, "no oval groups")
    short = {g: r for g, r in ovals.items()
             if r["finish_pct"] < 100.0 or (r["avg_speed_m_s"] or 0.0) < RACE_OVAL_SPEED_M_S}
    worst = min(ovals, key=lambda g: (ovals[g]["finish_pct"], ovals[g]["avg_speed_m_s"] or 0.0))
    speed = ovals[worst]["avg_speed_m_s"]
    return _goal(name, MISSED if short else MET, f"{worst}: {ovals[worst]['finish_pct']:.2f} % at "
                                                 + (f"{speed:.3f} m/s" if speed is not None else "-"))


def _race_laps(evaluation: dict, groups: dict) -> dict:
    conditions = evaluation["settings"].get("conditions", "ideal")
    name = (f"race: lap times <= {RACE_STRESS_LAP_SHARE:g} x pursuit-race's on the stress tracks, "
            "never longer on the others")
    base_path = RACE_BASELINES / f"pursuit_race_{conditions}.json"
    baseline = load_baseline(base_path)
    theirs = (baseline or {}).get("settings", {})
    differs = [k for k in (*COMPARED_SETTINGS, "noise") if evaluation["settings"].get(k) != theirs.get(k)]
    base = (baseline or {}).get("suites", {}).get("race", {}).get("groups", {})
    if not base or differs or any(g not in base for g in groups):
        return _goal(name, NOT_EVALUATED, f"no racing baseline {base_path.name} with these settings")
    short = []
    for group, row in groups.items():
        mine, best = row["lap_time_s"], base[group]["lap_time_s"]
        if best is None:  # the baseline finished no run: any finished run beats it
            continue
        share = RACE_STRESS_LAP_SHARE if ("S-bends" in group or "hairpins" in group) else 1.0
        if mine is None or mine > share * best:
            short.append(f"{group}: {'-' if mine is None else f'{mine:.1f}'} against {best:.1f} s")
    detail = f"{len(short)} of {len(groups)} slower, e.g. {short[0]}" if short else f"{len(groups)} groups"
    return _goal(name, MISSED if short else MET, detail)


def check_goals(algo: str, evaluation: dict, baseline: dict | None) -> list[dict]:
    """Each goal of `algo`'s policies: {goal, status (met, missed, not evaluated), detail}; a trial
    evaluated on the race suite is held to the racing goals as well."""
    if algo == "dqn":
        goals = [_threshold(evaluation, "segments", label, DQN_SEGMENTS_PCT) for label in NOISE_LABELS]
    else:
        goals = [_threshold(evaluation, "segments", label, TD3_SEGMENTS_PCT) for label in NOISE_LABELS]
        goals += [_oval(evaluation, label) for label in NOISE_LABELS]
        goals += [_stress(evaluation, label, baseline) for label in NOISE_LABELS]
    race = evaluation["suites"].get("race", {}).get("groups")
    if race:
        goals += [_race_finish(race), _race_ovals(race), _race_laps(evaluation, race)]
    return goals


def meets_goals(goals: list[dict]) -> bool | None:
    """True when every evaluated goal is met, False when one is missed, None when none was evaluated."""
    evaluated = [g for g in goals if g["status"] != NOT_EVALUATED]
    return None if not evaluated else all(g["status"] == MET for g in evaluated)
