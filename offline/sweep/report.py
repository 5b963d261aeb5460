"""`racer sweep report DIR`: a study's results per configuration and per trial, from the trials' own files.

The study is DIR/study.toml (the config of the last `racer sweep` into DIR); its trials are read from
DIR/trials/<id>/ (result.json when done, error.txt when failed, neither when not run yet). A
configuration is a grid point without its seed. Per configuration, across its done trials: IQM and
mean finish % over every task of every seed with their 95 % stratified-bootstrap intervals (stats.py),
the worst seed (lowest mean over the tasks), the share of seeds that meet every evaluated goal
(goals.py) and each goal's count, and the performance profile. Per trial: its seed, status, mean
finish % per suite, goals, and its policy file.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from offline.sweep import goals as G
from offline.sweep.runner import ERROR_FILE, RESULT_FILE, is_done, trial_dir
from offline.sweep.stats import aggregates, performance_profile
from offline.sweep.study import load_study
from onboard.errors import ConfigError


def trial_entry(out: Path, trial, baseline: dict | None) -> dict:
    """One trial's row: status, seed, tasks (finish % per task), suites (mean per suite), goals, policy."""
    folder = trial_dir(out, trial)
    entry = {"trial": trial.trial_id, "configuration": trial.label, "seed": trial.seed, "point": trial.point,
             "folder": str(folder.relative_to(out))}
    if is_done(out, trial):
        result = json.loads((folder / RESULT_FILE).read_text())
        tasks = G.task_scores(result["evaluation"])
        goals = G.check_goals(trial.train["algo"], result["evaluation"], baseline)
        suites = {}
        for task, score in tasks.items():
            suites.setdefault(task.split(":")[0], []).append(score)
        return entry | {"status": "done", "tasks": tasks,
                        "mean_finish_pct": float(np.mean(list(tasks.values()))),
                        "suites": {s: float(np.mean(v)) for s, v in suites.items()},
                        "goals": goals, "meets_goals": G.meets_goals(goals),
                        "policy": str((folder / "policy.onnx").relative_to(out)),
                        "selection": result["training"]["selection"], "node": result.get("node")}
    if (folder / ERROR_FILE).is_file():
        return entry | {"status": "failed", "error": (folder / ERROR_FILE).read_text().splitlines()[0]}
    return entry | {"status": "not run"}


def configuration_entry(label: str, rows: list[dict]) -> dict:
    """The statistics of one configuration's trials (rows: trial entries, any status)."""
    done = sorted((r for r in rows if r["status"] == "done"), key=lambda r: r["seed"])
    entry = {"configuration": label, "seeds": [r["seed"] for r in rows],
             "done": len(done), "failed": sum(r["status"] == "failed" for r in rows),
             "not_run": sum(r["status"] == "not run" for r in rows)}
    if not done:
        return entry
    tasks = list(done[0]["tasks"])
    per_task = {task: [r["tasks"][task] for r in done] for task in tasks}
    worst = min(done, key=lambda r: r["mean_finish_pct"])
    goal_counts = {}
    for r in done:
        for goal in r["goals"]:
            counts = goal_counts.setdefault(goal["goal"], {G.MET: 0, G.MISSED: 0, G.NOT_EVALUATED: 0})
            counts[goal["status"]] += 1
    return entry | aggregates(per_task) | {
        "tasks": tasks,
        "worst_seed": {k: worst[k] for k in ("seed", "trial", "mean_finish_pct")},
        "meet_goals": sum(r["meets_goals"] is True for r in done),
        "goals_evaluated": any(r["meets_goals"] is not None for r in done),
        "goals": goal_counts,
        "profile": performance_profile(per_task),
    }


def build_report(out: str | Path, baseline_path: str | Path | None = G.DEFAULT_BASELINE) -> dict:
    """The whole report as a JSON-ready dict: {study, trials, configurations}."""
    out = Path(out)
    if not (out / "study.toml").is_file():
        raise ConfigError(f"{out} holds no study (no study.toml): run `racer sweep CONFIG.toml --out {out}`")
    study = load_study(out / "study.toml")
    baseline = G.load_baseline(baseline_path)
    trials = [trial_entry(out, trial, baseline) for trial in study.trials()]
    by_label: dict[str, list[dict]] = {}
    for row in trials:
        by_label.setdefault(row["configuration"], []).append(row)
    known = {t["trial"] for t in trials}
    others = sorted(p.name for p in (out / "trials").glob("*") if p.is_dir() and p.name not in known)
    return {"study": str(out / "study.toml"), "baseline": str(baseline_path) if baseline else None,
            "trials": trials, "other_trial_folders": others,
            "configurations": [configuration_entry(label, rows) for label, rows in by_label.items()]}


def _interval(stat: dict | None) -> str:
    if stat is None:
        return "-"
    ci = stat["ci"]
    return f"{stat['value']:.2f} [{ci[0]:.2f}, {ci[1]:.2f}]" if ci else f"{stat['value']:.2f} [one seed]"


def markdown(report: dict) -> str:
    """The report as markdown: configurations, goals per configuration, trials."""
    trials = report["trials"]
    lines = [f"Study `{report['study']}`: {len(trials)} trials, "
             f"{sum(t['status'] == 'done' for t in trials)} done, "
             f"{sum(t['status'] == 'failed' for t in trials)} failed.", ""]
    lines += _configuration_table(report["configurations"])
    for c in report["configurations"]:
        if c.get("goals"):
            lines += ["", f"Goals of {c['configuration']} (seeds):", "",
                      "| goal | met | missed | not evaluated |", "|---|---|---|---|"]
            lines += [f"| {goal} | {n[G.MET]} | {n[G.MISSED]} | {n[G.NOT_EVALUATED]} |"
                      for goal, n in c["goals"].items()]
    lines += ["", *_trial_table(trials)]
    if report["other_trial_folders"]:
        lines += ["", f"Left out: {len(report['other_trial_folders'])} trial folders of other configs."]
    return "\n".join(lines) + "\n"


def _configuration_table(configurations: list[dict]) -> list[str]:
    lines = ["| configuration | seeds done | IQM finish % [95 % CI] | mean finish % [95 % CI] | worst seed "
             "| seeds meeting the goals |", "|---|---|---|---|---|---|"]
    for c in configurations:
        worst = c.get("worst_seed")
        worst_text = f"seed {worst['seed']}: {worst['mean_finish_pct']:.2f}" if worst else "-"
        meets = "-" if not c["done"] else \
            f"{c['meet_goals']} / {c['done']}" if c["goals_evaluated"] else "not evaluated"
        lines.append(f"| {c['configuration']} | {c['done']} of {len(c['seeds'])} | "
                     f"{_interval(c.get('iqm'))} | {_interval(c.get('mean'))} | {worst_text} | {meets} |")
    return lines


def _trial_table(trials: list[dict]) -> list[str]:
    lines = ["| trial | configuration | seed | status | mean finish % | per suite | goals | policy |",
             "|---|---|---|---|---|---|---|---|"]
    for t in trials:
        head = f"| {t['trial']} | {t['configuration']} | {t['seed']} | {t['status']} |"
        if t["status"] != "done":
            lines.append(f"{head} | | {t.get('error', '')} | |")
            continue
        suites = ", ".join(f"{s} {v:.2f}" for s, v in t["suites"].items())
        counts = [sum(g["status"] == s for g in t["goals"]) for s in (G.MET, G.MISSED, G.NOT_EVALUATED)]
        goals = "{} met, {} missed, {} not evaluated".format(*counts)
        lines.append(f"{head} {t['mean_finish_pct']:.2f} | {suites} | {goals} | {t['policy']} |")
    return lines


def write_plots(report: dict, plots_dir: str | Path) -> list[Path]:
    """DIR/performance_profile.png: every configuration's profile with its band."""
    from offline.tools.plots import plot_performance_profiles

    profiles = {c["configuration"]: c["profile"] for c in report["configurations"] if c.get("profile")}
    if not profiles:
        return []
    return [plot_performance_profiles(profiles, Path(plots_dir) / "performance_profile.png")]
