"""The race suite: lap times from the simulator's finish line at the policy's own speed, its JSON and
markdown, and the racing baseline's speed in a real simulated run."""

from __future__ import annotations

import json

import numpy as np
import pytest

from offline.learning import race_suite
from offline.learning.evaluate import Batches, EvaluationSetting, markdown, run_batch
from offline.learning.race_suite import race_groups
from offline.world.sim import BatchSim
from offline.world.track import build_track
from onboard import contract as C
from onboard.cli import main as racer
from onboard.control.policy import PursuitPolicy, load_policy
from onboard.control.pursuit import RaceProfile

STRAIGHT = "0x6"


def _straight_groups(policy_name: str) -> dict:
    batches = Batches(load_policy(policy_name), max_steps=400, seed=0)
    return race_groups(batches, "no-noise track", False, EvaluationSetting(), runs=1)


def test_a_constant_speed_lap_of_a_straight_takes_its_length_over_the_speed(monkeypatch):
    monkeypatch.setattr(race_suite, "RACE_GROUPS", (("straight", (STRAIGHT,), 1),))
    (group,) = _straight_groups("pursuit").values()
    track = build_track(STRAIGHT)
    x0, y0, yaw = track.start_pose("C")
    to_line = float(np.dot(np.asarray(track.finish_xy) - (x0, y0), (np.cos(yaw), np.sin(yaw))))
    assert group["finish_pct"] == 100.0 and group["episodes"] == 3
    # L and R start off the centre line and steer in, so their path is longer: C's is the straight's.
    centre_lap = to_line / C.LINEAR_SPEED_UNITS_S
    assert group["lap_time_s"] >= centre_lap - 1e-9
    assert group["avg_speed_m_s"] == pytest.approx(C.LINEAR_SPEED_UNITS_S * C.UNIT_LENGTH_M)
    assert group["finishes_per_start"] == {"L": 1, "C": 1, "R": 1}


def test_the_centre_start_laps_the_straight_in_exactly_length_over_speed():
    track = build_track(STRAIGHT)
    x0, y0, yaw = track.start_pose("C")
    to_line = float(np.dot(np.asarray(track.finish_xy) - (x0, y0), (np.cos(yaw), np.sin(yaw))))
    (centre,) = [e for e in race_suite.race_episodes((("straight", (STRAIGHT,), 1),), 1) if e.start == "C"]
    (row,) = run_batch(load_policy("pursuit"), [centre], noise=False, condition=EvaluationSetting(), seed=0,
                       max_steps=400, finish=race_suite.RACE_FINISH)
    assert row["start"] == "C" and row["finished"]
    assert row["lap_time_s"] == pytest.approx(to_line / C.LINEAR_SPEED_UNITS_S)
    assert row["distance_units"] == pytest.approx(to_line)


def test_the_racing_baseline_laps_the_straight_faster_than_the_constant_speed_one(monkeypatch):
    monkeypatch.setattr(race_suite, "RACE_GROUPS", (("straight", (STRAIGHT,), 1),))
    (constant,) = _straight_groups("pursuit").values()
    (racing,) = _straight_groups("pursuit-race").values()
    assert racing["finish_pct"] == 100.0
    assert racing["lap_time_s"] < constant["lap_time_s"]
    assert racing["avg_speed_m_s"] > constant["avg_speed_m_s"]


def test_a_slowing_profile_drives_at_the_cap_on_a_straight_slows_in_a_tight_bend_and_speeds_up_after():
    sim = BatchSim(1, tracks=["0x8,150@6x10,0x10"], starts="C", autoreset=False, finish="line", seed=0)
    obs = sim.reset(seed=0)
    has_pair, theta = sim.observed_pair()
    policy = PursuitPolicy(race=True, profile=RaceProfile(min_speed_units_s=0.4, slow_bearing_rad=0.3))
    speeds, arc = [], []
    for _ in range(600):
        w, v = policy.command(obs, theta, has_pair)
        obs, _, terminated, truncated, info = sim.step(w, v)
        theta, has_pair = info["theta"], info["has_pair"]
        speeds.append(float(v[0]))
        arc.append(float(info["distance_units"][0]))
        if terminated[0] or truncated[0]:
            break
    speeds, arc = np.array(speeds), np.array(arc)
    assert info["finished"][0]
    cap = policy.contract.linear_speed_units_s
    bend = (arc > 9.0) & (arc < 24.0)  # the 150-degree bend: about 18 units of arc from 8 units on
    assert speeds[arc < 3.0].max() == pytest.approx(cap)
    assert speeds[bend].min() < 0.9 * cap
    assert speeds[arc > 30.0].max() > 0.99 * cap  # back up on the straight after it


def test_racer_evaluate_suite_race_writes_the_racing_fields(monkeypatch, tmp_path, capsys):
    groups = (("straight", (STRAIGHT,), 1), ("bend", ("0x4,90@10x6",), 1))
    monkeypatch.setattr(race_suite, "RACE_GROUPS", groups)
    out_json, out_md = tmp_path / "race.json", tmp_path / "race.md"
    assert racer(["evaluate", "pursuit-race", "--suite", "race", "--noise", "off", "--runs", "1",
                  "--json", str(out_json), "--markdown", str(out_md)]) == 0
    data = json.loads(out_json.read_text())
    groups = data["suites"]["race"]["groups"]
    assert list(groups) == ["no-noise track, straight", "no-noise track, bend"]
    for g in groups.values():
        assert {"finish_pct", "lap_time_s", "avg_speed_m_s", "jitter", "speed_jitter_m_s",
                "finishes_per_start", "episodes"} <= set(g)
    assert data["algorithm"] == "pursuit-race"
    assert out_md.read_text().strip() == markdown(data).strip()
    assert "| no-noise track, straight | 3 | 1 | 1 | 1 | 100.00 |" in capsys.readouterr().out


def test_a_bad_suite_name_is_one_error_line(capsys):
    assert racer(["evaluate", "pursuit-race", "--suite", "race,racing"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith("racer evaluate: error:") and "unknown suite 'racing'" in err and "race" in err
