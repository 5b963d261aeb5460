"""`racer record`: a camera session as a RealSense recording (.db3) that every camera command plays back.

A live RealSense is recorded by librealsense itself (every stream asked for, with the device's own
metadata); any other source (a replay folder or video, another recording, a V4L2 camera) through a
software device, so rendered and real sessions share one format (docs/perception.md, "Recordings and
replay"). Prints one line: the frames recorded, their size and the file.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time

from onboard.camera.intrinsics import load_calibration
from onboard.camera.realsense import RealSensePipeline, import_pyrealsense2
from onboard.camera.recording import check_recording_path, record_source
from onboard.camera.uri import CAMERAS, open_camera
from onboard.errors import ConfigError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add = parser.add_argument
    add("--camera", metavar="URI", required=True, help=CAMERAS)
    add("--out", metavar="FILE", required=True, help="the recording to write, a .db3 file")
    add("--seconds", type=float, metavar="N", help="stop after N s of the camera's time (default: its end)")
    add("--depth", action="store_true", help="record depth too (a RealSense, or a recording with depth)")
    add("--calibration", metavar="FILE", help="intrinsics of a camera without its own (replay, v4l2)")
    add("--fps", type=float, help="frame rate of a replay folder or of a live camera (default 30)")
    add("--width", type=int, default=640, help="live camera image width, px")
    add("--height", type=int, default=480, help="live camera image height, px")


def _record_live_realsense(args: argparse.Namespace) -> int:
    """The D435 recorded by the SDK's own recorder, until --seconds or Ctrl-C; the colour frame count."""
    rs = import_pyrealsense2()
    fps = int(args.fps or 30)
    camera = RealSensePipeline(
        rs, width=args.width, height=args.height, fps=fps, record_to=str(args.out), depth=args.depth
    )
    stop: list[int] = []
    signal.signal(signal.SIGTERM, lambda signum, frame: stop.append(signum))
    frames, start = 0, time.monotonic()
    try:
        while not stop and (args.seconds is None or time.monotonic() - start < args.seconds):
            ok, _ = camera.read()
            frames += ok
    except KeyboardInterrupt:
        pass
    finally:
        camera.release()
    return frames


def run(args: argparse.Namespace) -> int:
    check_recording_path(args.out)
    if args.seconds is not None and not args.seconds > 0:
        raise ConfigError(f"--seconds must be > 0, got {args.seconds}")
    if args.camera == "realsense":
        frames = _record_live_realsense(args)
        size = f"{args.width}x{args.height}"
    else:
        options = {}
        if args.camera.startswith("replay:") and args.fps:
            options["fps"] = args.fps
        if args.camera.startswith("v4l2:"):
            options.update(width=args.width, height=args.height, fps=args.fps or 30.0)
        with open_camera(args.camera, **options) as source:
            intrinsics = load_calibration(args.calibration) if args.calibration else source.intrinsics
            if intrinsics is None:
                raise ConfigError(f"{args.camera} does not know its intrinsics: pass --calibration FILE")
            fps = args.fps or 1.0 / getattr(source, "period_s", 1.0 / 30)  # a recording's own rate
            frames = record_source(
                source, args.out, intrinsics=intrinsics, fps=fps, seconds=args.seconds, depth=args.depth
            )
        size = f"{intrinsics.width}x{intrinsics.height}"
    sys.stdout.write(
        f"racer record: {frames} frames {size}{' with depth' if args.depth else ''} -> {args.out}\n"
    )
    return 0
