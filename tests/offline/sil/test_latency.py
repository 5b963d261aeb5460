"""The software in the loop's latency: a tick's frame shows the pose the latency before the tick,
stamped at capture; the true pose (path, crash rule) is the same as without latency."""

from __future__ import annotations

import os

import pytest

from kobuki import protocol as p
from kobuki.emulator import KobukiEmulator
from offline.sil.camera import CAMERA_INTRINSICS, SimCamera
from offline.sil.world import CAMERA_FPS, World
from offline.world.track import build_track
from onboard import contract as C
from onboard.clocks import VirtualClock


def drive_straight(latency_s: float):
    """A world whose base is commanded 0.2 m/s straight, advanced to the 15th camera tick."""
    with KobukiEmulator(stepped=True) as emulator:
        world = World(build_track("0x8"), emulator, VirtualClock(), start="C", latency_s=latency_s)
        host = os.open(emulator.path, os.O_RDWR | os.O_NOCTTY)
        try:
            os.write(host, p.encode(p.BaseControl(200, 0)))
            world.advance_to(0.0)  # the base reads the command
            world.advance_to(15 / CAMERA_FPS)
            camera = SimCamera(world, CAMERA_INTRINSICS["d435"])
            frame = camera.latest()
            return world.pose_units(), world.tick_pose, world.tick_velocity, frame
        finally:
            os.close(host)


def test_latency_shows_an_older_pose_and_stamps_the_frame_at_capture():
    now, seen, velocity, frame = drive_straight(0.0)
    late_now, late_seen, late_velocity, late_frame = drive_straight(0.1)
    assert late_now == pytest.approx(now)  # the robot is where it is, latency or not
    assert seen == pytest.approx(now)  # no latency: the frame of tick 15 shows the pose at tick 15
    assert now[0] - late_seen[0] == pytest.approx(0.2 * 0.1 / C.UNIT_LENGTH_M, rel=1e-6)
    assert velocity == late_velocity == pytest.approx((0.2, 0.0))
    assert frame.seq == late_frame.seq == 15
    assert frame.t == pytest.approx(15 / CAMERA_FPS)
    assert late_frame.t == pytest.approx(15 / CAMERA_FPS - 0.1)
