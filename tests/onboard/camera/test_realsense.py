"""The realsense source: without pyrealsense2 it is one clear error naming the alternative."""

from __future__ import annotations

import pytest

from onboard.camera.uri import open_camera
from onboard.errors import RacerError


def test_realsense_without_the_sdk_names_the_alternative():
    try:
        import pyrealsense2  # noqa: F401
    except ImportError:
        with pytest.raises(RacerError, match="pyrealsense2.*v4l2:auto"):
            open_camera("realsense")
    else:
        pytest.skip("pyrealsense2 is installed here")
