"""The rules that depend on the track and the camera, against real parts (see daemon_rig): the finish
rule on the oval, frames of the wrong size, and the detector's id limit from the track's pair count."""

from __future__ import annotations

import pytest
from daemon_rig import Rig

from onboard.camera.intrinsics import D435_640X480
from onboard.config import load_config
from onboard.perception.detect import FrameSizeError, build_detector

OVAL = {"run.track": "oval-acw", "run.pairs": 90, "run.track_spec": "oval-acw"}


def lap_script(k):
    """Five cycles at the oval's start (the finish marker 3 units ahead), then the end of the lap."""
    return "oval_start" if k < 5 else "oval_lap_end"


def test_on_the_oval_the_finish_in_view_from_the_start_counts_only_at_the_end_of_the_lap(
    tmp_path, scenes, detector, emulator, driver
):
    rig = Rig(tmp_path, scenes, detector, emulator, driver, lap_script, **OVAL)
    result = rig.run(max_cycles=12)
    assert result.stop_reasons == ["finish"]
    (log,) = rig.logs()
    start, end = log.cycles[:5], log.cycles[5]
    for cycle in start:  # id 0 detected, ignored: neither a stop nor in the state
        finish = [d for d in cycle.detections if d[0] == 0]
        assert finish and cycle.safety.move and cycle.safety.stop is None
        assert not any(abs(z - finish[0][2]) < 1e-6 for z in cycle.state[1::2])
        assert cycle.safety.highest_seen < 87
    assert all(moving[0] != 0 for moving in (rig.base[k] for k in range(1, 6)))
    # the next lap's pair 1 is the current pair by now: the pairs in view decide, not the current pair
    assert end.pair.index == 1 and end.safety.highest_seen == 90
    assert end.safety.stop == "finish" and not end.safety.move
    assert log.footer["finished"] and log.footer["stop_detail"] == "finish marker seen after pair 90 of 90"
    assert all(rig.base[k] == (0, 0) for k in range(6, 12))


def test_without_a_pair_count_the_finish_in_view_stops_at_once(tmp_path, scenes, detector, emulator, driver):
    rig = Rig(tmp_path, scenes, detector, emulator, driver, lap_script, **{**OVAL, "run.pairs": None})
    result = rig.run(max_cycles=5)
    assert result.stop_reasons == ["finish"]
    (log,) = rig.logs()
    assert len(log.cycles) == 1 and rig.base[1] == (0, 0)
    assert any("run.track_spec without run.pairs" in w for w in log.header["warnings"])


def test_a_first_frame_of_another_size_is_refused_before_anything_moves(
    tmp_path, scenes, detector, emulator, driver
):
    rig = Rig(tmp_path, scenes, detector, emulator, driver, lambda k: "resized")
    with pytest.raises(FrameSizeError, match="848x480 but the calibration is for 640x480"):
        rig.run()
    assert rig.daemon.result.cycles == 0 and rig.daemon.result.runs == 0
    assert emulator.commanded == (0, 0) and not rig.log_dir.exists()


@pytest.mark.parametrize("pairs", [None, 6])
def test_the_detector_drops_ids_beyond_the_tracks_last(scenes, pairs):
    config = load_config(None, {"run.pairs": pairs})
    built = build_detector(config, D435_640X480, unit_length_m=0.85)
    everything = {d.id for d in build_detector(load_config(None), D435_640X480, 0.85).detect(scenes["pair"])}
    assert everything == set(range(5, 19))  # pairs 3 to 9
    kept = {d.id for d in built.detect(scenes["pair"])}
    assert built.max_id == (None if pairs is None else 12)
    assert kept == (everything if pairs is None else set(range(5, 13)))
