"""UVC cameras through OpenCV's V4L2 backend: :class:`V4L2Source`, opening and checking a node's mode,
and finding the D435's colour node (``v4l2:auto``) by its name and YUYV support.

The stock uvcvideo driver exposes the D435's colour stream as one /dev/videoN among its depth and
infrared nodes; the node's number moves when the camera is plugged in again.
"""

from __future__ import annotations

import fcntl
import logging
import os
import struct
import time
from collections.abc import Callable
from pathlib import Path

import cv2

from onboard.camera.frames import CaptureThread, quiet_opencv
from onboard.camera.intrinsics import Intrinsics
from onboard.errors import RacerError

log = logging.getLogger(__name__)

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


def _check_mode(cap: cv2.VideoCapture, device: str, width: int, height: int, fps: float, fourcc: str):
    """Raise (releasing ``cap``) when the driver refused the size or pixel format; warn on the rate."""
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
    with quiet_opencv():
        cap = cv2.VideoCapture(device, cv2.CAP_V4L2)
    if not cap.isOpened():
        raise RacerError(f"cannot open {device} as a V4L2 camera")
    cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter.fourcc(*fourcc))
    cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
    cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
    cap.set(cv2.CAP_PROP_FPS, fps)
    cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
    _check_mode(cap, device, width, height, fps, fourcc)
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
        clock: Callable[[], float] = time.monotonic,
    ):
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
