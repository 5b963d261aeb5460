"""`racer report` on field logs the daemon wrote (real parts, see daemon_rig), including a killed run."""

from __future__ import annotations

import json

import pytest
from daemon_rig import Rig

from onboard.cli import main
from onboard.daemon.fieldlog import find_logs


def finish_after_3(k):
    return "ahead" if k < 3 else "finish"


def finish_after_8(k):
    """Long enough for the base's odometry to show motion through its acceleration limiter."""
    return "ahead" if k < 8 else "finish"


def lose_pair_after_3(k):
    return "pair" if k < 3 else "none"


@pytest.fixture
def logs(tmp_path, scenes, detector, emulator, driver):
    """Seven runs of the pursuit policy; the pair in view is pair 3 of 15 (ids 5 and 6), except in the
    finished runs, which see the last pairs before the finish marker. The scripted frames never let a
    pair go behind the robot: no pair is passed (progress 0) unless the run finished."""
    runs = [
        ({"run.track": "straight", "run.start": "C"}, finish_after_8, 30),  # finished: 100 %
        ({"run.track": "straight", "run.start": "C"}, lose_pair_after_3, 30),  # no_pair, pair 3 ahead
        ({"run.track": "straight", "run.start": "L"}, lambda k: "pair", 5),  # max_cycles, pair 3 ahead
        ({"run.track": "left", "run.start": "C", "run.pairs": None}, lose_pair_after_3, 30),  # via label
        ({"run.track": "mystery", "run.start": "C", "run.pairs": None}, finish_after_3, 30),
        ({"run.track": "mystery", "run.start": "C", "run.pairs": None}, lose_pair_after_3, 30),  # no progress
        ({"run.track": "straight", "run.start": "C"}, lose_pair_after_3, 30),  # killed: see below
    ]
    for overrides, script, cycles in runs:
        Rig(tmp_path, scenes, detector, emulator, driver, script, **overrides).run(max_cycles=cycles)
    paths = find_logs([tmp_path / "logs"])
    assert len(paths) == len(runs)
    # the last run as a kill leaves it: no footer, the last line cut short
    lines = paths[-1].read_text().splitlines()
    paths[-1].write_text("\n".join(lines[:-2]) + "\n" + lines[-2][:40])
    return tmp_path / "logs"


def test_the_paper_table_from_the_daemons_logs(logs, tmp_path, capsys):
    out_json, out_md, plots = tmp_path / "table.json", tmp_path / "table.md", tmp_path / "plots"
    outputs = ["--json", str(out_json), "--markdown", str(out_md), "--plots", str(plots)]
    assert main(["report", str(logs), *outputs]) == 0
    groups = {(g["track"], g["start"]): g for g in json.loads(out_json.read_text())}
    assert all(g["policy"] == "pursuit" for g in groups.values())

    def check(key, runs, finish_pct, avg_distance_pct):
        g = groups[key]
        assert (g["runs"], g["finish_pct"], g["avg_distance_pct"]) == (
            runs,
            pytest.approx(finish_pct, abs=0.01),
            pytest.approx(avg_distance_pct, abs=0.01) if avg_distance_pct is not None else None,
        ), g

    check(("straight", "C"), 3, 100 / 3, 100 / 3)
    check(("straight", "L"), 1, 0.0, 0.0)
    check(("straight", "all"), 4, 25.0, 100 / 4)
    check(("left", "C"), 1, 0.0, 0.0)  # 15 pairs from the label read as a track spec
    check(("mystery", "all"), 2, 50.0, 100.0)  # the unfinished run has no known progress
    check(("all", "all"), 7, 200 / 7, 200 / 6)
    # the finished run stopped at the finish marker 2.5 units ahead: the rest of its lap is extrapolated
    finished = groups[("straight", "C")]
    assert finished["lap_time_s"] > 2.5 * 0.85 / 0.425 and 0 < finished["avg_speed_m_s"] <= 0.425 + 1e-3
    assert groups[("straight", "L")]["lap_time_s"] is None and groups[("left", "C")]["avg_speed_m_s"] is None

    err = capsys.readouterr()
    assert "truncated" in err.err and "no footer" in err.err and "'mystery'" in err.err
    assert "straight Finish %" in err.out and "stop reasons, pursuit:" in err.out
    for count in ("no_pair 3", "finish 2", "max_cycles 1", "no footer 1"):
        assert count in err.out
    markdown = out_md.read_text()
    assert "| Model | left Finish % |" in markdown and "## Stop reasons" in markdown
    assert "| Log | Model | Track | Start | Stop | Progress % | Lap time s | Avg speed m/s |" in markdown
    assert len(list(plots.glob("*.png"))) == 7


def test_a_log_of_an_older_daemon_without_odometry_reports_no_lap(logs, tmp_path):
    (path,) = [p for p in find_logs([logs]) if "mystery" in p.name][:1]
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    for line in lines:
        line.pop("odom", None)
        for key in ("lap_time_s", "avg_speed_m_s", "distance_m", "pairs_passed"):
            line.pop(key, None)
    old = tmp_path / "old"
    old.mkdir()
    (old / path.name).write_text("".join(json.dumps(line) + "\n" for line in lines))
    out_json = tmp_path / "old.json"
    assert main(["report", str(old), "--json", str(out_json)]) == 0
    (group, *_) = json.loads(out_json.read_text())
    assert group["finish_pct"] == 100.0 and group["lap_time_s"] is None and group["avg_speed_m_s"] is None


def test_report_without_logs_is_an_error(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["report", str(tmp_path / "empty")]) == 1
    assert "no field logs" in capsys.readouterr().err
