"""Recordings in the RealSense SDK's own format from any frames: :class:`CameraRecorder` writes them
through a librealsense software device, and :func:`record_source` records a frame source.

A software device is a camera made in software: the recorder writes what it streams exactly as it
writes a live D435 (librealsense 2.58 and newer write ROS2 ``.db3`` files), so rendered, replayed and
real sessions share one format, and all of them play back through the SDK's pipeline
(onboard/camera/playback.py). The colour stream is BGR8 with the intrinsics given; depth, where given,
is a Z16 stream in millimetres aligned to the colour image (same intrinsics, identity extrinsics).
Pixels are stored as given: a recording plays back bit-identical images.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from onboard.camera.frames import Frame, FrameSource
from onboard.camera.intrinsics import Intrinsics
from onboard.camera.realsense import import_pyrealsense2
from onboard.errors import ConfigError, RacerError

DEPTH_UNIT_M = 0.001  # one Z16 step: the D435's default depth unit
RECORDING_SUFFIX = ".db3"


def check_recording_path(path: str | os.PathLike) -> Path:
    """The path of a new recording: librealsense (>= 2.58) writes only ROS2 .db3 files."""
    path = Path(path)
    if path.suffix.lower() != RECORDING_SUFFIX:
        raise ConfigError(f"{path}: recordings are .db3 files (librealsense writes no .bag since 2.58)")
    if not path.parent.is_dir():
        raise ConfigError(f"{path}: no such directory {path.parent}")
    return path


class CameraRecorder:
    """Writes frames of one size to a .db3 recording; :meth:`close` finalises the file.

    ``fps`` is the stream's nominal rate (the recording's metadata); each frame keeps its own time
    stamp, ``t`` s. ``depth`` adds the aligned depth stream; every frame then needs ``depth_m``.
    """

    def __init__(self, path: str | os.PathLike, intrinsics: Intrinsics, *, fps: float, depth: bool = False):
        self.path = check_recording_path(path)
        self.intrinsics, self.depth = intrinsics, depth
        self.frames = 0
        rs = self._rs = import_pyrealsense2()
        device = rs.software_device()
        device.register_info(rs.camera_info.name, "aruco-racer software camera")
        colour_sensor = device.add_sensor("RGB Camera")
        self._colour = (
            colour_sensor,
            self._stream(colour_sensor, rs.stream.color, rs.format.bgr8, 3, fps, 0),
        )
        self._depth = None
        if depth:
            depth_sensor = device.add_sensor("Stereo Module")
            depth_sensor.add_read_only_option(rs.option.depth_units, DEPTH_UNIT_M)
            self._depth = (
                depth_sensor,
                self._stream(depth_sensor, rs.stream.depth, rs.format.z16, 2, fps, 1),
            )
            same_place = rs.extrinsics()
            same_place.rotation, same_place.translation = [1, 0, 0, 0, 1, 0, 0, 0, 1], [0, 0, 0]
            self._depth[1].register_extrinsics_to(self._colour[1], same_place)
        try:
            self._recorder = rs.recorder(str(self.path), device)
        except RuntimeError as exc:
            raise RacerError(f"cannot record to {self.path}: {exc}") from None
        self._device = device
        for sensor, profile in filter(None, (self._colour, self._depth)):
            sensor.set_metadata(rs.frame_metadata_value.actual_fps, int(round(fps)))
            sensor.open(profile)
            sensor.start(lambda frame: None)

    def _stream(self, sensor, kind, pixel_format, bytes_per_pixel: int, fps: float, uid: int):
        rs, i = self._rs, self.intrinsics
        intrinsics = rs.intrinsics()
        intrinsics.width, intrinsics.height = i.width, i.height
        intrinsics.fx, intrinsics.fy, intrinsics.ppx, intrinsics.ppy = i.fx, i.fy, i.cx, i.cy
        intrinsics.model, intrinsics.coeffs = rs.distortion.brown_conrady, [float(c) for c in i.dist_coeffs]
        stream = rs.video_stream()
        stream.type, stream.index, stream.uid = kind, 0, uid
        stream.width, stream.height, stream.fps = i.width, i.height, int(round(fps))
        stream.bpp, stream.fmt, stream.intrinsics = bytes_per_pixel, pixel_format, intrinsics
        return sensor.add_video_stream(stream)

    def write(self, image: np.ndarray, t: float, depth_m: np.ndarray | None = None) -> None:
        """Add one BGR uint8 image (and its depth, m) stamped ``t`` s; frames in time order."""
        size = (self.intrinsics.height, self.intrinsics.width)
        if image.shape != (*size, 3) or image.dtype != np.uint8:
            raise RacerError(
                f"frame {self.frames} is {image.shape} {image.dtype}, the recording {size} BGR uint8"
            )
        if self.depth and depth_m is None:
            raise RacerError(f"frame {self.frames} has no depth for a recording with depth")
        self._send(self._colour, np.ascontiguousarray(image), 3, t)
        if self.depth:
            z16 = np.clip(np.nan_to_num(np.asarray(depth_m)) / DEPTH_UNIT_M + 0.5, 0, 65535).astype(np.uint16)
            self._send(self._depth, np.ascontiguousarray(z16), 2, t)
        self.frames += 1

    def _send(self, stream, pixels: np.ndarray, bytes_per_pixel: int, t: float) -> None:
        rs = self._rs
        sensor, profile = stream
        frame = rs.software_video_frame()
        frame.pixels, frame.stride, frame.bpp = (
            pixels,
            self.intrinsics.width * bytes_per_pixel,
            bytes_per_pixel,
        )
        frame.timestamp, frame.domain = t * 1000.0, rs.timestamp_domain.hardware_clock
        frame.frame_number, frame.profile = self.frames, profile.as_video_stream_profile()
        if bytes_per_pixel == 2:
            frame.depth_units = DEPTH_UNIT_M
        sensor.on_video_frame(frame)

    def close(self) -> None:
        """Stop the streams and release the recorder: the file is complete only then."""
        if self._device is None:
            return
        for sensor, _ in filter(None, (self._colour, self._depth)):
            sensor.stop()
            sensor.close()
        self._recorder = self._device = self._colour = self._depth = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def record_source(
    source: FrameSource,
    path: str | os.PathLike,
    *,
    intrinsics: Intrinsics,
    fps: float,
    seconds: float | None = None,
    depth: bool = False,
    lost_timeout_s: float = 5.0,
) -> int:
    """Record each new frame of ``source`` until it ends or ``seconds`` of its time; the frame count.

    A recording being read (a replay folder, another recording) is read frame by frame; a live source
    is polled for new frames. ``depth`` needs frames with depth.
    """
    with CameraRecorder(path, intrinsics, fps=fps, depth=depth) as recorder:
        first_t, last_seq, lost_since = None, None, None
        while True:
            frame: Frame | None = source.latest()
            if source.ended:
                break
            if frame is None or frame.seq == last_seq:
                if source.lost:
                    lost_since = lost_since or time.monotonic()
                    if time.monotonic() - lost_since > lost_timeout_s:
                        raise RacerError(f"camera lost for {lost_timeout_s:.0f} s")
                time.sleep(0.002)
                continue
            first_t = frame.t if first_t is None else first_t
            if seconds is not None and frame.t - first_t >= seconds:
                break
            if depth and frame.depth_m is None:
                raise ConfigError(
                    "--depth: this camera gives no depth (a RealSense or a recording with depth does)"
                )
            last_seq, lost_since = frame.seq, None
            recorder.write(frame.image, frame.t, frame.depth_m)
        return recorder.frames


class RunRecording:
    """The daemon's camera frames of one run (``log.record_camera``): each new frame a cycle used, at the
    control rate ``rate_hz``, stamped with its capture time; frames of another size than ``intrinsics``
    (a ``frame_size`` stop) are left out. The file is made at the first frame."""

    def __init__(self, path: str | os.PathLike, intrinsics: Intrinsics, rate_hz: float):
        self.path, self.intrinsics, self.rate_hz = Path(path), intrinsics, rate_hz
        self._recorder: CameraRecorder | None = None
        self._last_seq: int | None = None

    def write(self, frame: Frame | None) -> None:
        if frame is None or frame.seq == self._last_seq:
            return
        if frame.image.shape[:2] != (self.intrinsics.height, self.intrinsics.width):
            return
        if self._recorder is None:
            self._recorder = CameraRecorder(self.path, self.intrinsics, fps=self.rate_hz)
        self._last_seq = frame.seq
        self._recorder.write(frame.image, frame.t)

    def close(self) -> None:
        if self._recorder is not None:
            self._recorder.close()
