"""The simulated robots' motion under a world's conditions (offline/world/conditions.py): kobuki_core's
acceleration limiter between the policy's command and the wheels, and the capture latency.

Under ``ideal`` conditions BatchSim (offline/world/sim.py) moves its robots as a unicycle at the
constant forward speed, the command taking effect at once, and observes the pose it moved to. Under
any other it moves them through :class:`Dynamics`:

- the limiter (when the conditions' ``acceleration_limits``): each step the commanded (v, w) - v the
  training speed LINEAR_SPEED_UNITS_S, w the action - goes through kobuki.kinematics
  limit_acceleration over the step (0.2 s) from the velocity the robot had, as the Kobuki driver
  ramps it at 50 Hz; the robot moves at the mean of the two, the ramp being linear within a step.
  Each episode starts from rest, so the first 0.85 s are the climb to full speed;
- latency: the frame a command is computed from shows the pose ``latency`` before the command lands
  (capture at mid-exposure to the command at the base, docs/conditions.md). The step's motion is a
  closed-form arc from its start pose, evaluated twice: for the whole step (the true pose: progress and
  the crash rule) and for step - latency (the capture pose: what the camera sees, and so the
  observation the next command is computed from). Latencies are clipped to one step (0.2 s; the
  conditions draw at most 0.12 s).

Each robot draws its own ConditionSample per episode from the simulator's generator.
"""

from __future__ import annotations

import numpy as np

from kobuki.kinematics import limit_acceleration
from offline.world.conditions import IDEAL_SAMPLE, Conditions, ConditionSample
from offline.world.conditions import conditions as named
from offline.world.rules import STEP_S
from onboard import contract as C

FULL_SPEED_M_S = C.LINEAR_SPEED_UNITS_S * C.UNIT_LENGTH_M


def arc(pose: np.ndarray, v_units_s, w_rad_s, dt_s) -> np.ndarray:
    """The unicycle's poses (N, 3) after dt_s at (v, w) from pose, integrated at the mid heading (the
    simulator's own rule, exact enough at 0.08 rad per step). Arguments broadcast per robot."""
    mid_yaw = pose[:, 2] + 0.5 * w_rad_s * dt_s
    out = np.empty_like(pose)
    out[:, 0] = pose[:, 0] + v_units_s * dt_s * np.cos(mid_yaw)
    out[:, 1] = pose[:, 1] + v_units_s * dt_s * np.sin(mid_yaw)
    out[:, 2] = np.mod(pose[:, 2] + w_rad_s * dt_s + np.pi, 2 * np.pi) - np.pi
    return out


class Dynamics:
    """Per-robot velocity through the limiter, latency and this episode's ConditionSample."""

    @staticmethod
    def of(conditions: str | Conditions, num_envs: int) -> Dynamics | None:
        """The dynamics of the named (or given) conditions; None for the ideal world (a fixed ideal
        sample), which the simulator moves and sees as without conditions."""
        conditions = named(conditions) if isinstance(conditions, str) else conditions
        if conditions.fixed() and conditions.draw(np.random.default_rng(0)).is_ideal:
            return None
        return Dynamics(conditions, num_envs)

    def __init__(self, conditions: Conditions, num_envs: int):
        self.conditions = conditions
        n = num_envs
        self.samples: list[ConditionSample] = [IDEAL_SAMPLE] * n
        self.v_m_s = np.zeros(n)  # the velocity the limiter let through last step
        self.w_rad_s = np.zeros(n)
        self.latency_s = np.zeros(n)
        self.capture_pose = np.zeros((n, 3))  # where each camera was when its newest frame was taken

    def start_episodes(self, rows: np.ndarray, pose: np.ndarray, rng: np.random.Generator) -> None:
        """New episodes for robots rows (already at their starts): a fresh sample each, at rest."""
        for row in rows:
            sample = self.conditions.draw(rng)
            self.samples[row] = sample
            self.latency_s[row] = min(sample.latency_s, STEP_S)
        self.v_m_s[rows] = 0.0
        self.w_rad_s[rows] = 0.0
        self.capture_pose[rows] = pose[rows]

    def move(self, pose: np.ndarray, w_rad_s: np.ndarray, moving: np.ndarray | None = None) -> None:
        """One step: pose (N, 3) becomes the true pose in place, capture_pose the pose latency earlier.
        Robots not ``moving`` (finished, standing still) are commanded zero."""
        target_v = np.full(len(pose), FULL_SPEED_M_S)
        target_w = np.asarray(w_rad_s, dtype=np.float64)
        if moving is not None:
            target_v, target_w = np.where(moving, target_v, 0.0), np.where(moving, target_w, 0.0)
        if self.conditions.acceleration_limits:
            v, w = limit_acceleration((self.v_m_s, self.w_rad_s), (target_v, target_w), STEP_S)
            v_mean, w_mean = 0.5 * (self.v_m_s + v), 0.5 * (self.w_rad_s + w)
        else:
            v = v_mean = target_v
            w = w_mean = target_w
        self.v_m_s, self.w_rad_s = v, w
        v_units_s = v_mean / C.UNIT_LENGTH_M
        self.capture_pose[:] = arc(pose, v_units_s, w_mean, STEP_S - self.latency_s)
        pose[:] = arc(pose, v_units_s, w_mean, STEP_S)


def true_distance2(markers, pose: np.ndarray) -> np.ndarray:
    """Squared distances (K, R) from each robot's pose (R, 3) to its candidate markers (x, y first of
    ``markers``, (K, R) each), units: the crash rule's, at the true pose."""
    dx = markers[0] - pose[:, 0].astype(np.float32)
    dy = markers[1] - pose[:, 1].astype(np.float32)
    return dx * dx + dy * dy


def misplace(xy: np.ndarray, yaw: np.ndarray, rows: np.ndarray, samples: list[ConditionSample],
             rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Markers (R, M, 2) xy units and (R, M) yaw rad of robots rows as laid by tape measure: each
    marker off by a normal error of its episode's placement_error_m (std, in each of x and y) and
    placement_error_deg (yaw)."""
    error_units = np.array([samples[r].placement_error_m for r in rows]) / C.UNIT_LENGTH_M
    error_rad = np.radians([samples[r].placement_error_deg for r in rows])
    xy = xy + error_units[:, None, None] * rng.standard_normal(xy.shape)
    yaw = yaw + error_rad[:, None] * rng.standard_normal(yaw.shape)
    return xy, yaw
