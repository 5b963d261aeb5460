"""offline/mujoco/motion.py: the physics as the Kobuki emulator's motion (wheels, pose, encoders, gyro)."""

from __future__ import annotations

import math

import pytest

from kobuki.kinematics import WHEELBASE_M
from offline.mujoco.motion import PhysicsMotion
from offline.mujoco.scene import TrackScene
from offline.world.track import build_track
from onboard.camera.intrinsics import D435_640X480

SETTLE_S, MEASURE_S, STEP_S = 1.0, 2.0, 0.02


@pytest.fixture
def motion():
    return PhysicsMotion(TrackScene(build_track("0x2"), D435_640X480))


def drive(motion, target, seconds):
    for _ in range(round(seconds / STEP_S)):
        motion.advance(target, STEP_S)


def test_a_commanded_speed_is_the_bodys_speed_and_the_encoders(motion):
    motion.x_m, motion.y_m, motion.theta_rad = 1.0, 2.0, 0.5
    assert (motion.x_m, motion.y_m) == (1.0, 2.0) and motion.theta_rad == pytest.approx(0.5)
    drive(motion, (0.3, 0.0), SETTLE_S)
    x0, y0, left0, right0 = motion.x_m, motion.y_m, motion.left_m, motion.right_m
    drive(motion, (0.3, 0.0), MEASURE_S)
    speed = math.hypot(motion.x_m - x0, motion.y_m - y0) / MEASURE_S
    assert speed == pytest.approx(0.3, abs=0.005) and motion.v_m_s == pytest.approx(0.3, abs=0.005)
    assert math.atan2(motion.y_m - y0, motion.x_m - x0) == pytest.approx(0.5, abs=0.01)  # straight ahead
    assert (motion.left_m - left0) / MEASURE_S == pytest.approx(0.3, abs=0.005)
    assert (motion.right_m - right0) / MEASURE_S == pytest.approx(0.3, abs=0.005)
    assert motion.wheel_speeds == pytest.approx((0.3, 0.3), abs=0.005)


@pytest.mark.parametrize("target", [(0.0, 1.0), (0.3, -0.5)])
def test_a_commanded_turn_gives_its_yaw_rate_on_the_gyro(motion, target):
    drive(motion, target, SETTLE_S)
    theta0, gyro0, left0, right0 = motion.theta_rad, motion.gyro_heading_rad, motion.left_m, motion.right_m
    drive(motion, target, MEASURE_S)
    yaw_rate = math.remainder(motion.theta_rad - theta0, math.tau) / MEASURE_S
    # Within 2 %: the wheels scrub sideways a little as the body turns about its centre.
    assert yaw_rate == pytest.approx(target[1], rel=0.02)
    assert motion.w_rad_s == pytest.approx(target[1], rel=0.02)
    assert math.remainder(motion.gyro_heading_rad - gyro0, math.tau) / MEASURE_S == pytest.approx(yaw_rate)
    wheels = ((motion.right_m - right0) - (motion.left_m - left0)) / MEASURE_S / WHEELBASE_M
    assert wheels == pytest.approx(target[1], rel=0.01)


def test_setting_the_pose_moves_neither_the_gyro_nor_the_encoders(motion):
    drive(motion, (0.2, 0.4), SETTLE_S)
    gyro, left, right = motion.gyro_heading_rad, motion.left_m, motion.right_m
    motion.x_m, motion.y_m, motion.theta_rad = -3.0, 4.0, -2.0
    assert (motion.gyro_heading_rad, motion.left_m, motion.right_m) == (gyro, left, right)
    assert (motion.v_m_s, motion.w_rad_s) == (0.0, 0.0)  # placed at rest

