"""Recorded frames as a camera: :class:`ReplaySource` plays a folder of images or a video file."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from onboard.camera.frames import Frame, FrameSource, quiet_opencv
from onboard.camera.intrinsics import Intrinsics
from onboard.errors import RacerError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm")


class ReplaySource(FrameSource):
    """Frames from a directory of images (in name order) or a video file.

    With ``fps=None`` every call of :meth:`latest` returns the next frame, so a reader sees each frame
    once, in order (time stamps are spaced 1/30 s). With ``fps`` set, playback runs in real time on
    ``clock`` (s): :meth:`latest` returns the newest frame due, skipping frames a slow reader missed,
    like a live camera. After the last frame :meth:`latest` returns None and ``ended`` and ``lost`` are
    True.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        fps: float | None = None,
        intrinsics: Intrinsics | None = None,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.path = Path(path)
        self.fps = fps
        self.intrinsics = intrinsics
        self._clock = clock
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
        else:
            raise RacerError(f"replay path {self.path} does not exist")
        self._t0 = clock()
        self._index = -1  # index of the frame last read from disk
        self._frame: Frame | None = None
        self.ended = False

    def _read(self, index: int) -> np.ndarray | None:
        """Image number ``index`` (never going backwards), None past the end."""
        if self._files:
            if index >= len(self._files):
                return None
            image = cv2.imread(str(self._files[index]), cv2.IMREAD_COLOR)
            if image is None:
                raise RacerError(f"cannot read image {self._files[index]}")
            return image
        while self._index < index - 1:  # skip frames a real-time reader missed
            if not self._video.grab():
                return None
            self._index += 1
        ok, image = self._video.read()
        return image if ok else None

    def latest(self) -> Frame | None:
        if self.ended:
            return None
        due = self._index + 1 if self.fps is None else int((self._clock() - self._t0) * self.fps)
        if due <= self._index:
            return self._frame
        image = self._read(due)
        if image is None:
            self.ended = True
            self._frame = None
            self.close()
            return None
        self._index = due
        period = 1.0 / (self.fps or 30.0)
        self._frame = Frame(image, self._t0 + due * period, due)
        return self._frame

    @property
    def lost(self) -> bool:
        return self.ended

    def close(self) -> None:
        if self._video is not None:
            self._video.release()
