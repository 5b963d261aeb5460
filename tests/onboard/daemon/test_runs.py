"""A run (onboard/daemon/runs.py): the marker-pair rules, the counts its footer reports, its log header."""

from __future__ import annotations

import pytest
from daemon_rig import cycle_record

from onboard import contract as C
from onboard.config import load_config
from onboard.control.policy import load_policy
from onboard.daemon.fieldlog import SafetyStatus, read_log
from onboard.daemon.runs import Run, finish_rule_warnings, highest_pair_in_view, pair_index, run_header
from onboard.daemon.speeds import DeploymentSpeeds
from onboard.perception.detect import Detection


@pytest.mark.parametrize(
    ("left", "right", "pair"),
    [(1, 2, 1), (5, 6, 3), (179, 180, 90), (5, 8, 3), (7, 6, 3)],  # a mismatched pair: the lower one
)
def test_a_left_and_a_right_id_make_the_pair_they_belong_to(left, right, pair):
    assert pair_index(left, right) == pair


def test_the_pairs_in_view_need_both_markers_and_a_pair_of_the_track(scenes, detector):
    at_lap_end = detector.detect(scenes["oval_lap_end"])  # ids 0, 1, 2 and 173 to 180
    assert highest_pair_in_view(at_lap_end, 90) == 90
    # misreads as ArUco makes them: one id alone, or beyond the track
    misread = [Detection(id=i, x=1.0, z=7.0, x_m=0.85, z_m=5.95, reproj_px=0.9) for i in (761, 762)]
    assert highest_pair_in_view(detector.detect(scenes["oval_start"]) + misread[1:], None) == 5
    assert highest_pair_in_view(detector.detect(scenes["oval_start"]) + misread, 90) == 5
    assert highest_pair_in_view(at_lap_end + misread, 90) == 90
    assert highest_pair_in_view([d for d in at_lap_end if d.id != 180], 90) == 89


def test_a_track_spec_without_a_pair_count_is_warned_of():
    (warning,) = finish_rule_warnings(load_config(None, {"run.track_spec": "oval-acw"}).run)
    assert "run.track_spec without run.pairs" in warning
    assert finish_rule_warnings(load_config(None, {"run.track_spec": "oval-acw", "run.pairs": 90}).run) == []
    assert finish_rule_warnings(load_config(None).run) == []


def test_a_run_counts_its_cycles_and_closes_with_its_progress(tmp_path):
    config = load_config(None, {"run.track": "straight", "run.start": "L", "run.pairs": 15})
    run = Run.start(tmp_path, {"track": {"label": "straight"}}, config, t=2.0)
    assert run.writer.path.name.endswith("-straight-L.jsonl")
    stopped = SafetyStatus("stopped", move=False, no_pair=1, highest_seen=9, stop="no_pair", pressed=0)
    # pair 3 seen 1.5 units (1.275 m) ahead; 1.3 m of odometry later it is behind the robot
    lost = cycle_record(2, pair=None, detections=[], safety=stopped, odom=[1.4, 0.0, 0.0, 0.425, 0.0])
    for cycle in (cycle_record(1), lost):
        run.record(cycle)
    run.close("no_pair", "1 cycle without a marker pair", pairs=15, now_s=2.5)
    log = read_log(run.writer.path)
    assert log.cycles == [cycle_record(1), lost]
    counts = {key: log.footer[key] for key in ("cycles", "moving_cycles", "no_pair_cycles", "detections")}
    assert counts == {"cycles": 2, "moving_cycles": 1, "no_pair_cycles": 1, "detections": 2}
    assert log.footer["highest_pair"] == 3 and log.footer["pairs_passed"] == 1
    assert log.footer["progress"] == pytest.approx(1 / 15, abs=1e-6)
    assert log.footer["distance_m"] == pytest.approx(1.3)
    assert log.footer["lap_time_s"] is None  # not finished
    assert not log.footer["finished"] and log.footer["stop_detail"] == "1 cycle without a marker pair"
    assert log.footer["duration_s"] == pytest.approx(0.5)
    assert log.footer["max_latency_ms"] == pytest.approx(4.61)


def test_the_header_names_the_software_the_policy_and_the_speeds():
    config = load_config(None, {"run.track": "oval-acw", "run.pairs": 90})
    policy = load_policy("pursuit")
    speeds = DeploymentSpeeds.from_contract(policy.contract, config.drive)
    header = run_header(config, policy, speeds, period_s=0.2, run_index=2, warnings=["w"])
    assert header["software"] == {"name": "aruco-racer", "version": C.software_version()}
    assert header["track"] == {"label": "oval-acw", "start": None, "pairs": 90, "spec": None}
    assert header["policy"]["source"] == "pursuit" and "sha256" not in header["policy"]
    assert header["deployment"]["linear_speed_m_s"] == pytest.approx(speeds.linear_speed_m_s)
    assert (header["run_index"], header["period_s"], header["warnings"]) == (2, 0.2, ["w"])
