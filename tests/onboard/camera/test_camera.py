"""Frame sources and calibration files: replay order and end, the capture thread, clear errors."""

from __future__ import annotations

import json
import time

import cv2
import numpy as np
import pytest

from onboard.camera import (
    D435_640X480,
    CaptureThread,
    Intrinsics,
    ReplaySource,
    find_realsense_colour_node,
    load_calibration,
    open_camera,
    save_calibration,
    v4l2_pixel_formats,
)
from onboard.errors import ConfigError, RacerError


def write_images(folder, names):
    folder.mkdir(exist_ok=True)
    for value, name in enumerate(names):
        cv2.imwrite(str(folder / name), np.full((8, 8, 3), 10 * value, np.uint8))


def write_video(path, frames: int):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"MJPG"), 10.0, (32, 24))
    for value in range(frames):
        writer.write(np.full((24, 32, 3), (20 * value) % 250, np.uint8))
    writer.release()


# --- calibration files ------------------------------------------------------------------------------
def test_calibration_round_trip(tmp_path):
    path = tmp_path / "calibration.json"
    save_calibration(D435_640X480, path)
    loaded = load_calibration(path)
    assert (loaded.width, loaded.height) == (640, 480)
    assert np.array_equal(loaded.camera_matrix, D435_640X480.camera_matrix)
    assert json.loads(path.read_text())["camera_matrix"][0] == [612.4, 0.0, 314.3]


@pytest.mark.parametrize(
    "content,message",
    [
        ("{not json", "not valid JSON"),
        ("[1, 2]", "JSON object"),
        ('{"width": 640, "height": 480, "camera_matrix": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}', "dist_coeffs"),
        (
            '{"width": 640, "height": 480, "camera_matrix": [[1, 0], [0, 1]], '
            '"dist_coeffs": [0, 0, 0, 0, 0]}',
            "3x3",
        ),
        ('{"width": 640, "height": 480, "camera_matrix": "x", "dist_coeffs": [0, 0, 0, 0, 0]}', "numbers"),
        (
            '{"width": 640, "height": 480, "camera_matrix": [[-5, 0, 1], [0, 5, 1], [0, 0, 1]], '
            '"dist_coeffs": [0, 0, 0, 0, 0]}',
            "fx, fy > 0",
        ),
        (
            '{"width": 640.5, "height": 480, "camera_matrix": [[5, 0, 1], [0, 5, 1], [0, 0, 1]], '
            '"dist_coeffs": [0, 0, 0, 0, 0]}',
            "integers",
        ),
        (
            '{"width": 640, "height": 480, "camera_matrix": [[5, 0, 1], [0, 5, 1], [0, 0, 1]], '
            '"dist_coeffs": [0, 0, 0]}',
            "5 numbers",
        ),
    ],
)
def test_bad_calibration_file_is_a_config_error_naming_the_file(tmp_path, content, message):
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.raises(ConfigError, match=message) as caught:
        load_calibration(path)
    assert str(path) in str(caught.value)


def test_missing_calibration_file(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_calibration(tmp_path / "nope.json")


def test_intrinsics_field_of_view():
    assert np.degrees(D435_640X480.hfov_rad) == pytest.approx(55.2, abs=0.3)
    assert Intrinsics.pinhole(640, 480, 320.0, 320.0, 320.0, 240.0).hfov_rad == pytest.approx(np.pi / 2)


# --- replay -----------------------------------------------------------------------------------------
def test_replay_directory_in_name_order_then_end_of_stream(tmp_path):
    write_images(tmp_path / "run", ["frame_002.png", "frame_000.png", "frame_001.bmp"])
    (tmp_path / "run" / "notes.txt").write_text("not an image")
    source = open_camera(f"replay:{tmp_path / 'run'}")
    frames = []
    while (frame := source.latest()) is not None:
        frames.append(frame)
    # written values 0, 10, 20 in the order above; name order is 000, 001, 002
    assert [int(f.image[0, 0, 0]) for f in frames] == [10, 20, 0]
    assert [f.seq for f in frames] == [0, 1, 2]
    assert all(b.t > a.t for a, b in zip(frames, frames[1:], strict=False))
    assert source.ended and source.lost and source.latest() is None


def test_replay_video_file(tmp_path):
    write_video(tmp_path / "run.avi", 5)
    source = ReplaySource(tmp_path / "run.avi")
    values = []
    while (frame := source.latest()) is not None:
        values.append(int(frame.image[12, 16, 0]))
    assert len(values) == 5 and values == sorted(values)  # MJPG is lossy: order, not exact values
    assert source.ended


def test_replay_in_real_time_gives_the_newest_due_frame(tmp_path):
    write_images(tmp_path / "run", [f"{i:02d}.png" for i in range(6)])
    now = [100.0]
    source = ReplaySource(tmp_path / "run", fps=10.0, clock=lambda: now[0])
    assert source.latest().seq == 0
    now[0] += 0.25  # frames 1 and 2 came and went: a slow reader skips to the newest
    frame = source.latest()
    assert frame.seq == 2 and int(frame.image[0, 0, 0]) == 20 and frame.t == pytest.approx(100.2)
    assert source.latest() is frame  # nothing new yet: the same frame again
    now[0] += 1.0
    assert source.latest() is None and source.ended


@pytest.mark.parametrize(
    "uri,message", [("replay:/no/such/dir", "does not exist"), ("replay:", "needs a path")]
)
def test_replay_errors(uri, message):
    with pytest.raises(RacerError, match=message):
        open_camera(uri)


def test_empty_replay_directory(tmp_path):
    with pytest.raises(RacerError, match="no .* images"):
        open_camera(f"replay:{tmp_path}")


# --- devices ----------------------------------------------------------------------------------------
def test_missing_v4l2_device_is_a_clear_error():
    with pytest.raises(RacerError, match="no camera device /dev/video97"):
        open_camera("v4l2:/dev/video97")


def test_unknown_camera_uri():
    with pytest.raises(ConfigError, match="v4l2:auto"):
        open_camera("usb:0")


def test_realsense_without_the_sdk_names_the_alternative():
    try:
        import pyrealsense2  # noqa: F401
    except ImportError:
        with pytest.raises(RacerError, match="pyrealsense2.*v4l2:auto"):
            open_camera("realsense")
    else:
        pytest.skip("pyrealsense2 is installed here")


def fake_sysfs(root, nodes):
    for name, device_name in nodes.items():
        (root / name).mkdir(parents=True)
        (root / name / "name").write_text(device_name + "\n")
    return root


def test_auto_finds_the_realsense_node_that_offers_yuyv(tmp_path):
    sysfs = fake_sysfs(
        tmp_path / "sys",
        {
            "video0": "Integrated Webcam",
            "video2": "Intel(R) RealSense(TM) Depth Camera 435 : Depth",
            "video4": "Intel(R) RealSense(TM) Depth Camera 435 : RGB",
            "video10": "Intel(R) RealSense(TM) Depth Camera 435 : RGB",
        },
    )
    formats = {"/dev/video2": ["Z16 ", "GREY"], "/dev/video4": ["YUYV"], "/dev/video10": ["YUYV"]}
    assert find_realsense_colour_node(sysfs, formats.__getitem__) == "/dev/video4"


def test_auto_without_a_colour_node_says_what_it_found(tmp_path):
    sysfs = fake_sysfs(tmp_path / "sys", {"video2": "Intel(R) RealSense(TM) Depth Camera 435 : Depth"})
    with pytest.raises(RacerError, match="/dev/video2.*Z16"):
        find_realsense_colour_node(sysfs, lambda device: ["Z16 "])
    with pytest.raises(RacerError, match="no RealSense camera"):
        find_realsense_colour_node(fake_sysfs(tmp_path / "empty", {"video0": "Webcam"}), lambda d: ["YUYV"])


# --- the capture thread -----------------------------------------------------------------------------
def wait_for(condition, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "condition not reached"
        time.sleep(0.01)


def test_capture_thread_keeps_the_newest_frame_and_reopens_a_lost_device(tmp_path):
    # A real cv2.VideoCapture on a video file stands in for the camera: when the file ends, reads fail
    # like an unplugged camera; while the file is gone, opening fails like an absent device.
    video = tmp_path / "camera.avi"
    write_video(video, 30)
    opens = []

    def open_device():
        if not video.exists():
            raise RacerError("device absent")
        capture = cv2.VideoCapture(str(video))
        opens.append(capture)
        return capture

    source = CaptureThread(open_device, stale_after_s=0.3, reopen_interval_s=0.05, max_failed_reads=2)
    try:
        # Played to the end (frames 0..29), released, opened again, and frames kept counting.
        wait_for(lambda: source.reopen_count >= 1 and source.latest().seq >= 30)
        video.rename(tmp_path / "unplugged.avi")
        wait_for(lambda: source.lost)
        assert "absent" in (source.last_error or "") or "failed reads" in (source.last_error or "")
        seq_while_lost = source.latest().seq
        (tmp_path / "unplugged.avi").rename(video)
        wait_for(lambda: not source.lost and source.latest().seq > seq_while_lost)
        assert len(opens) >= 3
    finally:
        source.close()
    assert not source._thread.is_alive()


def test_capture_thread_start_up_failure_raises():
    def absent():
        raise RacerError("no camera device /dev/video9")

    with pytest.raises(RacerError, match="video9"):
        CaptureThread(absent)


def test_a_device_that_is_not_a_camera():
    assert v4l2_pixel_formats("/dev/null") == []
    with pytest.raises(RacerError, match="/dev/null"):
        open_camera("v4l2:/dev/null")
