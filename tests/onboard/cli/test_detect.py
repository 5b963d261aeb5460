"""`racer detect`: the JSON schema on a replay, one-line errors with non-zero exits."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from offline.world.render import TrackRenderer
from offline.world.track import build_track
from onboard import contract as C
from onboard.camera.intrinsics import D435_640X480, save_calibration
from onboard.perception.state import build_state, detections_to_arrays


def racer(*args, timeout=120):
    return subprocess.run(
        [sys.executable, "-m", "onboard.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.fixture
def calibration(tmp_path):
    path = tmp_path / "calibration.json"
    save_calibration(D435_640X480, path)
    return path


def test_detect_json_on_a_replay_prints_one_object_per_frame_in_name_order(tmp_path, calibration):
    renderer = TrackRenderer(build_track("0"))
    frames = tmp_path / "frames"
    frames.mkdir()
    # Written out of order; the robot advances one pair per frame, so frame k sees pair k+3 nearest.
    for k, name in [(2, "c.png"), (0, "a.png"), (1, "b.png")]:
        cv2.imwrite(str(frames / name), renderer.render((float(k), 0.0, 0.0)))
    result = racer("detect", "--camera", f"replay:{frames}", "--calibration", calibration, "--json")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert len(lines) == 3
    records = [json.loads(line) for line in lines]
    assert [r["seq"] for r in records] == [0, 1, 2]
    assert all(b["t"] > a["t"] for a, b in zip(records, records[1:], strict=False))
    for k, record in enumerate(records):
        assert set(record) == {"seq", "t", "detections", "state"}
        assert len(record["state"]) == C.OBS_SIZE
        detections = record["detections"]
        for d in detections:
            assert set(d) == {"id", "x", "z", "x_m", "z_m", "reproj_px"}
            assert d["x_m"] == pytest.approx(d["x"] * C.UNIT_LENGTH_M)
        nearest = sorted(detections, key=lambda d: d["z"])[:2]
        # Pair k+3 (ids 2k+5 left, 2k+6 right) stands 3 units ahead.
        assert {d["id"] for d in nearest} == {2 * k + 5, 2 * k + 6}
        by_id = {d["id"]: d for d in nearest}
        assert by_id[2 * k + 5]["x"] < 0 < by_id[2 * k + 6]["x"]
        objects = [type("D", (), d) for d in detections]
        expected = build_state(*detections_to_arrays(objects))[0]
        assert record["state"] == pytest.approx(expected.tolist(), abs=1e-6)


def test_detect_text_output_and_frame_limit(tmp_path, calibration):
    frames = tmp_path / "frames"
    frames.mkdir()
    image = TrackRenderer(build_track("0")).render((0.0, 0.0, 0.0))
    for name in ("0.png", "1.png"):
        cv2.imwrite(str(frames / name), image)
    result = racer("detect", "--camera", f"replay:{frames}", "--calibration", calibration, "--frames", "1")
    assert result.returncode == 0, result.stderr
    assert result.stdout.count("frame ") == 1 and "state" in result.stdout and "id    5" in result.stdout


def one_line_error(result, command):
    assert result.returncode != 0
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"racer {command}: error: "), result.stderr
    return lines[0]


@pytest.mark.parametrize("device", ["/dev/video93", "/dev/null"])
def test_detect_missing_or_wrong_device_is_one_line(calibration, device):
    line = one_line_error(
        racer("detect", "--camera", f"v4l2:{device}", "--calibration", calibration), "detect"
    )
    assert device in line


def test_detect_bad_calibration_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "calibration.json"
    bad.write_text('{"width": 640}')
    frames = tmp_path / "frames"
    frames.mkdir()
    cv2.imwrite(str(frames / "0.png"), np.zeros((480, 640, 3), np.uint8))
    result = racer("detect", "--camera", f"replay:{frames}", "--calibration", bad)
    assert "camera_matrix" in one_line_error(result, "detect") and result.returncode == 2


def test_detect_frame_size_mismatch_is_one_line(tmp_path, calibration):
    frames = tmp_path / "frames"
    frames.mkdir()
    cv2.imwrite(str(frames / "0.png"), np.zeros((720, 1280, 3), np.uint8))
    result = racer("detect", "--camera", f"replay:{frames}", "--calibration", calibration)
    assert "1280x720" in one_line_error(result, "detect")
