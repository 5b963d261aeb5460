"""V4L2 nodes: a missing device or one that is not a camera is a clear error; finding the D435's
colour node by name and YUYV support."""

from __future__ import annotations

import cv2
import pytest

from onboard.camera.uri import open_camera
from onboard.camera.v4l2 import _check_mode, _set_v4l2_control, find_realsense_colour_node, v4l2_pixel_formats
from onboard.errors import RacerError


def test_missing_v4l2_device_is_a_clear_error():
    with pytest.raises(RacerError, match="no camera device /dev/video97"):
        open_camera("v4l2:/dev/video97")


def test_a_device_that_is_not_a_camera():
    assert v4l2_pixel_formats("/dev/null") == []
    with pytest.raises(RacerError, match="/dev/null"):
        open_camera("v4l2:/dev/null")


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


class FakeCapture:
    """What _check_mode reads of a cv2.VideoCapture: the mode the driver settled on."""

    def __init__(self, width, height, fourcc, fps):
        self.values = {
            cv2.CAP_PROP_FRAME_WIDTH: width,
            cv2.CAP_PROP_FRAME_HEIGHT: height,
            cv2.CAP_PROP_FOURCC: float(int.from_bytes(fourcc.encode(), "little")),
            cv2.CAP_PROP_FPS: fps,
        }
        self.released = False

    def get(self, prop):
        return self.values[prop]

    def release(self):
        self.released = True


def test_a_refused_mode_is_one_line_naming_what_the_driver_gives():
    cap = FakeCapture(1280, 720, "MJPG", 30.0)
    with pytest.raises(RacerError, match=r"/dev/video4 refused YUYV 640x480: the driver gives MJPG 1280x720"):
        _check_mode(cap, "/dev/video4", 640, 480, 30.0, "YUYV")
    assert cap.released


def test_another_rate_is_a_warning_only(caplog):
    cap = FakeCapture(640, 480, "YUYV", 15.0)
    _check_mode(cap, "/dev/video4", 640, 480, 30.0, "YUYV")
    assert not cap.released and "gives 15.0" in caplog.text


def test_controls_on_a_node_that_is_not_v4l2_fail_softly():
    assert _set_v4l2_control("/dev/null", 0x009A0903, 0) is False
