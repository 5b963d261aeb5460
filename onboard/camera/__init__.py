"""Camera frames and intrinsics: one small interface for every source.

A :class:`FrameSource` hands out the newest :class:`Frame` (BGR image, capture time on the monotonic
clock, sequence number) without blocking, says whether the camera is ``lost`` and knows its
:class:`Intrinsics` where it can. A camera URI names the source everywhere:

- ``v4l2:/dev/videoN`` or ``v4l2:auto``: a UVC camera through OpenCV's V4L2 backend (the D435's colour
  node under the stock uvcvideo driver); ``auto`` finds the D435 colour node by name and YUYV support.
- ``realsense``: the RealSense SDK (pyrealsense2, optional); intrinsics come from the device.
- ``replay:PATH``: a directory of images in name order, or a video file.

Live sources read in a thread that keeps only the newest frame, so a 5 Hz reader never gets the stale
frames the driver queues. A lost camera (unplugged, timeouts, no frames) is a state the caller sees
(``lost``), never an exception inside the control loop; the thread reopens the device when it returns.
Failures the user can fix at start-up (no such device, refused mode, bad calibration file) raise
RacerError / ConfigError with one clear message.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import logging
import math
import os
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from onboard.errors import ConfigError, RacerError

log = logging.getLogger(__name__)

Clock = Callable[[], float]


# --- intrinsics -------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Intrinsics:
    """Pinhole camera intrinsics for one image size (pixels), OpenCV's model and distortion order."""

    width: int
    height: int
    camera_matrix: np.ndarray  # (3, 3) [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], pixels
    dist_coeffs: np.ndarray  # (5,) k1, k2, p1, p2, k3

    def __post_init__(self):
        k = np.array(self.camera_matrix, dtype=np.float64).reshape(3, 3)
        d = np.array(self.dist_coeffs, dtype=np.float64).reshape(-1)
        if d.shape != (5,):
            raise ConfigError(f"dist_coeffs must hold 5 numbers (k1, k2, p1, p2, k3), got {d.size}")
        if not (np.all(np.isfinite(k)) and np.all(np.isfinite(d))):
            raise ConfigError("camera_matrix and dist_coeffs must be finite numbers")
        if k[0, 0] <= 0 or k[1, 1] <= 0 or k[2, 2] != 1 or k[1, 0] or k[2, 0] or k[2, 1]:
            raise ConfigError("camera_matrix must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0")
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise ConfigError(f"image size must be positive, got {self.width}x{self.height}")
        k.setflags(write=False)
        d.setflags(write=False)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        object.__setattr__(self, "camera_matrix", k)
        object.__setattr__(self, "dist_coeffs", d)

    @classmethod
    def pinhole(cls, width: int, height: int, fx: float, fy: float, cx: float, cy: float) -> Intrinsics:
        """Distortion-free intrinsics from focal lengths and principal point, pixels."""
        return cls(width, height, np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]], float), np.zeros(5))

    @property
    def fx(self) -> float:
        return float(self.camera_matrix[0, 0])

    @property
    def fy(self) -> float:
        return float(self.camera_matrix[1, 1])

    @property
    def cx(self) -> float:
        return float(self.camera_matrix[0, 2])

    @property
    def cy(self) -> float:
        return float(self.camera_matrix[1, 2])

    @property
    def hfov_rad(self) -> float:
        """Horizontal field of view, rad."""
        return math.atan2(self.cx, self.fx) + math.atan2(self.width - self.cx, self.fx)

    def to_dict(self) -> dict:
        """The calibration file's JSON form."""
        return {
            "width": self.width,
            "height": self.height,
            "camera_matrix": self.camera_matrix.tolist(),
            "dist_coeffs": self.dist_coeffs.tolist(),
        }


# One D435 unit's colour intrinsics at 640x480 (units differ: calibrate or read them from the device).
D435_640X480 = Intrinsics.pinhole(640, 480, fx=612.4, fy=610.7, cx=314.3, cy=237.8)


def load_calibration(path: str | os.PathLike) -> Intrinsics:
    """Read a calibration JSON file (see :meth:`Intrinsics.to_dict`); ConfigError on a bad file."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"calibration file {path} does not exist (`racer calibrate` makes one)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read calibration file {path}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"calibration file {path} is not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"calibration file {path} must hold a JSON object")
    missing = [key for key in ("width", "height", "camera_matrix", "dist_coeffs") if key not in data]
    if missing:
        raise ConfigError(f"calibration file {path} lacks {', '.join(missing)}")
    try:
        width, height = data["width"], data["height"]
        if not (isinstance(width, int) and isinstance(height, int)):
            raise ConfigError("width and height must be integers")
        k = np.array(data["camera_matrix"], dtype=np.float64)
        if k.shape != (3, 3):
            raise ConfigError(f"camera_matrix must be 3x3, got shape {k.shape}")
        return Intrinsics(width, height, k, np.array(data["dist_coeffs"], dtype=np.float64))
    except ConfigError as exc:
        raise ConfigError(f"calibration file {path}: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"calibration file {path}: not numbers where numbers belong ({exc})") from None


def save_calibration(intrinsics: Intrinsics, path: str | os.PathLike) -> None:
    """Write intrinsics as a calibration JSON file."""
    Path(path).write_text(json.dumps(intrinsics.to_dict(), indent=2) + "\n")


# --- frames and sources -----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Frame:
    """One camera image: BGR uint8 (H, W, 3), capture time t (monotonic clock, s), sequence number."""

    image: np.ndarray
    t: float
    seq: int


class FrameSource:
    """The newest frame, non-blocking; ``lost`` while the camera gives no fresh frames."""

    intrinsics: Intrinsics | None = None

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
def _quiet_opencv():
    """Silence OpenCV's own warnings while opening a device or file: failures get one clear message."""
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
    try:
        yield
    finally:
        cv2.utils.logging.setLogLevel(level)


# --- replay -----------------------------------------------------------------------------------------
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm")


class ReplaySource(FrameSource):
    """Frames from a directory of images (in name order) or a video file.

    With ``fps=None`` every call of :meth:`latest` returns the next frame, so a reader sees each frame
    once, in order (time stamps are spaced 1/30 s). With ``fps`` set, playback runs in real time on
    ``clock``: :meth:`latest` returns the newest frame due, skipping frames a slow reader missed, like a
    live camera. After the last frame :meth:`latest` returns None and ``ended`` and ``lost`` are True.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        fps: float | None = None,
        intrinsics: Intrinsics | None = None,
        clock: Clock = time.monotonic,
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
            with _quiet_opencv():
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


# --- live capture in a thread -----------------------------------------------------------------------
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
    every ``reopen_interval_s``.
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
        clock: Clock = time.monotonic,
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

    def _run(self) -> None:
        failed_reads = 0
        while not self._stop.is_set():
            if self._device is None:
                try:
                    self._device = self._open_device()
                    self.reopen_count += 1
                    log.info("%s: reopened", self.name)
                except (RacerError, OSError, cv2.error) as exc:
                    self.last_error = str(exc)
                    self._stop.wait(self.reopen_interval_s)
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


# --- V4L2 -------------------------------------------------------------------------------------------
# ioctl numbers of linux/videodev2.h: _IOWR('V', 2, struct v4l2_fmtdesc (64 bytes)) and
# _IOWR('V', 28, struct v4l2_control (8 bytes)).
_VIDIOC_ENUM_FMT = 0xC0405602
_VIDIOC_S_CTRL = 0xC008561C
_V4L2_BUF_TYPE_VIDEO_CAPTURE = 1
_V4L2_CID_EXPOSURE_AUTO_PRIORITY = 0x009A0903
_FMTDESC = struct.Struct("=II I 32s I I 3I")


def v4l2_pixel_formats(device: str) -> list[str]:
    """FOURCC codes a V4L2 capture node offers ('YUYV', 'MJPG', ...); [] for a non-capture node."""
    formats = []
    fd = os.open(device, os.O_RDWR | os.O_NONBLOCK)
    try:
        for index in range(64):
            buf = bytearray(_FMTDESC.pack(index, _V4L2_BUF_TYPE_VIDEO_CAPTURE, 0, b"", 0, 0, 0, 0, 0))
            try:
                fcntl.ioctl(fd, _VIDIOC_ENUM_FMT, buf)
            except OSError:
                break
            formats.append(struct.pack("<I", _FMTDESC.unpack(buf)[4]).decode("ascii", "replace"))
    finally:
        os.close(fd)
    return formats


def find_realsense_colour_node(
    sysfs: str | os.PathLike = "/sys/class/video4linux",
    pixel_formats: Callable[[str], list[str]] = v4l2_pixel_formats,
    dev: str | os.PathLike = "/dev",
) -> str:
    """The D435's colour node: a video device named like a RealSense that offers YUYV."""
    candidates = []
    for node in sorted(Path(sysfs).glob("video*"), key=lambda p: int(p.name[5:] or 0)):
        try:
            name = (node / "name").read_text().strip()
        except OSError:
            continue
        if "realsense" not in name.lower():
            continue
        device = str(Path(dev) / node.name)
        try:
            formats = pixel_formats(device)
        except OSError as exc:
            candidates.append(f"{device} ({exc.strerror})")
            continue
        if "YUYV" in formats:
            return device
        candidates.append(f"{device} ({name}: {'/'.join(formats) or 'no capture formats'})")
    if candidates:
        raise RacerError(f"no RealSense node offers YUYV colour; found {', '.join(candidates)}")
    raise RacerError("no RealSense camera found under /sys/class/video4linux (is the D435 plugged in?)")


def _set_v4l2_control(device: str, control_id: int, value: int) -> bool:
    fd = os.open(device, os.O_RDWR | os.O_NONBLOCK)
    try:
        fcntl.ioctl(fd, _VIDIOC_S_CTRL, bytearray(struct.pack("=Ii", control_id, value)))
        return True
    except OSError:
        return False
    finally:
        os.close(fd)


def open_v4l2(
    device: str,
    *,
    width: int = 640,
    height: int = 480,
    fps: float = 30.0,
    fourcc: str = "YUYV",
    exposure: float | None = None,
) -> cv2.VideoCapture:
    """Open and configure a V4L2 node; RacerError when absent, forbidden or the mode is refused.

    ``exposure`` None keeps auto exposure (with auto exposure priority off, so dim light does not lower
    the frame rate); a number sets manual exposure in the driver's units (100 us for uvcvideo).
    """
    if not os.path.exists(device):
        raise RacerError(f"no camera device {device} (is the camera plugged in? see `ls /dev/video*`)")
    if not os.access(device, os.R_OK | os.W_OK):
        raise RacerError(f"no permission to open {device}: add the user to the 'video' group")
    with _quiet_opencv():
        cap = cv2.VideoCapture(device, cv2.CAP_V4L2)
    if not cap.isOpened():
        raise RacerError(f"cannot open {device} as a V4L2 camera")
    cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter.fourcc(*fourcc))
    cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
    cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
    cap.set(cv2.CAP_PROP_FPS, fps)
    cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
    got_size = (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
    got_fourcc = int(cap.get(cv2.CAP_PROP_FOURCC)).to_bytes(4, "little").decode("ascii", "replace")
    got_fps = cap.get(cv2.CAP_PROP_FPS)
    if got_size != (width, height) or (got_fourcc.strip("\0") and got_fourcc != fourcc):
        cap.release()
        raise RacerError(
            f"{device} refused {fourcc} {width}x{height}: the driver gives {got_fourcc} "
            f"{got_size[0]}x{got_size[1]} (is this the colour node? try v4l2:auto)"
        )
    if got_fps > 0 and abs(got_fps - fps) > 0.5:
        log.warning("%s: asked for %.0f fps, the driver gives %.1f", device, fps, got_fps)
    if not _set_v4l2_control(device, _V4L2_CID_EXPOSURE_AUTO_PRIORITY, 0):
        log.warning("%s: cannot turn auto exposure priority off", device)
    if exposure is None:
        cap.set(cv2.CAP_PROP_AUTO_EXPOSURE, 3)  # V4L2 aperture priority: automatic exposure time
    else:
        cap.set(cv2.CAP_PROP_AUTO_EXPOSURE, 1)  # manual
        cap.set(cv2.CAP_PROP_EXPOSURE, exposure)
    return cap


class V4L2Source(CaptureThread):
    """A UVC camera through OpenCV's V4L2 backend, YUYV 640x480 at 30 fps by default, newest frame."""

    def __init__(
        self,
        device: str = "auto",
        *,
        width: int = 640,
        height: int = 480,
        fps: float = 30.0,
        fourcc: str = "YUYV",
        exposure: float | None = None,
        intrinsics: Intrinsics | None = None,
        stale_after_s: float = 1.0,
        reopen_interval_s: float = 1.0,
        clock: Clock = time.monotonic,
    ):
        self.device_spec = device

        def open_device() -> cv2.VideoCapture:
            # "auto" is looked up again on every reopen: the node number moves when the camera returns.
            path = find_realsense_colour_node() if device == "auto" else device
            return open_v4l2(path, width=width, height=height, fps=fps, fourcc=fourcc, exposure=exposure)

        super().__init__(
            open_device,
            name=f"v4l2:{device}",
            intrinsics=intrinsics,
            stale_after_s=stale_after_s,
            reopen_interval_s=reopen_interval_s,
            clock=clock,
        )


# --- RealSense SDK ----------------------------------------------------------------------------------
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
        clock: Clock = time.monotonic,
    ):
        try:
            import pyrealsense2 as rs
        except ImportError:
            raise RacerError(
                "the realsense source needs pyrealsense2 (pip install pyrealsense2; no wheels for some "
                "ARM Pythons): use v4l2:auto instead"
            ) from None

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


# --- URIs -------------------------------------------------------------------------------------------
def open_camera(uri: str, **options) -> FrameSource:
    """Open a source by URI: ``v4l2:/dev/videoN``, ``v4l2:auto``, ``realsense`` or ``replay:PATH``.

    ``options`` go to the source's constructor (e.g. ``intrinsics``, ``fps``, ``width``, ``height``).
    """
    scheme, _, rest = uri.partition(":")
    if scheme == "v4l2":
        return V4L2Source(rest or "auto", **options)
    if scheme == "realsense":
        return RealSenseSource(**options)
    if scheme == "replay":
        if not rest:
            raise ConfigError("replay needs a path: replay:DIR_OR_VIDEO")
        return ReplaySource(rest, **options)
    if scheme == "sim":
        raise ConfigError("the sim camera exists only in software in the loop (`racer sil`)")
    raise ConfigError(f"unknown camera {uri!r}: use v4l2:/dev/videoN, v4l2:auto, realsense or replay:PATH")
