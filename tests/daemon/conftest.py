"""Real parts for the daemon's tests: rendered camera frames, the Kobuki emulator on a pty, the driver.

Frames are rendered by offline/render.py from poses on the paper's straight segment and detected by
the real MarkerDetector; the Kobuki is the emulator streaming feedback in real time on a pseudo-
terminal, talked to by the real KobukiDriver.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))  # for `import daemon_rig`

from daemon_rig import SCENE_POSES  # noqa: E402

from onboard.camera import D435_640X480  # noqa: E402


@pytest.fixture(scope="session")
def track():
    from offline.track import build_track

    return build_track("straight")


@pytest.fixture(scope="session")
def scenes(track):
    """Rendered 640x480 BGR frames by scene name (see SCENE_POSES)."""
    from offline.render import TrackRenderer

    renderers = {
        "normal": TrackRenderer(track, D435_640X480),
        "low": TrackRenderer(track, D435_640X480, camera_height_units=0.1),
    }
    return {name: renderers[kind].render(pose(track)) for name, (kind, pose) in SCENE_POSES.items()}


@pytest.fixture(scope="session")
def detector():
    from onboard.detect import MarkerDetector

    return MarkerDetector(D435_640X480)


@pytest.fixture
def emulator():
    from kobuki.emulator import KobukiEmulator

    emu = KobukiEmulator()
    emu.start()
    yield emu
    emu.close()


@pytest.fixture
def driver(emulator):
    from kobuki.driver import KobukiDriver

    drv = KobukiDriver(emulator.path)
    drv.open()
    yield drv
    drv.close()
