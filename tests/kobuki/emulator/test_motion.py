"""The emulated base's motion: exact arcs, with and without the acceleration limiter, without a pty."""

from __future__ import annotations

import math

import pytest

from kobuki.emulator.motion import RobotMotion
from kobuki.kinematics import WHEELBASE_M, AccelerationLimits


def test_without_limits_an_advance_follows_an_exact_arc():
    motion = RobotMotion(accel_limits=None)
    motion.advance((0.2, 0.5), math.pi)  # a quarter turn on a circle of radius 0.4 m
    assert (motion.x_m, motion.y_m, motion.theta_rad) == pytest.approx((0.4, 0.4, math.pi / 2))
    assert motion.gyro_heading_rad == pytest.approx(math.pi / 2)
    assert (motion.v_m_s, motion.w_rad_s) == (0.2, 0.5)
    half = 0.5 * WHEELBASE_M / 2
    assert (motion.left_m, motion.right_m) == pytest.approx(((0.2 - half) * math.pi, (0.2 + half) * math.pi))
    assert motion.wheel_speeds == pytest.approx((0.2 - half, 0.2 + half))


def test_a_straight_advance_moves_along_the_heading():
    motion = RobotMotion(accel_limits=AccelerationLimits())
    motion.theta_rad = math.pi / 2
    motion.advance((0.4, 0.0), 0.2)  # limited to 0.5 m/s^2: 0.1 m/s over 0.2 s
    assert (motion.x_m, motion.y_m) == pytest.approx((0.0, 0.02))
    assert motion.gyro_heading_rad == 0.0
