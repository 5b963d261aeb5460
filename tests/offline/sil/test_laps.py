"""Lap times in software in the loop: a racing policy's speed reaches the base through the driver's
limiter, the world times the true crossing of the finish line, and the field log's estimate (the
robot's, from the last sight of the finish marker plus odometry) lies within LAP_ESTIMATE_BOUND_S of it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "onboard" / "daemon"))  # for daemon_rig

from daemon_rig import write_racing_policy  # noqa: E402

from offline.sil.laps import LAP_ESTIMATE_BOUND_S, finish_rule_for  # noqa: E402
from offline.sil.session import run_once  # noqa: E402
from onboard import contract as C  # noqa: E402
from onboard.control.policy import load_policy  # noqa: E402
from onboard.daemon.fieldlog import read_log  # noqa: E402

FULL_SPEED_M_S = C.RACE_MAX_SPEED_UNITS_S * C.UNIT_LENGTH_M  # 0.7


def test_a_racing_file_drives_the_base_at_its_speed_through_the_limiter_and_laps_to_the_line(tmp_path):
    policy = write_racing_policy(tmp_path / "race.onnx", (0.0, 1.0))  # straight ahead at 0.7 m/s
    assert finish_rule_for(load_policy(policy)) == "line"
    result = run_once(policy, "0x8", "C", log_dir=tmp_path / "logs", finish="line")
    assert result.finished and result.crash is None
    log = read_log(result.log_path)
    moving = [c for c in log.cycles if c.safety.move]
    assert moving and all(c.v == pytest.approx(FULL_SPEED_M_S) for c in moving)
    # kobuki_core's 0.5 m/s^2 ramp: the wheels are far below the command one cycle in, at it later
    assert log.cycles[1].odom[3] < 0.5 * FULL_SPEED_M_S
    assert max(c.odom[3] for c in moving) == pytest.approx(FULL_SPEED_M_S, abs=0.01)
    # 0x8: pairs 1 to 8 units from the start, the finish line 3 units past the last (9.35 m)
    assert result.lap_distance_m == pytest.approx(11 * C.UNIT_LENGTH_M, abs=0.05)
    assert 0.9 * FULL_SPEED_M_S < result.avg_speed_m_s < FULL_SPEED_M_S
    assert abs(result.lap_time_error_s) <= LAP_ESTIMATE_BOUND_S
    assert log.footer["lap_time_s"] == pytest.approx(result.lap_time_estimate_s, abs=1e-3)


@pytest.mark.parametrize(
    "policy, spec, start, conditions, noise",
    [
        ("pursuit-race", "left", "R", "ideal", False),
        ("pursuit", "right", "L", "ideal", False),
        ("pursuit-race", "0x8", "C", "lab", False),
        ("pursuit-race", "0x8", "C", "ideal", True),
    ],
)
def test_the_field_logs_lap_time_is_within_the_bound_of_the_true_one(
    tmp_path, policy, spec, start, conditions, noise
):
    """On turns, under lab's camera latency (a frame shows the robot 76 ms before its tick), and on a
    noisy track (the finish marker moved and turned)."""
    result = run_once(policy, spec, start, log_dir=tmp_path, finish="line", conditions=conditions,
                      noise=noise, seed=3)
    assert result.finished and result.lap_time_s is not None
    assert abs(result.lap_time_error_s) <= LAP_ESTIMATE_BOUND_S
    assert result.avg_speed_estimate_m_s == pytest.approx(result.avg_speed_m_s, rel=0.01)


def test_under_the_papers_rule_the_run_ends_before_the_line_and_the_log_extrapolates_its_lap(tmp_path):
    result = run_once("pursuit", "0x8", "C", log_dir=tmp_path, finish="seen")
    assert result.finished and result.lap_time_s is None  # the true pose never reached the line
    footer = read_log(result.log_path).footer
    assert footer["lap_extrapolated_m"] > 5 * C.UNIT_LENGTH_M  # the finish marker counts from afar
    assert footer["lap_time_s"] > result.virtual_s
