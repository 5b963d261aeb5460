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

import json
from dataclasses import dataclass, field
from importlib import metadata as importlib_metadata

import numpy as np

from onboard.errors import ConfigError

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
_DQN_TABLE_RAD_S = np.asarray(DQN_ANGULAR_VELOCITIES)  # made once: the single env calls this per step

# Racing (contract version 2): TD3 actions (a_w, a_v) in [-1, 1]^2 -> w = a_w * RACE_MAX_ANGULAR_VELOCITY and
# v = (a_v + 1) / 2 * RACE_MAX_SPEED_UNITS_S, so -1 stops and +1 is the Kobuki's cap.
KOBUKI_MAX_SPEED_M_S = 0.7  # the Kobuki's translational cap, m/s
RACE_MAX_SPEED_UNITS_S = KOBUKI_MAX_SPEED_M_S / UNIT_LENGTH_M  # 0.8235 units/s
# Twice the paper's TD3 cap: room to correct at 0.7 m/s, reached within two 5 Hz cycles by kobuki_core's
# 3.5 rad/s^2 limiter, well inside the gyro's 110 deg/s. Turning faster only blurs the markers away: at
# 0.8 rad/s and a 25 ms exposure the image sweeps about 12 px, where the measured detector
# (docs/detection_model.md) sees nothing beyond 2 units.
RACE_MAX_ANGULAR_VELOCITY = 0.8  # rad/s


def td3_angular_velocity(actions, max_rad_s: float = TD3_MAX_ANGULAR_VELOCITY) -> np.ndarray:
    """TD3 normalised actions (N,), clipped to [-1, 1] -> angular velocity (N,) rad/s."""
    a = np.asarray(actions, dtype=np.float64)
    return np.minimum(np.maximum(a, -1.0), 1.0) * max_rad_s  # np.clip, without its overhead


def race_speeds(
    actions, max_rad_s: float = RACE_MAX_ANGULAR_VELOCITY, max_speed_units_s: float = RACE_MAX_SPEED_UNITS_S
) -> tuple[np.ndarray, np.ndarray]:
    """Racing actions (N, 2), clipped to [-1, 1] -> (angular velocity (N,) rad/s, speed (N,) units/s)."""
    a = np.minimum(np.maximum(np.asarray(actions, dtype=np.float64), -1.0), 1.0)
    return a[:, 0] * max_rad_s, (a[:, 1] + 1.0) * (0.5 * max_speed_units_s)


def dqn_angular_velocity(indices, table_rad_s=_DQN_TABLE_RAD_S) -> np.ndarray:
    """DQN action indices (N,) -> angular velocity (N,) rad/s: table_rad_s[index]."""
    return np.asarray(table_rad_s, dtype=np.float64)[np.asarray(indices, dtype=np.int64)]


def software_version() -> str:
    """The installed aruco-racer package's version, or "unknown" (run from a source tree without install).

    A policy file records it (metadata ``software_version``), and so does every field log's header.
    """
    try:
        return importlib_metadata.version("aruco-racer")
    except importlib_metadata.PackageNotFoundError:
        return "unknown"


# --- the policy file's contract (ONNX metadata_props) ----------------------------------------------
# A policy file states, as string key/value pairs, the contract it was trained under. The runtime
# (onboard/control/policy.py) refuses a file whose observation contract differs from the one above, and takes
# the action mapping and the speeds from the file, so a policy always drives as it was trained.

CONTRACT_VERSION = 2  # the newest policy-file contract this runtime speaks; a file without the key is 1
CONTRACT_KEYS = (
    "algorithm",  # "td3" | "dqn"
    "obs_version",  # OBS_VERSION the policy reads
    "marker_count",  # MARKER_COUNT
    "pad_x",  # PAD_X, units
    "pad_z",  # PAD_Z, units
    # JSON: {"kind": "scale", "max_rad_s": 0.4}, {"kind": "table", "rad_s": [...]} or, version 2 only,
    # {"kind": "race", "max_rad_s": 0.8} (the speed column scales linear_speed_units_s; race_speeds)
    "action_mapping",
    "linear_speed_units_s",  # forward speed during training, units/s; a racing policy's speed cap
    "control_rate_hz",  # policy steps per second during training
    "unit_length_m",  # metres per track unit
)
INPUT_NAME = "obs"  # float32 [batch, OBS_SIZE]
# "contract_version" (optional, "2"): the policy sets its own speed through a "race" action mapping.
OUTPUT_NAMES = {"td3": "action", "dqn": "q_values"}  # [batch, 1 or 2] in [-1, 1] / [batch, len(table)]


@dataclass(frozen=True)
class PolicyContract:
    """What a policy reads, what its output means and how fast it was trained to drive.

    ``max_angular_velocity_rad_s`` scales a TD3 action in [-1, 1] (and bounds the pursuit baseline);
    ``angular_velocities_rad_s`` maps a DQN action index to rad/s. ``learned_speed`` (contract version 2,
    TD3 only) makes the action (N, 2): steering and speed (``race_speeds``), the speed up to
    ``linear_speed_units_s``. ``metadata`` is the file's raw metadata_props (training preset, noise, seed,
    software version and anything else it carries).
    """

    algorithm: str
    linear_speed_units_s: float = LINEAR_SPEED_UNITS_S
    control_rate_hz: float = CONTROL_RATE_HZ
    unit_length_m: float = UNIT_LENGTH_M
    max_angular_velocity_rad_s: float = TD3_MAX_ANGULAR_VELOCITY
    angular_velocities_rad_s: tuple[float, ...] = DQN_ANGULAR_VELOCITIES
    obs_version: int = OBS_VERSION
    marker_count: int = MARKER_COUNT
    pad_x: float = PAD_X
    pad_z: float = PAD_Z
    learned_speed: bool = False
    metadata: dict[str, str] = field(default_factory=dict, compare=False)

    @property
    def contract_version(self) -> int:
        return 2 if self.learned_speed else 1

    @property
    def output_width(self) -> int:
        """Columns of the policy's output: 1 (TD3 steering), 2 (racing) or the DQN table's length."""
        if self.algorithm == "dqn":
            return len(self.angular_velocities_rad_s)
        return 2 if self.learned_speed else 1

    def speeds(self, outputs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The policy's raw outputs (N, output_width) -> (angular velocity (N,) rad/s, speed (N,) units/s).

        The one mapping from a policy's output to a command, for the simulator, the SIL and the robot. A
        policy without ``learned_speed`` drives at its constant ``linear_speed_units_s``.
        """
        out = np.asarray(outputs)
        if self.learned_speed:
            return race_speeds(out, self.max_angular_velocity_rad_s, self.linear_speed_units_s)
        if self.algorithm == "dqn":
            w = dqn_angular_velocity(np.argmax(out, axis=1), self.angular_velocities_rad_s)
        else:
            w = td3_angular_velocity(out[:, 0], self.max_angular_velocity_rad_s)
        return w, np.full(w.shape, self.linear_speed_units_s)

    @property
    def linear_speed_m_s(self) -> float:
        return self.linear_speed_units_s * self.unit_length_m

    @property
    def action_mapping(self) -> dict:
        if self.algorithm == "dqn":
            return {"kind": "table", "rad_s": list(self.angular_velocities_rad_s)}
        kind = "race" if self.learned_speed else "scale"
        return {"kind": kind, "max_rad_s": self.max_angular_velocity_rad_s}


def encode_contract(contract: PolicyContract, **training) -> dict[str, str]:
    """The metadata_props of a policy file: the contract's keys, then ``training`` (e.g. preset, seed).

    Training values that are not strings are stored as JSON (``True`` -> ``"true"``).
    """
    props = {
        "algorithm": contract.algorithm,
        "obs_version": str(contract.obs_version),
        "marker_count": str(contract.marker_count),
        "pad_x": repr(float(contract.pad_x)),
        "pad_z": repr(float(contract.pad_z)),
        "action_mapping": json.dumps(contract.action_mapping),
        "linear_speed_units_s": repr(float(contract.linear_speed_units_s)),
        "control_rate_hz": repr(float(contract.control_rate_hz)),
        "unit_length_m": repr(float(contract.unit_length_m)),
    }
    if contract.contract_version > 1:
        props["contract_version"] = str(contract.contract_version)
    for key, value in training.items():
        props[key] = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
    return props


def parse_contract(metadata: dict[str, str], *, source: str = "policy") -> PolicyContract:
    """Read and check a policy file's metadata against the contract this code speaks.

    Raises ConfigError with one line naming the first problem: a missing key, a newer contract version,
    an unknown algorithm, another observation version, marker count or padding, or a malformed action
    mapping.
    """
    missing = [k for k in CONTRACT_KEYS if k not in metadata]
    if missing:
        raise ConfigError(f"{source}: metadata lacks the contract key(s) {', '.join(missing)}")

    def number(key: str, kind=float):
        try:
            return kind(metadata[key])
        except ValueError:
            raise ConfigError(f"{source}: metadata {key}={metadata[key]!r} is not a valid number") from None

    version = number("contract_version", int) if "contract_version" in metadata else 1
    if not 1 <= version <= CONTRACT_VERSION:
        raise ConfigError(f"{source}: contract_version {version}, this runtime speaks 1-{CONTRACT_VERSION}")
    algorithm = metadata["algorithm"]
    if algorithm not in OUTPUT_NAMES:
        raise ConfigError(f"{source}: unknown algorithm {algorithm!r} (this runtime runs td3 or dqn)")
    expected = {"obs_version": OBS_VERSION, "marker_count": MARKER_COUNT, "pad_x": PAD_X, "pad_z": PAD_Z}
    for key, ours in expected.items():
        theirs = number(key, type(ours))
        if theirs != ours:
            raise ConfigError(f"{source}: {key} is {theirs}, this runtime speaks {key} {ours}")
    try:
        mapping = json.loads(metadata["action_mapping"])
        if algorithm == "td3":
            if mapping["kind"] not in (("scale", "race") if version >= 2 else ("scale",)):
                raise ValueError
            max_w, table = float(mapping["max_rad_s"]), DQN_ANGULAR_VELOCITIES
        else:
            if mapping["kind"] != "table" or len(mapping["rad_s"]) < 2:
                raise ValueError
            max_w, table = TD3_MAX_ANGULAR_VELOCITY, tuple(float(w) for w in mapping["rad_s"])
    except (ValueError, KeyError, TypeError):
        raise ConfigError(
            f"{source}: action_mapping {metadata['action_mapping']!r} is not a {algorithm} mapping"
        ) from None
    rates = {k: number(k) for k in ("linear_speed_units_s", "control_rate_hz", "unit_length_m")}
    for key, value in rates.items():
        if not value > 0:
            raise ConfigError(f"{source}: {key} must be positive, got {value}")
    return PolicyContract(
        algorithm=algorithm,
        max_angular_velocity_rad_s=max_w,
        angular_velocities_rad_s=table,
        learned_speed=algorithm == "td3" and mapping["kind"] == "race",
        metadata=dict(metadata),
        **rates,
    )
