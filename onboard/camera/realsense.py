"""The D435 through the RealSense SDK: :class:`RealSenseSource`, with intrinsics from the device.

pyrealsense2 is optional (not a dependency of the robot's install; no wheels for some ARM Pythons):
it is imported only when a ``realsense`` source is opened, and its absence is one clear error.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from onboard.camera.frames import CaptureThread
from onboard.camera.intrinsics import Intrinsics
from onboard.errors import RacerError


def _import_pyrealsense2():
    try:
        import pyrealsense2
    except ImportError:
        raise RacerError(
            "the realsense source needs pyrealsense2 (pip install pyrealsense2; no wheels for some "
            "ARM Pythons): use v4l2:auto instead"
        ) from None
    return pyrealsense2


class _RealSenseDevice:
    """A pyrealsense2 colour pipeline in the Device shape, with the stream's intrinsics."""

    def __init__(self, rs, width: int, height: int, fps: int, timeout_ms: int):
        self._timeout_ms = timeout_ms
        self._pipeline = rs.pipeline()
        config = rs.config()
        config.enable_stream(rs.stream.color, width, height, rs.format.bgr8, fps)
        try:
            profile = self._pipeline.start(config)
        except RuntimeError as exc:
            raise RacerError(f"RealSense: no {width}x{height}@{fps} colour stream: {exc}") from None
        i = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        k = np.array([[i.fx, 0, i.ppx], [0, i.fy, i.ppy], [0, 0, 1]], dtype=np.float64)
        self.intrinsics = Intrinsics(i.width, i.height, k, np.array(list(i.coeffs)[:5], dtype=np.float64))

    def read(self):
        try:
            frames = self._pipeline.wait_for_frames(self._timeout_ms)
        except RuntimeError:  # timeout or a device gone
            return False, None
        colour = frames.get_color_frame()
        if not colour:
            return False, None
        return True, np.asanyarray(colour.get_data()).copy()

    def release(self):
        try:
            self._pipeline.stop()
        except RuntimeError:
            pass


class RealSenseSource(CaptureThread):
    """The D435 colour stream through pyrealsense2 (optional); intrinsics from the device."""

    def __init__(
        self,
        *,
        width: int = 640,
        height: int = 480,
        fps: int = 30,
        stale_after_s: float = 1.0,
        reopen_interval_s: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ):
        rs = _import_pyrealsense2()

        def open_device() -> _RealSenseDevice:
            device = _RealSenseDevice(rs, width, height, int(fps), timeout_ms=int(stale_after_s * 1000))
            self.intrinsics = device.intrinsics
            return device

        super().__init__(
            open_device,
            name="realsense",
            stale_after_s=stale_after_s,
            reopen_interval_s=reopen_interval_s,
            clock=clock,
        )
