"""Recordings as a camera: :class:`RecordedSource`, the pacing every recording shares, and
:class:`ReplaySource`, a folder of images or a video file.

A recording plays in one of two ways (docs/perception.md, "Recordings and replay"):

- frame by frame (``realtime=False``, tools such as ``racer detect`` and ``racer record``): every
  :meth:`~RecordedSource.latest` call returns the next frame, as fast as the reader asks, each frame
  stamped with the recording's own time (s);
- in real time (``realtime=True``, the daemon): the recording plays at its own rate on the reader's
  clock from the reader's first call; :meth:`~RecordedSource.latest` returns the newest frame due,
  skipping frames a slower reader misses, as a live camera does, and stamps frames on the reader's
  clock (the first frame at the first call), so a frame is never older than one recording period and
  the daemon's stale-frame rule holds.

Either way the source ends after its last frame: ``ended`` turns True (frame by frame, at the call
after the last frame, which returns None; in real time, one recording period after the last frame
came due, until when that frame is still returned). A recording is never ``lost``.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from onboard.camera.frames import Frame, FrameSource, quiet_opencv
from onboard.camera.intrinsics import Intrinsics
from onboard.errors import RacerError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm")
DEFAULT_FPS = 30.0  # the frame rate of a folder of images, unless told
DUE_TOLERANCE_S = 1e-6  # recorded time stamps are float ms: a frame due within this is due


@dataclass(frozen=True, eq=False)
class RecordedFrame:
    """One frame as a recording holds it: BGR image, its time in the recording (s), depth (m) or None."""

    image: np.ndarray
    t: float
    depth_m: np.ndarray | None = None


class RecordedSource(FrameSource):
    """A finite recording as a frame source, paced frame by frame or in real time on ``clock`` (s).

    Subclasses give :meth:`_next` (the next frame in order, None past the end) and ``period_s`` (the
    recording's frame period, s).
    """

    period_s: float = 1.0 / DEFAULT_FPS

    def __init__(self, *, realtime: bool, clock: Callable[[], float]):
        self.realtime = realtime
        self._clock = clock
        self._count = 0  # frames read from the recording
        self._shown: Frame | None = None  # the frame latest() returns in real time
        self._ahead: tuple[RecordedFrame, int] | None = None  # the next frame and its index
        self._start: tuple[float, float] | None = None  # (reader's clock, recording's time) at the start
        self._last_due = 0.0  # reader's clock time the last frame came due
        self._over = False  # frame by frame: read past the end; in real time: the last frame is shown

    def _next(self) -> RecordedFrame | None:
        raise NotImplementedError

    def _read(self) -> tuple[RecordedFrame, int] | None:
        entry = self._next()
        if entry is None:
            self.close()
            return None
        self._count += 1
        return entry, self._count - 1

    @property
    def ended(self) -> bool:
        if not self.realtime or not self._over:
            return self._over
        return self._clock() + DUE_TOLERANCE_S >= self._last_due + self.period_s

    def latest(self) -> Frame | None:
        if self.ended:
            return self._shown
        if not self.realtime:
            read = self._read()
            if read is None:
                self._over = True
                return None
            (entry, index) = read
            return Frame(entry.image, entry.t, index, entry.depth_m)
        return self._latest_due(self._clock())

    def _latest_due(self, now: float) -> Frame | None:
        if self._start is None:
            self._ahead = self._read()
            if self._ahead is None:
                raise RacerError("the recording holds no frames")
            self._start = (now, self._ahead[0].t)
        clock_start, recording_start = self._start
        while self._ahead is not None:
            entry, index = self._ahead
            due = clock_start + (entry.t - recording_start)
            if due > now + DUE_TOLERANCE_S:
                break
            self._shown = Frame(entry.image, min(due, now), index, entry.depth_m)
            self._last_due = due
            self._ahead = self._read()
        self._over = self._ahead is None
        return self._shown

    @property
    def lost(self) -> bool:
        return False


class ReplaySource(RecordedSource):
    """Frames from a directory of images (in name order) or a video file, ``fps`` frames a second.

    ``fps`` None: a video's own rate (30 where the file does not say), 30 for a folder. Frame i of the
    recording is at i / fps s.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        fps: float | None = None,
        realtime: bool = False,
        intrinsics: Intrinsics | None = None,
        clock: Callable[[], float] = time.monotonic,
    ):
        super().__init__(realtime=realtime, clock=clock)
        self.path = Path(path)
        self.intrinsics = intrinsics
        self._video: cv2.VideoCapture | None = None
        self._files: list[Path] = []
        if self.path.is_dir():
            self._files = sorted(p for p in self.path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
            if not self._files:
                raise RacerError(f"replay directory {self.path} holds no {'/'.join(IMAGE_SUFFIXES)} images")
        elif self.path.is_file():
            with quiet_opencv():
                self._video = cv2.VideoCapture(str(self.path))
            if not self._video.isOpened():
                raise RacerError(f"cannot open {self.path} as a video file")
            fps = fps or self._video.get(cv2.CAP_PROP_FPS) or None
        else:
            raise RacerError(f"replay path {self.path} does not exist")
        if fps is not None and not fps > 0:
            raise RacerError(f"replay fps must be > 0, got {fps}")
        self.fps = float(fps or DEFAULT_FPS)
        self.period_s = 1.0 / self.fps

    def _next(self) -> RecordedFrame | None:
        index = self._count
        if self._files:
            if index >= len(self._files):
                return None
            image = cv2.imread(str(self._files[index]), cv2.IMREAD_COLOR)
            if image is None:
                raise RacerError(f"cannot read image {self._files[index]}")
        else:
            ok, image = self._video.read()
            if not ok or image is None:
                return None
        return RecordedFrame(image, index * self.period_s)

    def close(self) -> None:
        if self._video is not None:
            self._video.release()
