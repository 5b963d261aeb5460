"""The offline/onboard contract, in one place.

Everything the simulator and the robot must agree on: units, axes, the observation layout, the
marker pair, the reward, the action mappings, the control rate and the pair watchdog. A policy file
carries these values in its ONNX metadata; the onboard runtime refuses a policy whose contract it
does not speak.

Axes are OpenCV's camera frame, as cv2.solvePnP reports them: x to the right, z forward (a marker on
the left has negative x). Distances are in track units; 1 unit = UNIT_LENGTH_M metres on a real track.
Angular velocity is counter-clockwise positive (a left turn is positive), as on the Kobuki.
"""

from __future__ import annotations

# --- units and rate -------------------------------------------------------------------------------
UNIT_LENGTH_M = 0.85  # one track unit on the real track, m (the paper)
CONTROL_RATE_HZ = 5.0  # policy steps per second
LINEAR_SPEED_UNITS_S = 0.5  # constant forward speed during training, units/s (0.1 units per step)

# --- markers ----------------------------------------------------------------------------------------
FINISH_ID = 0  # the finish marker; never part of the state or of a pair
# Odd ids line the left edge, even ids the right; pair k is ids (2k-1, 2k).
MARKER_SIZE_UNITS = 0.1778  # printed black square, track units (0.151 m at 0.85 m per unit)

# --- observation ------------------------------------------------------------------------------------
OBS_VERSION = 1
MARKER_COUNT = 6  # markers in the state: the nearest in z, ascending z
OBS_SIZE = 2 * MARKER_COUNT  # (x0, z0, x1, z1, ...), float32
# A missing marker is (PAD_X, PAD_Z): straight ahead beyond any camera's range, so the ascending-z
# order holds for padded slots too.
PAD_X = 0.0
PAD_Z = 10.0
# Observed values are clipped to these bounds (the Gymnasium observation space).
OBS_X_LIMIT = 10.0  # |x| <= 10 units
OBS_Z_LIMIT = 10.0  # 0 <= z <= 10 units

# --- rules ------------------------------------------------------------------------------------------
REWARD_SCALE = 10.0  # reward = REWARD_SCALE * cos(REWARD_FREQUENCY * theta), clipped at 0
REWARD_FREQUENCY = 6.0  # so the reward is zero from 15 degrees of heading error on
PAIR_WATCHDOG_STEPS = 10  # consecutive steps without a marker pair: episode ends / robot stops
CRASH_DISTANCE_UNITS = 0.5  # closer than this to a marker is a crash (sim) or a safety stop (robot)
MAX_EPISODE_STEPS = 2000  # truncation in simulation

# --- actions ----------------------------------------------------------------------------------------
# DQN: action index -> angular velocity, rad/s (index 0 turns left, index 1 right; no straight, as
# the paper).
DQN_ANGULAR_VELOCITIES = (0.2, -0.2)
# TD3: normalised action a in [-1, 1] -> a * TD3_MAX_ANGULAR_VELOCITY rad/s.
TD3_MAX_ANGULAR_VELOCITY = 0.4
