"""Frames and the one interface every camera source has: :class:`Frame`, :class:`FrameSource`, and
:class:`CaptureThread`, which reads a live :class:`Device` in a thread and keeps only the newest frame.

Keeping only the newest frame means a 5 Hz reader never gets the stale frames a driver queues. A lost
camera (unplugged, timeouts, no frames) is a state the caller sees (``lost``), never an exception
inside the control loop; the thread reopens the device when it returns.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np

from onboard.camera.intrinsics import Intrinsics
from onboard.errors import RacerError

log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class Frame:
    """One camera image: BGR uint8 (H, W, 3), capture time t (s), sequence number, and where recorded the
    depth aligned to the image, float32 metres (H, W), 0 where the camera measured nothing.

    t is on the monotonic clock for a live camera and for a recording played in real time; a recording
    read frame by frame carries its own time stamps (docs/perception.md, "Recordings and replay").
    """

    image: np.ndarray
    t: float
    seq: int
    depth_m: np.ndarray | None = None


class FrameSource:
    """The newest frame, non-blocking; ``lost`` while the camera gives no fresh frames."""

    intrinsics: Intrinsics | None = None
    ended = False  # a recording played to its end; a live camera never ends

    def latest(self) -> Frame | None:
        raise NotImplementedError

    @property
    def lost(self) -> bool:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@contextlib.contextmanager
def quiet_opencv():
    """Silence OpenCV's own warnings while opening a device or file: failures get one clear message."""
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
    try:
        yield
    finally:
        cv2.utils.logging.setLogLevel(level)


class Device(Protocol):
    """What the capture thread needs of an open camera (cv2.VideoCapture has this shape)."""

    def read(self) -> tuple[bool, np.ndarray | None]: ...

    def release(self) -> None: ...


class CaptureThread(FrameSource):
    """Reads a device in a thread, keeps only the newest frame, reopens a lost device.

    ``open_device()`` returns an open :class:`Device` or raises (RacerError or OSError) while the device
    is absent. The first open happens in the constructor, so a start-up failure is an exception; from
    then on the camera is ``lost`` when no frame arrived within ``stale_after_s``, and after
    ``max_failed_reads`` failed reads in a row the thread releases the device and tries to reopen it
    every ``reopen_interval_s``. ``clock`` stamps the frames (s, monotonic).
    """

    def __init__(
        self,
        open_device: Callable[[], Device],
        *,
        name: str = "camera",
        intrinsics: Intrinsics | None = None,
        stale_after_s: float = 1.0,
        reopen_interval_s: float = 1.0,
        max_failed_reads: int = 5,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.name = name
        self.intrinsics = intrinsics
        self.stale_after_s = stale_after_s
        self.reopen_interval_s = reopen_interval_s
        self.max_failed_reads = max_failed_reads
        self._open_device = open_device
        self._clock = clock
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._newest: Frame | None = None
        self._seq = -1
        self.reopen_count = 0
        self.last_error: str | None = None
        self._device: Device | None = open_device()
        self._thread = threading.Thread(target=self._run, name=f"capture {name}", daemon=True)
        self._thread.start()

    def _reopen(self) -> bool:
        """Try once to open the device again; False (after waiting the interval) while it is absent."""
        try:
            self._device = self._open_device()
        except (RacerError, OSError, cv2.error) as exc:
            self.last_error = str(exc)
            self._stop.wait(self.reopen_interval_s)
            return False
        self.reopen_count += 1
        log.info("%s: reopened", self.name)
        return True

    def _run(self) -> None:
        failed_reads = 0
        while not self._stop.is_set():
            if self._device is None and not self._reopen():
                continue
            ok, image = self._device.read()
            if not ok or image is None:
                failed_reads += 1
                if failed_reads >= self.max_failed_reads:
                    log.warning("%s: %d failed reads, reopening", self.name, failed_reads)
                    self.last_error = f"{failed_reads} failed reads"
                    self._device.release()
                    self._device = None
                    failed_reads = 0
                else:
                    self._stop.wait(0.01)
                continue
            failed_reads = 0
            t = self._clock()
            with self._lock:
                self._seq += 1
                self._newest = Frame(image, t, self._seq)

    def latest(self) -> Frame | None:
        with self._lock:
            return self._newest

    @property
    def lost(self) -> bool:
        frame = self.latest()
        return frame is None or self._clock() - frame.t > self.stale_after_s

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        if self._thread.is_alive():  # stuck in a driver read: releasing under it could crash
            log.warning("%s: capture thread did not stop; leaving the device to the process exit", self.name)
            return
        if self._device is not None:
            self._device.release()
            self._device = None
