"""Camera URIs: :func:`open_camera` turns ``v4l2:/dev/videoN``, ``v4l2:auto``, ``realsense`` or
``replay:PATH`` into an open frame source (docs/perception.md, "Cameras")."""

from __future__ import annotations

from onboard.camera.frames import FrameSource
from onboard.camera.realsense import RealSenseSource
from onboard.camera.replay import ReplaySource
from onboard.camera.v4l2 import V4L2Source
from onboard.errors import ConfigError


def open_camera(uri: str, **options) -> FrameSource:
    """Open a source by URI: ``v4l2:/dev/videoN``, ``v4l2:auto``, ``realsense`` or ``replay:PATH``.

    ``options`` go to the source's constructor (e.g. ``intrinsics``, ``fps``, ``width``, ``height``).
    Failures the user can fix at start-up (no such device, refused mode, no path) raise RacerError or
    ConfigError with one clear message.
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
