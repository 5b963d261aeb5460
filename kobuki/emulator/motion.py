"""How the emulated base moves: the commanded velocity through acceleration limits, integrated as arcs.

:class:`AccelerationLimits` is the limiter between the command and the wheels (kobuki_core's defaults);
:class:`RobotMotion` holds the emulated base's ground truth (pose, gyro heading, distance rolled by each
wheel, actual velocity) and advances it by exact differential-drive arcs. The emulator
(:mod:`kobuki.emulator.virtual_base`) turns this state into encoder ticks, PWM, currents and gyro readings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from kobuki.kinematics import wheel_speeds


@dataclass(frozen=True)
class AccelerationLimits:
    """kobuki_core's default limiter: raising a velocity uses the accel limit, lowering it the decel."""

    linear_accel_m_s2: float = 0.5
    linear_decel_m_s2: float = 0.6
    angular_accel_rad_s2: float = 3.5
    angular_decel_rad_s2: float = 4.2

    def limit(
        self, velocity: tuple[float, float], target: tuple[float, float], dt_s: float
    ) -> tuple[float, float]:
        """The (v m/s, w rad/s) reached from ``velocity`` toward ``target`` in dt_s."""
        v = _approach(velocity[0], target[0], self.linear_accel_m_s2 * dt_s, self.linear_decel_m_s2 * dt_s)
        w = _approach(
            velocity[1], target[1], self.angular_accel_rad_s2 * dt_s, self.angular_decel_rad_s2 * dt_s
        )
        return v, w


def _approach(current: float, target: float, rise: float, fall: float) -> float:
    """Move current toward target by at most +rise or -fall."""
    return min(target, current + rise) if target > current else max(target, current - fall)


class RobotMotion:
    """The emulated base's ground truth, advanced toward a target velocity by :meth:`advance`.

    With ``accel_limits`` None the wheels take the target velocity at once."""

    def __init__(self, accel_limits: AccelerationLimits | None) -> None:
        self.accel_limits = accel_limits
        self.v_m_s = self.w_rad_s = 0.0
        self.x_m = self.y_m = self.theta_rad = 0.0
        self.gyro_heading_rad = 0.0  # the gyro's own heading since power-on (not moved by a set pose)
        self.left_m = self.right_m = 0.0  # distance each wheel has rolled, for the encoders

    @property
    def wheel_speeds(self) -> tuple[float, float]:
        """(left, right) wheel speeds in m/s at the actual velocity."""
        return wheel_speeds(self.v_m_s, self.w_rad_s)

    def advance(self, target: tuple[float, float], dt_s: float) -> None:
        """Move for dt_s toward the target (v m/s, w rad/s), on an exact arc of radius v / w."""
        if self.accel_limits is None:
            v, w = target
        else:
            v, w = self.accel_limits.limit((self.v_m_s, self.w_rad_s), target, dt_s)
        theta = self.theta_rad
        if abs(w) > 1e-9:
            self.x_m += v / w * (math.sin(theta + w * dt_s) - math.sin(theta))
            self.y_m -= v / w * (math.cos(theta + w * dt_s) - math.cos(theta))
        else:
            self.x_m += v * math.cos(theta) * dt_s
            self.y_m += v * math.sin(theta) * dt_s
        self.theta_rad = math.remainder(theta + w * dt_s, math.tau)
        self.gyro_heading_rad = math.remainder(self.gyro_heading_rad + w * dt_s, math.tau)
        left_m_s, right_m_s = wheel_speeds(v, w)
        self.left_m += left_m_s * dt_s
        self.right_m += right_m_s * dt_s
        self.v_m_s, self.w_rad_s = v, w
