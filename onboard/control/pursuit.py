"""The pursuit baseline: steer proportionally toward the marker pair's midpoint.

The classical controller every learned policy must beat. It reads the same heading error theta the
reward uses (onboard/perception/state.py find_pair: positive when the midpoint lies to the right) and turns
toward it, clipped to the TD3 action range; with no pair in view it drives straight on.

The racing baseline (``pursuit-race``, :func:`pursuit_race_command`) steers the same way up to the
racing cap and sets its speed from the geometry of the markers in view (:class:`RaceProfile`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from onboard import contract as C

DEFAULT_GAIN = 1.5  # rad/s of turn per rad of heading error


def pursuit_angular_velocity(
    theta_rad, has_pair, *, gain: float = DEFAULT_GAIN, max_w: float = C.TD3_MAX_ANGULAR_VELOCITY
) -> np.ndarray:
    """Angular velocity (N,) rad/s, counter-clockwise positive: theta > 0 (midpoint right) gives w < 0."""
    theta = np.asarray(theta_rad, dtype=np.float64)
    w = np.clip(-gain * theta, -max_w, max_w)
    return np.where(np.asarray(has_pair, dtype=bool), w, 0.0)


# --- the racing baseline ----------------------------------------------------------------------------
# The same steering, up to RACE_MAX_ANGULAR_VELOCITY, with a forward speed read from the geometry of the
# markers in view: full speed where the visible corridor runs straight ahead and far, down to a minimum
# where the pair lies off the heading or the corridor bends away. The defaults are the grid's choice
# (benches/tune_pursuit_race.py, docs/evaluation.md "The racing baseline").


@dataclass(frozen=True)
class RaceProfile:
    """The racing baseline's parameters; each may be an (N,) array to run N variants in one batch."""

    gain: float = DEFAULT_GAIN  # rad/s of turn per rad of heading error
    # The grid's choice under lab: the minimum speed at the cap, so the tuned baseline drives at the cap
    # throughout; slowing for the bearing or the horizon cost lap time and finished no more runs.
    min_speed_units_s: float = C.RACE_MAX_SPEED_UNITS_S  # the speed at a bend, and without a pair in view
    max_speed_units_s: float = C.RACE_MAX_SPEED_UNITS_S  # the speed on a straight
    slow_bearing_rad: float = 1.0  # look-ahead bearing at which the speed is down to the minimum
    full_horizon_units: float = 0.0  # farthest marker in view from which full speed is allowed (0: off)
    max_angular_velocity_rad_s: float = C.RACE_MAX_ANGULAR_VELOCITY


def visible_markers(state) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x (N, K), z (N, K), visible (N, K)) of a batch of states (N, 12): padded slots are not visible."""
    state = np.asarray(state, dtype=np.float64)
    x, z = state[:, 0::2], state[:, 1::2]
    return x, z, ~((x == C.PAD_X) & (z == C.PAD_Z))


def look_ahead_bearing(state, theta_rad) -> np.ndarray:
    """(N,) rad, >= 0: the larger of |theta| and the bearing of the visible markers' centroid.

    On a straight with the robot on the centre line the centroid lies dead ahead; where the corridor
    bends, the markers in view (the 6 nearest in z) shift to the bend's outside, so the centroid's bearing
    grows before the pair's heading error does. No marker in view: |theta| alone.
    """
    x, z, visible = visible_markers(state)
    count = visible.sum(axis=1)
    mean_x = np.where(visible, x, 0.0).sum(axis=1) / np.maximum(count, 1)
    mean_z = np.where(visible, z, 0.0).sum(axis=1) / np.maximum(count, 1)
    centroid = np.where(count > 0, np.abs(np.arctan2(mean_x, np.maximum(mean_z, 1e-9))), 0.0)
    return np.maximum(np.abs(np.asarray(theta_rad, dtype=np.float64)), centroid)


def race_speed_units_s(state, theta_rad, has_pair, profile: RaceProfile = RaceProfile()) -> np.ndarray:
    """Forward speed (N,) units/s: from max_speed on a straight with a far horizon down to min_speed as
    the look-ahead bearing reaches slow_bearing_rad or the farthest marker in view comes nearer than
    full_horizon_units; min_speed without a pair."""
    _, z, visible = visible_markers(state)
    horizon = np.where(visible, z, 0.0).max(axis=1)
    straight = np.clip(1.0 - look_ahead_bearing(state, theta_rad) / profile.slow_bearing_rad, 0.0, 1.0)
    full = np.asarray(profile.full_horizon_units, dtype=np.float64)
    far = np.where(full > 0, np.clip(horizon / np.where(full > 0, full, 1.0), 0.0, 1.0), 1.0)
    low, high = profile.min_speed_units_s, profile.max_speed_units_s
    v = low + (high - low) * straight * far
    return np.where(np.asarray(has_pair, dtype=bool), v, low) * np.ones(horizon.shape)


def pursuit_race_command(state, theta_rad, has_pair,
                         profile: RaceProfile = RaceProfile()) -> tuple[np.ndarray, np.ndarray]:
    """(angular velocity (N,) rad/s, forward speed (N,) units/s) of the racing baseline."""
    w = pursuit_angular_velocity(theta_rad, has_pair, gain=profile.gain,
                                 max_w=profile.max_angular_velocity_rad_s)
    return w, race_speed_units_s(state, theta_rad, has_pair, profile)
