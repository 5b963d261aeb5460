"""`racer sil` end to end, as a user runs it (in-process through the racer CLI)."""

from __future__ import annotations

import json

from onboard.cli import main
from onboard.daemon.fieldlog import find_logs, read_log


def test_racer_sil_runs_every_track_start_and_run_and_prints_the_table(tmp_path, capsys):
    out = tmp_path / "sil"
    code = main(["sil", "pursuit", "--track", "0x8", "--start", "LR", "--runs", "2", "--noise", "--quiet",
                 "--compare-sim", "--out", str(out)])
    assert code == 0
    logs = [read_log(p) for p in find_logs([out])]
    assert sorted((log.track["label"], log.track["start"]) for log in logs) == [("0x8", "L")] * 2 + [
        ("0x8", "R")
    ] * 2
    summary = json.loads((out / "sil-summary.json").read_text())
    assert [(r["start"], r["stop_reason"]) for r in summary] == [("L", "finish")] * 2 + [("R", "finish")] * 2
    # Two noisy runs from the same start race differently drawn tracks.
    first, second = (read_log(r["log"]) for r in summary[:2])
    assert [c.detections for c in first.cycles] != [c.detections for c in second.cycles]
    assert (out / "path-0x8.png").stat().st_size > 10_000
    text = capsys.readouterr().out
    assert "0x8 Finish %" in text and "pursuit" in text and "100.00" in text
    # The same four episodes in the simulator, side by side.
    comparison = json.loads((out / "sim-comparison.json").read_text())
    assert [(r["track"], r["runs"], r["sil_finish_pct"]) for r in comparison] == [("0x8", 4, 100.0),
                                                                                 ("all", 4, 100.0)]
    assert comparison[0]["sim_finish_pct"] == 100.0 and "Sim Finish %" in text


def test_racer_sil_refuses_mistakes_before_anything_runs(tmp_path, capsys):
    out = str(tmp_path / "x")
    assert main(["sil", "pursuit", "--track", "0x8", "--start", "X", "--out", out]) == 2
    assert "racer sil: error: --start 'X'" in capsys.readouterr().err
    bad_track = ["sil", "pursuit", "--track", "0x8", "--track", "sideways", "--start", "C", "--out", out]
    assert main(bad_track) == 2
    assert "racer sil: error: track spec 'sideways'" in capsys.readouterr().err
    assert main(["sil", str(tmp_path / "none.onnx"), "--track", "0x8", "--start", "C", "--out", out]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_racer_sil_laps_a_racing_policy_to_the_line_and_prints_true_and_logged_lap_times(tmp_path, capsys):
    out = tmp_path / "sil"
    assert main(["sil", "pursuit-race", "--track", "0x8", "--start", "C", "--quiet", "--out", str(out)]) == 0
    (run,) = json.loads((out / "sil-summary.json").read_text())
    assert run["finished"] and run["lap_time_s"] > 0 and abs(run["lap_time_error_s"]) <= 0.1
    assert read_log(run["log"]).header["config"]["run"]["finish"] == "line"  # a racing policy's default
    text = capsys.readouterr().out
    assert "Log lap time s" in text and f"{run['lap_time_s']:.2f}" in text and "Avg speed m/s" in text
