"""offline/sil/camera.py: the sim camera renders the world's true pose at 30 fps ticks, and fakes faults."""

from __future__ import annotations

import numpy as np
import pytest

from kobuki.emulator import KobukiEmulator
from offline.sil.camera import CAMERA_INTRINSICS, SimCamera
from offline.sil.world import CAMERA_FPS, World
from offline.world.track import build_track
from onboard.clocks import VirtualClock
from onboard.perception.detect import MarkerDetector


@pytest.fixture
def world():
    with KobukiEmulator(stepped=True) as emulator:
        yield World(build_track("0x8"), emulator, VirtualClock(), start="C")


def test_the_intrinsics_by_preset_name():
    d435, paper = CAMERA_INTRINSICS["d435"], CAMERA_INTRINSICS["paper"]
    assert (d435.width, d435.height) == (paper.width, paper.height) == (640, 480)
    # The paper's Gazebo camera sees 60 degrees across, the D435's colour stream less.
    assert paper.fx == pytest.approx(320 / np.tan(np.radians(30)))
    assert d435.fx > paper.fx


def test_a_frame_per_tick_as_a_read_only_grey_view(world):
    camera = SimCamera(world, CAMERA_INTRINSICS["d435"])
    frame = camera.latest()
    assert frame.image.shape == (480, 640, 3) and not frame.image.flags.writeable
    assert (frame.image[..., 0] == frame.image[..., 2]).all()
    assert MarkerDetector(CAMERA_INTRINSICS["d435"]).detect(frame.image)
    assert camera.latest() is frame  # the same tick: no second render
    world.clock.sleep_until(1.5 / CAMERA_FPS)
    later = camera.latest()
    assert later is not frame and later.seq == frame.seq + 1 and later.t == pytest.approx(1 / CAMERA_FPS)
    assert not camera.lost


def test_covered_and_frozen(world):
    camera = SimCamera(world, CAMERA_INTRINSICS["d435"])
    first = camera.latest()
    camera.frozen = True
    world.clock.sleep_until(3.5 / CAMERA_FPS)
    assert camera.latest() is first  # a hung driver: the old frame with its old timestamp
    camera.frozen, camera.covered = False, True
    dark = camera.latest()
    assert dark.seq == 3 and dark.image.max() < 30
    assert not MarkerDetector(CAMERA_INTRINSICS["d435"]).detect(dark.image)


def test_conditions_form_the_frames_and_ideal_leaves_them_as_rendered(world):
    from offline.world.conditions import CONDITIONS, IDEAL_SAMPLE

    intrinsics = CAMERA_INTRINSICS["d435"]
    plain = SimCamera(world, intrinsics).latest().image
    assert np.array_equal(SimCamera(world, intrinsics, conditions=IDEAL_SAMPLE).latest().image, plain)
    dim = CONDITIONS["dim"].draw(np.random.default_rng(0))
    first = SimCamera(world, intrinsics, conditions=dim, seed=1).latest().image
    assert not np.array_equal(first, plain)
    assert np.array_equal(SimCamera(world, intrinsics, conditions=dim, seed=1).latest().image, first)
    assert not np.array_equal(SimCamera(world, intrinsics, conditions=dim, seed=2).latest().image, first)
    assert MarkerDetector(intrinsics).detect(first)  # standing still, the markers still read
