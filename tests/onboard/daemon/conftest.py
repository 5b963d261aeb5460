"""Real parts for the daemon's tests: rendered camera frames, the Kobuki emulator on a pty, the driver.

Frames are rendered by offline/world/render.py from poses on the paper's straight segment and detected by
the real MarkerDetector; the Kobuki is the emulator streaming feedback in real time on a pseudo-
terminal, talked to by the real KobukiDriver.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))  # for `import daemon_rig`

from daemon_rig import SCENE_POSES  # noqa: E402

from onboard.camera.intrinsics import D435_640X480  # noqa: E402


@pytest.fixture(scope="session")
def track():
    from offline.world.track import build_track

    return build_track("straight")


@pytest.fixture(scope="session")
def scenes(track):
    """Rendered 640x480 BGR frames by scene name (see SCENE_POSES), and "resized": the start-line
    frame at 848x480, another of the D435's modes, which the 640x480 calibration does not fit."""
    import cv2

    from offline.world.render import TrackRenderer
    from offline.world.track import build_track

    oval = build_track("oval-acw")
    renderers = {
        "normal": (track, TrackRenderer(track, D435_640X480)),
        "low": (track, TrackRenderer(track, D435_640X480, camera_height_units=0.1)),
        "oval": (oval, TrackRenderer(oval, D435_640X480)),
    }
    frames = {}
    for name, (kind, pose) in SCENE_POSES.items():
        scene_track, renderer = renderers[kind]
        frames[name] = renderer.render(pose(scene_track))
    frames["resized"] = cv2.resize(frames["pair"], (848, 480), interpolation=cv2.INTER_AREA)
    return frames


@pytest.fixture(scope="session")
def detector():
    from onboard.perception.detect import MarkerDetector

    return MarkerDetector(D435_640X480)


@pytest.fixture
def driver(emulator):
    from kobuki.driver import KobukiDriver

    drv = KobukiDriver(emulator.path, acceleration_limits=None)  # each command as the daemon gave it
    drv.open()
    yield drv
    drv.close()
