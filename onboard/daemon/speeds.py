"""The speeds the robot drives at: the policy's speed on this track, times a deployment scale.

A policy of contract version 1 was trained at the constant ``linear_speed_units_s``, a racing policy
(version 2) sets its speed every cycle up to that cap (``Policy.command``); angular velocities are in
rad/s. On a track whose unit is ``unit_length_m`` metres a speed of s units/s is s x unit_length_m m/s
(:meth:`DeploymentSpeeds.command`); a
deployment ``speed_scale`` (the paper had to slow the real robot for motion blur) multiplies both v and
w, so the curvature w / v and hence the driven path stay those of the policy. :func:`scale_command` is
that rule, the one the simulator (offline/world/sim.py) applies for ``racer evaluate --speed-scale``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from onboard.config import DriveConfig
from onboard.contract import MAX_EPISODE_STEPS, PolicyContract


def scale_command(v, w, scale: float):
    """The (v, w) the base is sent at a deployment speed ``scale``: both times the scale, so the curvature
    w / v is the policy's. Any units (m/s or units/s, rad/s); scalars or numpy arrays."""
    return v * scale, w * scale


def episode_cycles(scale: float) -> int:
    """The control-cycle limit of an episode at a speed ``scale``: the simulator's truncation
    (MAX_EPISODE_STEPS at the training speed) stretched so that the robot covers the same distance."""
    return round(MAX_EPISODE_STEPS / scale)


@dataclass(frozen=True)
class DeploymentSpeeds:
    """The speeds the robot drives at, from the policy's contract and the [drive] configuration."""

    unit_length_m: float  # one track unit on this track
    training_speed_m_s: float  # the training speed (a racing policy's cap) on this track: units/s x unit
    scale: float  # deployment / training; w is scaled alike
    linear_speed_m_s: float  # what the base is sent (a racing policy: the most it is sent)

    @classmethod
    def from_contract(cls, contract: PolicyContract, drive: DriveConfig) -> DeploymentSpeeds:
        unit = drive.unit_length_m or contract.unit_length_m
        training = contract.linear_speed_units_s * unit
        scale = drive.linear_speed_m_s / training if drive.linear_speed_m_s else drive.speed_scale
        return cls(unit, training, scale, training * scale)

    def command(self, v_policy_units_s: float, w_policy_rad_s: float) -> tuple[float, float]:
        """The (v m/s, w rad/s) the base is sent for the policy's (speed units/s, w rad/s): the speed
        through this track's unit length, both times the deployment scale (:func:`scale_command`)."""
        return scale_command(v_policy_units_s * self.unit_length_m, w_policy_rad_s, self.scale)

    def warnings(self, contract: PolicyContract) -> list[str]:
        """One line per way the deployment differs from training: another speed, another track unit."""
        notes = []
        step_units = contract.linear_speed_units_s / contract.control_rate_hz
        if not math.isclose(self.scale, 1.0, rel_tol=1e-9):
            notes.append(
                f"deployment speed {self.linear_speed_m_s:.3f} m/s differs from the training speed "
                f"{self.training_speed_m_s:.3f} m/s (scale {self.scale:.3f}; w scaled alike, so the path "
                f"is kept but the policy sees {self.scale * step_units:.3f} units per step instead of "
                f"{step_units:.3f})"
            )
        if not math.isclose(self.unit_length_m, contract.unit_length_m, rel_tol=1e-9):
            notes.append(
                f"track unit {self.unit_length_m:.3f} m differs from the policy's "
                f"{contract.unit_length_m:.3f} m"
            )
        return notes
