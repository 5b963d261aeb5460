"""The Kobuki emulator's motion taken from MuJoCo's physics: the robot's true pose is the body's.

:class:`PhysicsMotion` has the interface of kobuki/emulator/motion.py RobotMotion, the emulator's
ground truth (``advance(target, dt_s)``; pose, velocity, wheel distances, gyro heading), so the
emulator (``KobukiEmulator(motion=...)``) streams encoders, wheel speeds and gyro readings from the
simulated wheels and body, and the software in the loop's World reads the body's pose through it.
The commanded (v, w) becomes the two wheels' speeds (kobuki/kinematics.py wheel_speeds), which the
wheels' velocity actuators servo to within their torque limit; the physics steps in TIMESTEP_S steps
and carries a step's remainder over to the next advance (the pose lags the emulator's clock by less
than one step). Poses here are metres and rad, the emulator's units.
"""

from __future__ import annotations

import math

import numpy as np

from kobuki.kinematics import WHEEL_RADIUS_M, wheel_speeds
from offline.mujoco.scene import TrackScene

SAME_STEP_S = 1e-9  # a remainder this close to a whole step is that step


def yaw_of(quat) -> float:
    """The heading (rad) of a (w, x, y, z) quaternion, about the world's z axis."""
    w, x, y, z = quat
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class PhysicsMotion:
    """The emulated base's ground truth, advanced by MuJoCo (module docstring)."""

    accel_limits = None  # the base takes each command at once; the driver limits (kobuki/driver.py)

    def __init__(self, scene: TrackScene):
        mujoco, model = scene.mujoco, scene.model
        self.scene = scene
        self._mujoco = mujoco
        base = model.joint("base")
        self._qpos = int(model.jnt_qposadr[base.id])  # x y z, then the quaternion w x y z
        self._qvel = int(model.jnt_dofadr[base.id])  # linear (world axes), then angular (body axes)
        wheels = [model.joint(f"{side}_wheel").id for side in ("left", "right")]
        self._wheel_qpos = model.jnt_qposadr[wheels]
        self._wheel_qvel = model.jnt_dofadr[wheels]
        self._actuators = [model.actuator(f"{side}_wheel").id for side in ("left", "right")]
        self._remainder_s = 0.0
        self.gyro_heading_rad = 0.0  # the gyro's own heading since power-on (not moved by a set pose)

    # the pose: the body's, as the emulator reads and sets it
    @property
    def x_m(self) -> float:
        return float(self.scene.data.qpos[self._qpos])

    @x_m.setter
    def x_m(self, value: float) -> None:
        self._place(0, value)

    @property
    def y_m(self) -> float:
        return float(self.scene.data.qpos[self._qpos + 1])

    @y_m.setter
    def y_m(self, value: float) -> None:
        self._place(1, value)

    @property
    def theta_rad(self) -> float:
        return yaw_of(self.scene.data.qpos[self._qpos + 3 : self._qpos + 7])

    @theta_rad.setter
    def theta_rad(self, value: float) -> None:
        quat = (math.cos(value / 2), 0.0, 0.0, math.sin(value / 2))
        self.scene.data.qpos[self._qpos + 3 : self._qpos + 7] = quat
        self._place(2, 0.0)

    def _place(self, axis: int, value: float) -> None:
        """Set one pose coordinate (x, y; or the height when the yaw is set), the body at rest."""
        data = self.scene.data
        data.qpos[self._qpos + axis] = value
        data.qvel[self._qvel : self._qvel + 6] = 0.0
        self._mujoco.mj_forward(self.scene.model, data)

    # what the emulator streams
    @property
    def v_m_s(self) -> float:
        """Forward speed of the body, m/s."""
        vx, vy = self.scene.data.qvel[self._qvel : self._qvel + 2]
        theta = self.theta_rad
        return float(vx * math.cos(theta) + vy * math.sin(theta))

    @property
    def w_rad_s(self) -> float:
        """Yaw rate of the body, rad/s."""
        return float(self.scene.data.qvel[self._qvel + 5])

    @property
    def left_m(self) -> float:
        return float(self.scene.data.qpos[self._wheel_qpos[0]] * WHEEL_RADIUS_M)

    @property
    def right_m(self) -> float:
        return float(self.scene.data.qpos[self._wheel_qpos[1]] * WHEEL_RADIUS_M)

    @property
    def wheel_speeds(self) -> tuple[float, float]:
        """(left, right) rim speeds of the simulated wheels, m/s."""
        left, right = self.scene.data.qvel[self._wheel_qvel] * WHEEL_RADIUS_M
        return float(left), float(right)

    def advance(self, target: tuple[float, float], dt_s: float) -> None:
        """Drive the wheels at the speeds of ``target`` (v m/s, w rad/s) for dt_s of physics."""
        model, data = self.scene.model, self.scene.data
        data.ctrl[self._actuators] = np.asarray(wheel_speeds(*target)) / WHEEL_RADIUS_M
        steps = math.floor((self._remainder_s + dt_s) / model.opt.timestep + SAME_STEP_S)
        self._remainder_s += dt_s - steps * model.opt.timestep
        before = self.theta_rad
        if steps > 0:
            self._mujoco.mj_step(model, data, nstep=steps)
        turned = math.remainder(self.theta_rad - before, math.tau)
        self.gyro_heading_rad = math.remainder(self.gyro_heading_rad + turned, math.tau)

