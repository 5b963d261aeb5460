"""RealSense recordings as a camera: :class:`PlaybackSource` plays a ``.db3`` or ``.bag`` file through
librealsense's own pipeline (``realsense:FILE``).

The SDK reads the file as fast as it is asked (non-real-time playback, no frame dropped); the pacing,
frame by frame or in real time on the reader's clock, is :class:`~onboard.camera.replay.RecordedSource`'s,
the same as for every recording. Frames carry the recording's time stamps (the colour frame's, ms in
the file). Where the file holds depth, each colour frame comes with the depth frame of the same time
stamp aligned to it by ``rs.align`` (metres; None for a colour frame without its depth frame).
"""

from __future__ import annotations

import os
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from onboard.camera.intrinsics import Intrinsics
from onboard.camera.realsense import import_pyrealsense2, intrinsics_of
from onboard.camera.replay import RecordedFrame, RecordedSource
from onboard.errors import RacerError

PLAYBACK_SUFFIXES = (".db3", ".bag")
POLL_MS = 20  # how long one wait for the pipeline's next frames lasts
STALL_S = 5.0  # no frame for this long while the file still plays: a broken recording

_TO_BGR = {"bgr8": None, "rgb8": cv2.COLOR_RGB2BGR, "yuyv": cv2.COLOR_YUV2BGR_YUYV}


class PlaybackSource(RecordedSource):
    """A RealSense recording: colour frames in order, and depth aligned to them where recorded.

    ``intrinsics`` None: the colour stream's own from the file. ``depth`` False ignores recorded depth.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        realtime: bool = False,
        depth: bool = False,
        intrinsics: Intrinsics | None = None,
        clock: Callable[[], float] = time.monotonic,
    ):
        super().__init__(realtime=realtime, clock=clock)
        self.path = Path(path)
        if self.path.suffix.lower() not in PLAYBACK_SUFFIXES:
            raise RacerError(f"{self.path}: a RealSense recording is a .db3 or .bag file")
        if not self.path.is_file():
            raise RacerError(f"recording {self.path} does not exist")
        rs = self._rs = import_pyrealsense2()
        config = rs.config()
        config.enable_device_from_file(str(self.path), repeat_playback=False)
        config.enable_stream(rs.stream.color)
        self._pipeline = rs.pipeline()
        try:  # non-real-time from the first frame on: set later, the first frames could be dropped
            device = config.resolve(rs.pipeline_wrapper(self._pipeline)).get_device()
            self.has_depth = depth and _holds(device, rs.stream.depth)
            if self.has_depth:
                config.enable_stream(rs.stream.depth)
                device = config.resolve(rs.pipeline_wrapper(self._pipeline)).get_device()
            device.as_playback().set_real_time(False)
            profile = self._pipeline.start(config)
        except RuntimeError as exc:
            raise RacerError(f"cannot play {self.path}: {_reason(exc)}") from None
        self._playback = profile.get_device().as_playback()
        self._playing = True
        colour = profile.get_stream(rs.stream.color).as_video_stream_profile()
        pixel_format = str(colour.format()).split(".")[-1]
        self._conversion = _TO_BGR.get(pixel_format)
        if pixel_format not in _TO_BGR:
            self.close()
            raise RacerError(f"{self.path}: colour frames in {colour.format()}, not BGR8, RGB8 or YUYV")
        self.intrinsics = intrinsics or intrinsics_of(colour)
        self.period_s = 1.0 / (colour.fps() or 30)
        self._align = rs.align(rs.stream.color) if self.has_depth else None
        self._pending: RecordedFrame | None = None  # a colour frame whose depth may still come
        self._ready: deque[RecordedFrame] = deque()
        self._last_t: float | None = None  # the newest colour frame's time stamp, s

    def _wait(self):
        """The pipeline's next frame set, or None at the end of the file."""
        stalled_at = time.monotonic() + STALL_S
        while True:
            ok, frames = self._pipeline.try_wait_for_frames(POLL_MS)
            if ok:
                return frames
            if self._playback.current_status() == self._rs.playback_status.stopped:
                ok, frames = self._pipeline.try_wait_for_frames(2 * POLL_MS)
                return frames if ok else None
            if time.monotonic() > stalled_at:
                raise RacerError(f"{self.path}: no frame for {STALL_S:.0f} s (a damaged recording?)")

    def _next(self) -> RecordedFrame | None:
        while not self._ready and self._playing:
            frames = self._wait()
            if frames is None:
                self._playing = False
                if self._pending is not None:
                    self._ready.append(self._pending)
            else:
                self._sort(frames)
        return self._ready.popleft() if self._ready else None

    def _sort(self, frames) -> None:
        """Queue the colour frames of a frame set. The pipeline gives a new set whenever either stream
        has a new frame, with the newest of the other, so a colour frame waits for the set that holds
        the depth frame of its own time stamp, or goes without when the next colour frame comes first."""
        colour = frames.get_color_frame()
        if not colour:
            return
        t = colour.get_timestamp() / 1000.0
        if t != self._last_t:
            self._last_t = t
            if self._pending is not None:
                self._ready.append(self._pending)
                self._pending = None
            if not self.has_depth:
                self._ready.append(self._colour(colour, t))
            elif self._depth_matches(frames, t):
                self._ready.append(self._with_depth(frames, t))
            else:
                self._pending = self._colour(colour, t)
        elif self._pending is not None and self._depth_matches(frames, t):
            self._ready.append(self._with_depth(frames, t))
            self._pending = None

    def _depth_matches(self, frames, t: float) -> bool:
        depth = frames.get_depth_frame()
        return bool(depth) and abs(depth.get_timestamp() / 1000.0 - t) < self.period_s / 2

    def _colour(self, colour, t: float, depth_m: np.ndarray | None = None) -> RecordedFrame:
        image = np.asanyarray(colour.get_data())
        image = image.copy() if self._conversion is None else cv2.cvtColor(image, self._conversion)
        return RecordedFrame(image, t, depth_m)

    def _with_depth(self, frames, t: float) -> RecordedFrame:
        aligned = self._align.process(frames)
        depth = aligned.get_depth_frame()
        depth_m = np.asanyarray(depth.get_data()).astype(np.float32) * depth.get_units()
        return self._colour(aligned.get_color_frame(), t, depth_m)

    def close(self) -> None:
        if getattr(self, "_pipeline", None) is not None and getattr(self, "_playback", None) is not None:
            try:
                self._pipeline.stop()
            except RuntimeError:
                pass
            self._playback = None


def _holds(device, stream) -> bool:
    """Whether a playback device's file holds ``stream``."""
    return any(p.stream_type() == stream for s in device.query_sensors() for p in s.get_stream_profiles())


def _reason(exc: RuntimeError) -> str:
    """librealsense's message without its request preamble: what is wrong with the file."""
    text = str(exc)
    return text.split("Reason: ", 1)[-1] if "Reason: " in text else text
