"""`racer demo` end to end, as a user runs it (in-process through the racer CLI)."""

from __future__ import annotations

import json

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
