"""How the emulated base moves: the commanded velocity, optionally through acceleration limits,
integrated as arcs.

The base's firmware takes each command at once; kobuki_core limits acceleration on the host, in its
driver, and so does the project's (kobuki/driver.py). The emulator limits only when asked to
(``accel_limits``), for a host that does not, with the same function (kobuki.kinematics
limit_acceleration).

:class:`RobotMotion` holds the emulated base's ground truth (pose, gyro heading, distance rolled by
each wheel, actual velocity) and advances it by exact differential-drive arcs. The emulator
(:mod:`kobuki.emulator.virtual_base`) turns this state into encoder ticks, PWM, currents and gyro
readings.
"""

from __future__ import annotations

import math

from kobuki.kinematics import AccelerationLimits, limit_acceleration, wheel_speeds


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
            v, w = limit_acceleration((self.v_m_s, self.w_rad_s), target, dt_s, self.accel_limits)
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
