"""The pursuit baseline: steer proportionally toward the marker pair's midpoint.

The classical controller every learned policy must beat. It reads the same heading error theta the
reward uses (onboard/perception/state.py find_pair: positive when the midpoint lies to the right) and turns
toward it, clipped to the TD3 action range; with no pair in view it drives straight on.
"""

from __future__ import annotations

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
