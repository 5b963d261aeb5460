"""offline/sil/session.py: a run's configuration, its result and the shipped policy (the drills and
tests/offline/cli run whole sessions)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from offline.sil.session import SHIPPED_POLICY, SilResult, SilSession, describe, shipped_policy
from offline.sil.world import Crash
from onboard.errors import ConfigError

REPO = Path(__file__).resolve().parents[3]


def test_the_shipped_policy_is_the_checkouts_td3(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    expected = REPO / SHIPPED_POLICY if (REPO / SHIPPED_POLICY).is_file() else None
    assert shipped_policy() == expected


def test_a_session_is_the_daemon_configured_for_one_run(tmp_path):
    session = SilSession("pursuit", "0x8", "l", log_dir=tmp_path, label="short", camera="paper",
                         speed_scale=0.5)
    run = session.config.run
    assert (run.track, run.start, run.track_spec, run.pairs) == ("short", "L", "0x8", 8)
    assert run.autostart and run.once and session.config.camera.uri == "sim"
    assert session.config.drive.speed_scale == 0.5 and session.intrinsics.width == 640
    with pytest.raises(ConfigError, match="unknown sim camera 'webcam'"):
        SilSession("pursuit", "0x8", log_dir=tmp_path, camera="webcam")


def test_a_result_in_one_line_and_as_json():
    crash = Crash(t=3.0, marker_id=9, distance_units=0.48)
    result = SilResult(label="left", spec="-90", start="R", log_path=None, stop_reason="bumper", crash=crash,
                       progress=0.4, cycles=50, virtual_s=10.0, wall_s=0.5, path=np.zeros((50, 4)))
    assert describe(result) == ("left from R: stopped: bumper (crashed into marker 9), 40 % of the pairs, "
                                "50 cycles, 10.0 s in 0.5 s wall (20x)")
    summary = result.summary()
    assert summary["crashed"] and summary["crash"]["marker_id"] == 9 and not summary["finished"]
    assert summary["speedup"] == 20.0 and summary["log"] is None
