"""`racer sweep report` on trial folders written here by hand: its numbers against the trials' own
results, the goals (met, missed, not evaluated), failed and unrun trials, and the files it writes."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import scipy.stats

from offline.sweep import goals as G
from offline.sweep.report import build_report
from offline.sweep.runner import record, trial_dir
from offline.sweep.study import load_study
from onboard.cli import main

STUDY = """
[train]
algo = "td3"
episodes = 40

[grid]
seed = [0, 1, 2, 3]
actor_lr = [0.0001, 0.0003]

[evaluate]
suites = ["segments", "oval"]
"""
BASELINE = json.loads(G.DEFAULT_BASELINE.read_text())


def evaluation(segments: tuple[float, float], oval_per_start: int = 30) -> dict:
    """A trial's evaluation: segments (no-noise, noise track) finish %, and both ovals with the given
    finishes out of 30 from the right start (30 from the others)."""
    groups = {}
    for label, pct in zip(G.NOISE_LABELS, segments, strict=True):
        groups[label] = {"finish_pct": pct, "episodes": 169}
        groups[f"{label}, turning left"] = {"finish_pct": 0.0, "episodes": 84}  # never a task of its own
    oval = {}
    for label in G.NOISE_LABELS:
        for d in ("CW", "ACW"):
            starts = {"L": 30, "C": 30, "R": oval_per_start}
            oval[f"{label}, {d}"] = {"finish_pct": 100 * sum(starts.values()) / 90, "episodes": 90,
                                     "finishes_per_start": starts}
        oval[f"{label}, total"] = {"finish_pct": 0.0, "episodes": 180}
    return {"settings": copy.deepcopy(BASELINE["settings"]),
            "suites": {"segments": {"runs": 1, "groups": groups}, "oval": {"runs": 30, "groups": oval}}}


@pytest.fixture
def study_dir(tmp_path):
    """Eight trials: lr 1e-4 seeds 0-3 done; lr 3e-4 seed 0 done, 1 failed, 2 and 3 not run."""
    (tmp_path / "study.toml").write_text(STUDY)
    trials = load_study(tmp_path / "study.toml").trials()
    scores = {(1e-4, 0): (100.0, 99.0), (1e-4, 1): (97.0, 100.0), (1e-4, 2): (100.0, 100.0),
              (1e-4, 3): (40.0, 50.0), (3e-4, 0): (99.5, 98.5)}
    for trial in trials:
        key = (trial.train["overrides"]["actor_lr"], trial.seed)
        if key in scores:
            result = {"trial": trial.trial_id, "training": {"selection": {"rule": "last"}},
                      "evaluation": evaluation(scores[key], oval_per_start=27 if key == (1e-4, 2) else 30)}
            record(tmp_path, trial, {"result": result, "files": {"policy.onnx": b"onnx"}, "log": ""})
        elif key == (3e-4, 1):
            record(tmp_path, trial, {"error": "ConfigError: boom", "log": "Traceback ..."})
    (tmp_path / "trials" / "an-old-trial").mkdir()
    return tmp_path, trials


def test_the_report_numbers_are_those_of_the_trials_own_results(study_dir):
    out, trials = study_dir
    report = build_report(out)
    first = report["configurations"][0]
    assert first["configuration"] == "td3 fast, actor_lr=0.0001"
    assert (first["done"], first["failed"], first["not_run"]) == (4, 0, 0)
    scores = []
    for trial in trials[::2]:  # the lr 1e-4 trials
        result = json.loads((trial_dir(out, trial) / "result.json").read_text())
        scores.append(list(G.task_scores(result["evaluation"]).values()))
    scores = np.array(scores)  # seeds x tasks: 2 segment rows, 4 oval rows
    assert scores.shape == (4, 6) and first["tasks"][0] == "segments: no-noise track"
    assert first["mean"]["value"] == pytest.approx(scores.mean())
    assert first["iqm"]["value"] == pytest.approx(scipy.stats.trim_mean(scores.ravel(), 0.25))
    for stat in ("mean", "iqm"):
        low, high = first[stat]["ci"]
        assert low <= first[stat]["value"] <= high
    assert first["worst_seed"]["seed"] == 3
    assert first["worst_seed"]["mean_finish_pct"] == pytest.approx(scores[3].mean())
    rows = {t["seed"]: t for t in report["trials"] if t["configuration"] == first["configuration"]}
    assert rows[1]["tasks"]["segments: noise track"] == 100.0
    assert rows[1]["suites"]["segments"] == pytest.approx(98.5)
    assert rows[0]["policy"] == f"trials/{trials[0].trial_id}/policy.onnx"
    assert (out / rows[0]["policy"]).read_bytes() == b"onnx"


def test_goals_are_met_missed_or_not_evaluated_per_seed(study_dir):
    out, _ = study_dir
    report = build_report(out)
    first = report["configurations"][0]
    # seed 0 meets all; seed 1 misses 98 % on the clean segments; seed 2 misses the oval from R
    # (27 / 30 = 90 %); seed 3 misses the segments. The stress rows were not evaluated.
    assert first["meet_goals"] == 1 and first["goals_evaluated"]
    counts = first["goals"]
    assert counts["segments, no-noise track: finish >= 98 %"] == {G.MET: 2, G.MISSED: 2, G.NOT_EVALUATED: 0}
    assert counts["oval, no-noise track: finish >= 95 % both ways from every start"][G.MISSED] == 1
    assert counts["stress, noise track: every row >= the pursuit baseline's"] == {
        G.MET: 0, G.MISSED: 0, G.NOT_EVALUATED: 4}
    seed2 = next(t for t in report["trials"] if t["seed"] == 2 and t["status"] == "done")
    oval = next(g for g in seed2["goals"] if g["goal"].startswith("oval, no-noise"))
    assert oval["detail"] == "worst CW R: 90.00 %"


def test_failed_and_unrun_trials_are_listed_and_left_out_of_the_statistics(study_dir):
    out, _ = study_dir
    report = build_report(out)
    second = report["configurations"][1]
    assert (second["done"], second["failed"], second["not_run"]) == (1, 1, 2)
    assert second["mean"]["ci"] is None  # one seed: no interval
    failed = [t for t in report["trials"] if t["status"] == "failed"]
    assert [t["error"] for t in failed] == ["ConfigError: boom"]
    assert report["other_trial_folders"] == ["an-old-trial"]


def test_the_stress_goal_compares_each_row_with_the_pursuit_baseline():
    stress = copy.deepcopy(BASELINE["suites"]["stress"])
    ev = {"settings": copy.deepcopy(BASELINE["settings"]), "suites": {"stress": stress}}
    goals = {g["goal"]: g for g in G.check_goals("td3", ev, BASELINE)}
    name = "stress, noise track: every row >= the pursuit baseline's"
    assert goals[name]["status"] == G.MET  # equal to the baseline is enough
    stress["groups"]["noise track, segments, width 1.5"]["finish_pct"] = 99.0
    goals = {g["goal"]: g for g in G.check_goals("td3", ev, BASELINE)}
    assert goals[name]["status"] == G.MISSED and "width 1.5: 99.00 against 100.00" in goals[name]["detail"]
    assert goals["stress, no-noise track: every row >= the pursuit baseline's"]["status"] == G.MET
    ev["settings"]["runs"] = 1  # other settings than the baseline's: no comparison
    assert {g["status"] for g in G.check_goals("td3", ev, BASELINE) if g["goal"].startswith("stress")} == {
        G.NOT_EVALUATED}
    assert {g["status"] for g in G.check_goals("td3", ev, None) if g["goal"].startswith("stress")} == {
        G.NOT_EVALUATED}


def _race_group(finish_pct: float, lap_time_s: float | None, speed_m_s: float | None) -> dict:
    return {"finish_pct": finish_pct, "lap_time_s": lap_time_s, "avg_speed_m_s": speed_m_s}


def test_a_racing_trial_is_held_to_the_racing_goals_against_the_racing_baseline(tmp_path, monkeypatch):
    settings = {"noise": "on", "runs": None, "seed": 0, "max_steps": 2000, "conditions": "lab",
                "condition": BASELINE["settings"]["condition"]}
    baseline = {"settings": settings, "suites": {"race": {"groups": {
        "noise track, oval CW": _race_group(100.0, 150.0, 0.69),
        "noise track, hairpins, inner radius 6": _race_group(50.0, 50.0, 0.69),
        "noise track, S-bends, inner radius 4": _race_group(0.0, None, None)}}}}
    (tmp_path / "pursuit_race_lab.json").write_text(json.dumps(baseline))
    monkeypatch.setattr(G, "RACE_BASELINES", tmp_path)
    groups = {"noise track, oval CW": _race_group(100.0, 150.0, 0.69),
              "noise track, hairpins, inner radius 6": _race_group(100.0, 44.0, 0.5),
              "noise track, S-bends, inner radius 4": _race_group(50.0, 60.0, 0.4)}
    ev = {"settings": dict(settings), "suites": {"race": {"groups": groups}}}

    def goal(prefix: str) -> dict:
        (found,) = [g for g in G.check_goals("td3", ev, BASELINE) if g["goal"].startswith(prefix)]
        return found

    # 50 % on the S-bends; the oval at the baseline's time (not longer), the hairpins 12 % faster, the
    # S-bends finished where the baseline finished none
    assert goal("race: finish")["status"] == G.MISSED
    assert "S-bends, inner radius 4: 50.00" in goal("race: finish")["detail"]
    assert goal("race, ovals")["status"] == G.MET
    assert goal("race: lap times")["status"] == G.MET
    groups["noise track, hairpins, inner radius 6"]["lap_time_s"] = 46.0  # only 8 % faster
    assert goal("race: lap times")["status"] == G.MISSED
    assert "hairpins, inner radius 6: 46.0 against 50.0 s" in goal("race: lap times")["detail"]
    groups["noise track, oval CW"]["avg_speed_m_s"] = 0.59
    assert goal("race, ovals")["status"] == G.MISSED
    ev["settings"]["conditions"] = "dim"  # no racing baseline under dim
    assert goal("race: lap times")["status"] == G.NOT_EVALUATED
    for row in groups.values():
        row["finish_pct"] = 98.0
    assert goal("race: finish")["status"] == G.MET


def test_dqn_is_held_to_90_percent_on_the_segments():
    goals = G.check_goals("dqn", evaluation((91.0, 89.0)), BASELINE)
    assert [(g["goal"], g["status"]) for g in goals] == [
        ("segments, no-noise track: finish >= 90 %", G.MET),
        ("segments, noise track: finish >= 90 %", G.MISSED)]
    assert G.meets_goals(goals) is False
    assert G.meets_goals([{"status": G.NOT_EVALUATED}]) is None


def test_the_command_writes_json_markdown_and_the_profile_plot(study_dir, capsys):
    out, _ = study_dir
    args = ["sweep", "report", str(out), "--json", str(out / "r.json"), "--markdown", str(out / "r.md"),
            "--plots", str(out / "plots")]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert (out / "r.md").read_text() in printed
    report = json.loads((out / "r.json").read_text())
    assert report == json.loads(json.dumps(build_report(out)))
    assert "| td3 fast, actor_lr=0.0001 | 4 of 4 |" in printed and "| 1 / 4 |" in printed
    assert "| failed | | | ConfigError: boom | |" in printed
    assert (out / "plots" / "performance_profile.png").read_bytes()[:4] == b"\x89PNG"
