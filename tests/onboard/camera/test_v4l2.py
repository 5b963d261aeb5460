"""V4L2 nodes: a missing device or one that is not a camera is a clear error; finding the D435's
colour node by name and YUYV support."""

from __future__ import annotations

import pytest

from onboard.camera.uri import open_camera
from onboard.camera.v4l2 import find_realsense_colour_node, v4l2_pixel_formats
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
