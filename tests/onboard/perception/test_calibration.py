"""ChArUco calibration: rendered views recover the intrinsics they were seen through; too few views
or views of different sizes are clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from onboard.camera.frames import Frame, FrameSource
from onboard.camera.intrinsics import D435_640X480
from onboard.camera.replay import ReplaySource
from onboard.errors import ConfigError, RacerError
from onboard.perception.calibration import MIN_VIEWS, calibrate, charuco_board, collect_views


def default_board():
    return charuco_board((7, 5), 30.0, 22.0, "DICT_5X5_100")


def test_views_of_the_board_recover_the_intrinsics(tmp_path, charuco_views):
    seen = []
    source = ReplaySource(charuco_views(tmp_path / "views"))
    views, size = collect_views(
        source, default_board(), views=20, interval_s=1.0, timeout_s=10.0, on_view=lambda *a: seen.append(a)
    )
    assert size == (640, 480) and len(views) == 12 == len(seen)
    assert [count for count, _, _ in seen] == list(range(1, 13))
    intrinsics, rms = calibrate(views, size)
    assert rms < 1.0
    truth = D435_640X480
    assert intrinsics.fx == pytest.approx(truth.fx, rel=0.01)
    assert intrinsics.fy == pytest.approx(truth.fy, rel=0.01)
    assert intrinsics.cx == pytest.approx(truth.cx, abs=4) and intrinsics.cy == pytest.approx(truth.cy, abs=4)


def test_too_few_views_is_a_clear_error():
    with pytest.raises(RacerError, match=f"found in 2 views; calibration needs at least {MIN_VIEWS}"):
        calibrate([(np.zeros((6, 1, 3)), np.zeros((6, 1, 2)))] * 2, (640, 480))


class TwoSizes(FrameSource):
    """A replay-like source whose second frame has another size."""

    def __init__(self):
        self.frames = [
            Frame(np.zeros((480, 640, 3), np.uint8), 0.0, 0),
            Frame(np.zeros((240, 320, 3), np.uint8), 2.0, 1),
        ]

    def latest(self):
        return self.frames[0] if len(self.frames) == 1 else self.frames.pop(0)

    lost = False


def test_frames_of_different_sizes_are_a_config_error():
    with pytest.raises(ConfigError, match="320x240, earlier frames 640x480"):
        collect_views(TwoSizes(), default_board(), views=2, interval_s=1.0, timeout_s=5.0)

