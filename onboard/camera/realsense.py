"""The D435 through the RealSense SDK (pyrealsense2): loading the SDK, the colour sensor's options,
the camera's own intrinsics, and :class:`RealSenseSource`, the live colour stream.

pyrealsense2 comes with the ``realsense`` extra, and libusb-1.0 with it from libusb-package, loaded
before the SDK so that the robot needs no system package. Both are imported only when a RealSense
camera, recording or recorder is opened; their absence is one line naming the extra (exit 3).
"""

from __future__ import annotations

import ctypes
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from onboard.camera.frames import CaptureThread
from onboard.camera.intrinsics import Intrinsics
from onboard.errors import ConfigError, RacerError

EXPOSURE_UNIT_MS = 0.1  # the D435 colour sensor's rs.option.exposure counts 100 us


class SdkMissing(RacerError):
    """pyrealsense2 (the ``realsense`` extra) is not installed: the same exit as a missing extra."""

    exit_code = 3


def import_pyrealsense2():
    """The pyrealsense2 module, with libusb-package's libusb-1.0 loaded first where it is installed."""
    try:
        import libusb_package

        library = libusb_package.get_library_path()
        if library is not None:
            ctypes.CDLL(str(library), mode=ctypes.RTLD_GLOBAL)
    except ImportError:  # a system libusb-1.0 serves as well
        pass
    try:
        import pyrealsense2
    except ImportError as exc:
        raise SdkMissing(
            f"RealSense needs the 'realsense' extra (pyrealsense2: {exc}): "
            "pip install 'aruco-racer[onboard,realsense]', or use the camera as v4l2:auto"
        ) from None
    return pyrealsense2


def intrinsics_of(profile) -> Intrinsics:
    """A video stream profile's intrinsics (the SDK's Brown-Conrady order is OpenCV's)."""
    i = profile.as_video_stream_profile().get_intrinsics()
    k = np.array([[i.fx, 0, i.ppx], [0, i.fy, i.ppy], [0, 0, 1]], dtype=np.float64)
    return Intrinsics(i.width, i.height, k, np.array(list(i.coeffs)[:5], dtype=np.float64))


@dataclass(frozen=True)
class ColourOptions:
    """The D435 colour sensor's exposure settings, ``[camera.options]`` keys; None leaves the camera's own.

    ``exposure_ms`` (manual exposure, ms; 0.1 ms steps) turns auto exposure off, and ``gain`` (sensor
    units, 0-128 on the D435) applies then; ``auto_exposure_priority`` false keeps the frame rate when
    auto exposure would lengthen the exposure; ``white_balance_k`` (kelvin) turns auto white balance off.
    """

    auto_exposure: bool | None = None
    exposure_ms: float | None = None
    gain: float | None = None
    auto_exposure_priority: bool | None = None
    white_balance_k: float | None = None

    def __post_init__(self):
        if self.exposure_ms is not None and self.auto_exposure:
            raise ConfigError("camera.options: exposure_ms sets a manual exposure: drop auto_exposure = true")
        if self.gain is not None and self.auto_exposure:
            raise ConfigError("camera.options: gain applies with manual exposure: drop auto_exposure = true")

    def settings(self, rs) -> list[tuple[str, object, float]]:
        """(key, rs.option, value in the sensor's units) in the order they are set."""
        auto = self.auto_exposure
        if auto is None and (self.exposure_ms is not None or self.gain is not None):
            auto = False
        out = []
        if auto is not None:
            out.append(("auto_exposure", rs.option.enable_auto_exposure, float(auto)))
        if self.exposure_ms is not None:
            out.append(("exposure_ms", rs.option.exposure, round(self.exposure_ms / EXPOSURE_UNIT_MS)))
        if self.gain is not None:
            out.append(("gain", rs.option.gain, float(self.gain)))
        if self.auto_exposure_priority is not None:
            out.append(
                (
                    "auto_exposure_priority",
                    rs.option.auto_exposure_priority,
                    float(self.auto_exposure_priority),
                )
            )
        if self.white_balance_k is not None:
            out.append(("white_balance_k", rs.option.enable_auto_white_balance, 0.0))
            out.append(("white_balance_k", rs.option.white_balance, float(self.white_balance_k)))
        return out

    def apply(self, rs, sensor) -> None:
        """Set the options on the colour sensor: an option it lacks or a value out of range is one error."""
        for key, option, value in self.settings(rs):
            if not sensor.supports(option):
                raise RacerError(f"camera.options.{key}: the colour sensor has no {option} option")
            r = sensor.get_option_range(option)
            if not r.min <= value <= r.max:
                scale = EXPOSURE_UNIT_MS if key == "exposure_ms" else 1.0
                raise ConfigError(
                    f"camera.options.{key}: {value * scale:g} is outside the sensor's "
                    f"{r.min * scale:g}..{r.max * scale:g}"
                )
            sensor.set_option(option, value)


class RealSensePipeline:
    """The live D435 through rs.pipeline, in the capture thread's Device shape: colour (BGR), at the
    given size and rate, with the colour options applied; optionally recording every stream to a file.

    ``record_to`` (a .db3 file) records the session in the SDK's own format, ``depth`` adds the
    depth stream at the same size and rate. One RacerError for no camera, a busy one or a stream it
    cannot give.
    """

    def __init__(
        self,
        rs,
        *,
        width: int = 640,
        height: int = 480,
        fps: int = 30,
        options: ColourOptions | None = None,
        timeout_ms: int = 1000,
        record_to: str | None = None,
        depth: bool = False,
    ):
        self._rs, self._timeout_ms = rs, timeout_ms
        if len(rs.context().query_devices()) == 0:
            raise RacerError("no RealSense camera connected (is the D435 plugged in? see `lsusb`)")
        config = rs.config()
        config.enable_stream(rs.stream.color, width, height, rs.format.bgr8, fps)
        if depth:
            config.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
        if record_to is not None:
            config.enable_record_to_file(str(record_to))
        self._pipeline = rs.pipeline()
        streams = f"{width}x{height}@{fps} colour{' and depth' if depth else ''}"
        if not config.can_resolve(rs.pipeline_wrapper(self._pipeline)):
            raise RacerError(f"the RealSense camera cannot give a {streams} stream")
        try:
            profile = self._pipeline.start(config)
        except RuntimeError as exc:
            raise RacerError(f"cannot start the RealSense {streams} stream (camera busy?): {exc}") from None
        try:
            (options or ColourOptions()).apply(rs, profile.get_device().first_color_sensor())
        except RacerError:
            self.release()
            raise
        self.intrinsics = intrinsics_of(profile.get_stream(rs.stream.color))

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
    """The live D435 colour stream, newest frame, intrinsics from the device, ``[camera.options]`` set."""

    def __init__(
        self,
        *,
        width: int = 640,
        height: int = 480,
        fps: int = 30,
        auto_exposure: bool | None = None,
        exposure_ms: float | None = None,
        gain: float | None = None,
        auto_exposure_priority: bool | None = None,
        white_balance_k: float | None = None,
        stale_after_s: float = 1.0,
        reopen_interval_s: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ):
        options = ColourOptions(auto_exposure, exposure_ms, gain, auto_exposure_priority, white_balance_k)
        rs = import_pyrealsense2()

        def open_device() -> RealSensePipeline:
            device = RealSensePipeline(
                rs,
                width=width,
                height=height,
                fps=int(fps),
                options=options,
                timeout_ms=int(stale_after_s * 1000),
            )
            self.intrinsics = device.intrinsics
            return device

        super().__init__(
            open_device,
            name="realsense",
            stale_after_s=stale_after_s,
            reopen_interval_s=reopen_interval_s,
            clock=clock,
        )
