"""Kobuki differential-drive kinematics and wheel odometry, as kobuki_core computes them.

The base takes a (speed mm/s, radius mm) command rather than (v, w): radius 0 drives straight at
``speed``, radius 1 turns on the spot with ``speed`` the wheel speed (positive counter-clockwise), and
otherwise ``speed`` is the speed of the wheel on the outside of the turn (its sign follows v), with the
turn centre ``radius`` mm to the left (radius > 0) or right (radius < 0).

:func:`limit_acceleration` is kobuki_core's acceleration limiter (acceleration_limiter.hpp), which
its driver applies on the host to every command it streams; the base's firmware takes each command at
once. The project's driver, the Kobuki emulator (optionally) and the simulator call this one function.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

WHEELBASE_M = 0.23
WHEEL_RADIUS_M = 0.035
TICKS_PER_M = 11724.41658
RAD_PER_TICK = 0.002436916871363930  # wheel rotation per encoder tick
EPSILON = 1e-4  # below this |v| (m/s) or |w| (rad/s) counts as zero, as kobuki_core

INT16_MIN, INT16_MAX = -32768, 32767


def _int16(value: float) -> int:
    """Clamp to int16, then truncate toward zero (C++'s static_cast<short>)."""
    if value > INT16_MAX:
        return INT16_MAX
    if value < INT16_MIN:
        return INT16_MIN
    return int(value)


def velocity_to_speed_radius(v_m_s: float, w_rad_s: float) -> tuple[int, int]:
    """(v m/s, w rad/s) -> the base command (speed mm/s, radius mm), exactly as kobuki_core."""
    half_wheelbase_mm = 1000.0 * WHEELBASE_M / 2.0
    if abs(w_rad_s) < EPSILON:
        return _int16(1000.0 * v_m_s), 0
    radius_mm = 1000.0 * v_m_s / w_rad_s
    if abs(v_m_s) < EPSILON or abs(radius_mm) <= 1.0:
        return _int16(half_wheelbase_mm * w_rad_s), 1
    if radius_mm > 0.0:
        speed_mm_s = (radius_mm + half_wheelbase_mm) * w_rad_s
    else:
        speed_mm_s = (radius_mm - half_wheelbase_mm) * w_rad_s
    return _int16(speed_mm_s), _int16(radius_mm)


def speed_radius_to_velocity(speed_mm_s: int, radius_mm: int) -> tuple[float, float]:
    """The base command (speed mm/s, radius mm) -> (v m/s, w rad/s) of the robot's centre."""
    half_wheelbase_m = WHEELBASE_M / 2.0
    speed_m_s = speed_mm_s / 1000.0
    if radius_mm == 0:
        return speed_m_s, 0.0
    if abs(radius_mm) == 1:
        return 0.0, speed_m_s / half_wheelbase_m * (1 if radius_mm > 0 else -1)
    radius_m = radius_mm / 1000.0
    outer_offset_m = half_wheelbase_m if radius_m > 0 else -half_wheelbase_m
    w_rad_s = speed_m_s / (radius_m + outer_offset_m)
    return w_rad_s * radius_m, w_rad_s


def wheel_speeds(v_m_s: float, w_rad_s: float) -> tuple[float, float]:
    """(v m/s, w rad/s) of the robot's centre -> (left, right) wheel speeds in m/s."""
    return v_m_s - w_rad_s * WHEELBASE_M / 2, v_m_s + w_rad_s * WHEELBASE_M / 2


def speed_radius_to_wheel_speeds(speed_mm_s: int, radius_mm: int) -> tuple[float, float]:
    """The base command (speed mm/s, radius mm) -> (left, right) wheel speeds in m/s."""
    return wheel_speeds(*speed_radius_to_velocity(speed_mm_s, radius_mm))


@dataclass(frozen=True)
class AccelerationLimits:
    """kobuki_core's default limits (acceleration_limiter.hpp; kobuki.cpp passes only the on/off flag):
    a rising velocity (v or w growing, whatever its sign) may grow at most at the accel limit, a falling
    one fall at most at the decel limit (1.2 times the accel)."""

    linear_accel_m_s2: float = 0.5
    linear_decel_m_s2: float = 0.6
    angular_accel_rad_s2: float = 3.5
    angular_decel_rad_s2: float = 4.2


KOBUKI_CORE_LIMITS = AccelerationLimits()


def limit_acceleration(last, target, dt_s, limits: AccelerationLimits = KOBUKI_CORE_LIMITS):
    """The (v m/s, w rad/s) to command dt_s after ``last`` was commanded, on the way to ``target``.

    As kobuki_core: each of v and w moves toward its target by at most accel * dt_s up or decel * dt_s
    down, independently (the turn radius is not kept). ``last`` and ``target`` are (v, w) pairs of
    floats, or of numpy arrays (one element per robot; kobuki/ itself needs no numpy)."""
    (last_v, last_w), (target_v, target_w) = last, target
    v = _toward(last_v, target_v, limits.linear_decel_m_s2 * dt_s, limits.linear_accel_m_s2 * dt_s)
    w = _toward(last_w, target_w, limits.angular_decel_rad_s2 * dt_s, limits.angular_accel_rad_s2 * dt_s)
    return v, w


def _toward(last, target, fall, rise):
    """kobuki_core's rule for one of v, w: the target itself when within reach, else the reachable end."""
    if getattr(target, "ndim", 0) > 0:  # numpy arrays, one element per robot
        change = target - last
        limited = target.copy()
        up, down = change > rise, change < -fall
        limited[up] = (last + rise)[up]
        limited[down] = (last - fall)[down]
        return limited
    if target - last > rise:
        return last + rise
    if target - last < -fall:
        return last - fall
    return target


def tick_difference(current: int, last: int) -> int:
    """Signed change of a 16-bit counter that may have wrapped: -32768..32767."""
    return ((current - last + 0x8000) & 0xFFFF) - 0x8000


class OdometryState(NamedTuple):
    x_m: float
    y_m: float
    theta_rad: float
    v_m_s: float
    w_rad_s: float


class Odometry:
    """Pose (x, y, theta) and velocities from the 16-bit wheel encoders and the 16-bit ms timestamp.

    Each update moves the pose by ds along the current heading, then turns it by dtheta (kobuki_core's
    pose composition). The first sample, and the first after :meth:`rebase`, only sets the baseline.
    """

    def __init__(self) -> None:
        self.x_m = 0.0
        self.y_m = 0.0
        self.theta_rad = 0.0
        self.v_m_s = 0.0
        self.w_rad_s = 0.0
        self._last: tuple[int, int, int] | None = None

    def rebase(self) -> None:
        """Keep the pose; take the next sample as the new baseline (e.g. after a reconnect)."""
        self._last = None
        self.v_m_s = self.w_rad_s = 0.0

    @property
    def state(self) -> OdometryState:
        return OdometryState(self.x_m, self.y_m, self.theta_rad, self.v_m_s, self.w_rad_s)

    def update(self, left_encoder: int, right_encoder: int, timestamp_ms: int) -> None:
        if self._last is None:
            self._last = (left_encoder, right_encoder, timestamp_ms)
            return
        last_left, last_right, last_ms = self._last
        self._last = (left_encoder, right_encoder, timestamp_ms)
        wheel_m_per_tick = RAD_PER_TICK * WHEEL_RADIUS_M
        dl = tick_difference(left_encoder, last_left) * wheel_m_per_tick
        dr = tick_difference(right_encoder, last_right) * wheel_m_per_tick
        ds = (dl + dr) / 2.0
        dtheta = (dr - dl) / WHEELBASE_M
        self.x_m += ds * math.cos(self.theta_rad)
        self.y_m += ds * math.sin(self.theta_rad)
        self.theta_rad = math.remainder(self.theta_rad + dtheta, math.tau)
        dt_s = ((timestamp_ms - last_ms) & 0xFFFF) / 1000.0
        if dt_s > 0.0:
            self.v_m_s = ds / dt_s
            self.w_rad_s = dtheta / dt_s
