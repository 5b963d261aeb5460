"""Camera URIs: :func:`open_camera` turns ``v4l2:/dev/videoN``, ``v4l2:auto``, ``realsense``,
``realsense:FILE`` (.db3 or .bag) or ``replay:PATH`` into an open frame source (docs/perception.md,
"Cameras")."""

from __future__ import annotations

import inspect

from onboard.camera.frames import FrameSource
from onboard.errors import ConfigError

CAMERAS = "v4l2:/dev/videoN, v4l2:auto, realsense, realsense:FILE.db3 or replay:PATH"


def open_camera(uri: str, *, realtime: bool = False, **options) -> FrameSource:
    """Open a source by URI (see :data:`CAMERAS`).

    ``realtime`` plays a recording (``replay:``, ``realsense:FILE``) at its own rate, as the daemon
    needs; False reads it frame by frame as fast as asked, as tools do (onboard/camera/replay.py). A
    live camera is always real time. ``options`` go to the source's constructor (e.g. ``intrinsics``,
    ``fps``, ``width``, ``exposure_ms``); an unknown one is a ConfigError naming the known ones.
    Failures the user can fix at start-up (no such device, refused mode, no path) raise RacerError or
    ConfigError with one clear message.
    """
    scheme, _, rest = uri.partition(":")
    if scheme == "v4l2":
        from onboard.camera.v4l2 import V4L2Source

        return _construct(V4L2Source, rest or "auto", **options)
    if scheme == "realsense" and not rest:
        from onboard.camera.realsense import RealSenseSource

        return _construct(RealSenseSource, **options)
    if scheme == "realsense":
        from onboard.camera.playback import PlaybackSource

        return _construct(PlaybackSource, rest, realtime=realtime, **options)
    if scheme == "replay":
        if not rest:
            raise ConfigError("replay needs a path: replay:DIR_OR_VIDEO")
        from onboard.camera.replay import ReplaySource

        return _construct(ReplaySource, rest, realtime=realtime, **options)
    if scheme == "sim":
        raise ConfigError(
            "the sim camera exists only in software in the loop (`racer sil`); to record rendered frames, "
            "render them to a folder and record replay:FOLDER"
        )
    raise ConfigError(f"unknown camera {uri!r}: use {CAMERAS}")


def _construct(source_class, *args, **options) -> FrameSource:
    """``source_class(*args, **options)``, an unknown option a ConfigError listing the known ones."""
    known = [
        name
        for name, p in inspect.signature(source_class).parameters.items()
        if p.kind == p.KEYWORD_ONLY and name != "clock"
    ]
    unknown = sorted(set(options) - set(known) - {"clock"})
    if unknown:
        raise ConfigError(
            f"camera.options: {', '.join(unknown)} unknown for {source_class.__name__} "
            f"(known: {', '.join(known)})"
        )
    return source_class(*args, **options)
