"""`racer demo` end to end, as a user runs it (in-process through the racer CLI)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from offline.sil.session import shipped_policy
from onboard.cli import main
from onboard.daemon.fieldlog import find_logs, read_log


def test_racer_demo_writes_the_log_the_plot_and_the_table(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--policy", "pursuit", "--track", "0x8", "--out", str(out)]) == 0
    (log_path,) = find_logs([out])
    log = read_log(log_path)
    assert log.footer["stop_reason"] == "finish" and not log.warnings
    summary = json.loads((out / "summary.json").read_text())
    assert summary["run"]["finished"] and summary["report"][0]["finish_pct"] == 100.0
    assert (out / "path.png").stat().st_size > 10_000
    text = capsys.readouterr().out
    assert "Finish %" in text and str(log_path) in text


def test_the_demo_drives_the_shipped_td3_policy(tmp_path):
    policy = shipped_policy()
    if policy is None:
        pytest.skip("models/td3.onnx is not in this checkout yet")
    out = tmp_path / "demo"
    assert main(["demo", "--track", "0x8", "--out", str(out)]) == 0
    (log_path,) = find_logs([out])
    header = read_log(log_path).header
    assert header["policy"]["source"] == str(policy) and header["policy"]["contract"]["algorithm"] == "td3"


def test_racer_demo_race_laps_a_racing_file_to_the_line_and_reports_its_lap(tmp_path, capsys):
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "onboard" / "daemon"))
    from daemon_rig import write_racing_policy

    policy = write_racing_policy(tmp_path / "race.onnx", (0.0, 0.6))  # straight ahead at 0.56 m/s
    out = tmp_path / "demo"
    assert main(["demo", "--race", "--policy", policy, "--track", "0x8", "--out", str(out)]) == 0
    run = json.loads((out / "summary.json").read_text())["run"]
    assert run["finished"] and run["lap_time_s"] > 0 and abs(run["lap_time_error_s"]) <= 0.1
    assert 0.5 < run["avg_speed_m_s"] < 0.56
    (log_path,) = find_logs([out])
    assert read_log(log_path).header["config"]["run"]["finish"] == "line"
    text = capsys.readouterr().out
    assert "Lap time s" in text and f"{run['lap_time_s']:.2f}" in text


def test_racer_demo_race_without_the_shipped_racing_policy_is_one_error_line(tmp_path, capsys, monkeypatch):
    from offline.sil import session

    monkeypatch.setattr(session, "SHIPPED_RACE_POLICY", Path("models") / "absent_race.onnx")
    assert main(["demo", "--race", "--out", str(tmp_path / "demo")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["racer demo: error: no shipped policy models/absent_race.onnx found: give one with "
                   "--policy (or 'pursuit-race')"]
    assert not (tmp_path / "demo").exists()
