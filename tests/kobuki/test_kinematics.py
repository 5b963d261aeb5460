"""Kinematics as kobuki_core, its inverse for the emulator, kobuki_core's acceleration limiter, and
odometry across encoder wraparound."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kobuki import kinematics as k


@pytest.mark.parametrize(
    "v, w, command",
    [
        (0.2, 0.5, (257, 400)),  # R 400 mm, speed (400 + 115) * 0.5 = 257.5, truncated
        (-0.2, 0.5, (-257, -400)),
        (0.2, -0.5, (257, -400)),
        (-0.2, -0.5, (-257, 400)),
        (0.1, 0.0, (100, 0)),
        (-0.3, 0.00009, (-300, 0)),  # |w| < 1e-4: straight
        (0.0, 1.0, (115, 1)),  # pure rotation: speed = 1000 * 0.23 * w / 2
        (0.0, -1.0, (-115, 1)),
        (0.0005, 1.0, (115, 1)),  # |R| = 0.5 mm <= 1: pure rotation
        (0.00005, 0.3, (34, 1)),  # |v| < 1e-4: pure rotation
        (40.0, 0.0, (32767, 0)),  # clamped to int16
        (-40.0, 0.0, (-32768, 0)),
        (0.1, 0.00011, (100, 32767)),  # R ~ 909 m: the radius clamps
        (0.0, 300.0, (32767, 1)),
    ],
)
def test_velocity_to_speed_radius_cases(v, w, command):
    assert k.velocity_to_speed_radius(v, w) == command


@given(st.floats(-0.7, 0.7), st.floats(-3.2, 3.2))
@settings(max_examples=300, deadline=None)
def test_inverse_recovers_the_wheel_speeds(v, w):
    speed, radius = k.velocity_to_speed_radius(v, w)
    left, right = k.speed_radius_to_wheel_speeds(speed, radius)
    if radius == 1:  # pure rotation: the wheels turn opposite at the command's speed
        assert right == pytest.approx(-left) and right == pytest.approx(speed / 1000)
        return
    if abs(w) >= k.EPSILON and not 50 <= abs(radius) < 32767:
        return  # truncating a small radius, or clamping a huge one, changes the turn (as on the base)
    half = k.WHEELBASE_M / 2
    # Truncation to whole mm/s and mm: 1 mm/s of speed plus ~1 mm of radius out of >= 50 mm.
    tolerance = 0.002 + 0.02 * (abs(v) + abs(w) * half)
    assert left == pytest.approx(v - w * half, abs=tolerance)
    assert right == pytest.approx(v + w * half, abs=tolerance)


def test_inverse_cases():
    assert k.speed_radius_to_velocity(257, 400) == pytest.approx((257 / 515 * 0.4, 257 / 515))
    assert k.speed_radius_to_velocity(-100, 0) == (-0.1, 0.0)
    assert k.speed_radius_to_velocity(115, 1) == pytest.approx((0.0, 1.0))
    assert k.speed_radius_to_wheel_speeds(115, 1) == pytest.approx((-0.115, 0.115))
    assert k.speed_radius_to_wheel_speeds(257, -400) == pytest.approx((0.257, 0.257 * 285 / 515))


def test_tick_difference_wraps():
    assert k.tick_difference(5, 65530) == 11
    assert k.tick_difference(65530, 5) == -11
    assert k.tick_difference(100, 100) == 0
    assert k.tick_difference(32767, 0) == 32767
    assert k.tick_difference(32768, 0) == -32768


def test_odometry_straight_across_the_wrap():
    odometry = k.Odometry()
    odometry.update(65000, 65000, 65500)  # baseline only
    assert odometry.state == (0.0, 0.0, 0.0, 0.0, 0.0)
    odometry.update(464, 464, 64)  # +1000 ticks each, 100 ms later (timestamp wrapped too)
    x, y, theta, v, w = odometry.state
    assert x == pytest.approx(1000 / k.TICKS_PER_M, rel=1e-6)
    assert y == 0.0 and theta == 0.0
    assert v == pytest.approx(x / 0.1) and w == 0.0
    odometry.update(63000, 63000, 164)  # backwards through zero: -3000 ticks
    assert odometry.x_m == pytest.approx(-2000 / k.TICKS_PER_M, rel=1e-6)
    assert odometry.v_m_s < 0


def test_odometry_turns_on_the_spot_and_along_an_arc():
    odometry = k.Odometry()
    odometry.update(0, 0, 0)
    quarter_turn_ticks = round((math.pi / 2) * (k.WHEELBASE_M / 2) * k.TICKS_PER_M)
    odometry.update((-quarter_turn_ticks) & 0xFFFF, quarter_turn_ticks, 1000)
    assert odometry.theta_rad == pytest.approx(math.pi / 2, abs=1e-4)
    assert odometry.x_m == pytest.approx(0.0) and odometry.y_m == pytest.approx(0.0)
    assert odometry.w_rad_s == pytest.approx(math.pi / 2, abs=1e-4)
    # Now drive 0.5 m "forward" (which is +y) in small steps.
    ticks = 0
    for ms in range(1020, 2020, 20):
        ticks += 117  # ~1 cm
        odometry.update((ticks - quarter_turn_ticks) & 0xFFFF, (ticks + quarter_turn_ticks) & 0xFFFF, ms)
    assert odometry.x_m == pytest.approx(0.0, abs=1e-3)
    assert odometry.y_m == pytest.approx(ticks / k.TICKS_PER_M, rel=1e-3)


def test_rebase_keeps_the_pose():
    odometry = k.Odometry()
    odometry.update(0, 0, 0)
    odometry.update(1000, 1000, 20)
    x = odometry.x_m
    odometry.rebase()
    odometry.update(40000, 40000, 40)  # a jump after a reconnect is a baseline, not motion
    assert odometry.x_m == x
    odometry.update(41000, 41000, 60)
    assert odometry.x_m == pytest.approx(2 * x)


def ramp(target, seconds: float, dt_s: float = 0.02, start=(0.0, 0.0)):
    """kobuki_core's driver: the limiter run every dt_s (one feedback packet) toward a fixed target."""
    command, t, history = start, 0.0, []
    while t < seconds - 1e-9:
        command = k.limit_acceleration(command, target, dt_s)
        t += dt_s
        history.append((t, *command))
    return history


def test_the_limiter_from_rest_to_the_paper_speed_takes_0_85_s():
    # kobuki_core's defaults: 0.5 m/s^2 up, so 0.425 m/s (the paper's full speed) is reached in 0.85 s.
    history = ramp((0.425, 0.0), 1.2)
    reached = next(t for t, v, _ in history if v == 0.425)
    assert reached == pytest.approx(0.85, abs=0.02 + 1e-9)
    assert history[0][1] == pytest.approx(0.01)  # 0.5 m/s^2 over one 20 ms packet
    assert all(v <= 0.425 for _, v, _ in history)  # the target itself, never passed


def test_the_limiter_brakes_at_0_6_and_turns_at_3_5_and_4_2():
    braking = ramp((0.0, 0.0), 1.0, start=(0.425, 0.0))
    assert braking[9][1] == pytest.approx(0.425 - 0.6 * 0.2)  # after 10 packets
    assert next(t for t, v, _ in braking if v == 0.0) == pytest.approx(0.425 / 0.6, abs=0.02 + 1e-9)
    turning = ramp((0.0, 2.0), 0.2)
    assert turning[-1][2] == pytest.approx(3.5 * 0.2)
    unturning = ramp((0.0, 0.0), 0.2, start=(0.0, 2.0))
    assert unturning[-1][2] == pytest.approx(2.0 - 4.2 * 0.2)


def test_the_limiter_is_signed_as_kobuki_core():
    # A growing value uses the accel limit whatever its sign: reversing from rest ramps at -0.6 (the
    # value falls), leaving reverse toward zero at +0.5 (it rises).
    assert k.limit_acceleration((0.0, 0.0), (-0.4, -2.0), 0.1) == pytest.approx((-0.06, -0.42))
    assert k.limit_acceleration((-0.4, -2.0), (0.0, 0.0), 0.1) == pytest.approx((-0.35, -1.65))
    assert k.limit_acceleration((0.1, 0.0), (0.12, 0.1), 1.0) == (0.12, 0.1)  # reached exactly


def test_the_limiter_on_arrays_matches_it_on_floats():
    rng = np.random.default_rng(0)
    last_v, last_w, target_v, target_w = rng.uniform(-1, 1, (4, 64))
    v, w = k.limit_acceleration((last_v, last_w), (target_v, target_w), 0.2)
    for i in range(64):
        assert (v[i], w[i]) == k.limit_acceleration((last_v[i], last_w[i]), (target_v[i], target_w[i]), 0.2)
