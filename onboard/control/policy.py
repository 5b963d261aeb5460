"""The policy runtime: an ONNX policy (or a pursuit baseline) -> angular velocity in rad/s (and speed).

The robot's daemon and the offline evaluation both drive through this module, batched, so the
simulated tables measure the code path the robot runs. No torch here: onnxruntime only.

A policy file is an ONNX model with one input ``obs`` float32 [batch, 12] (the raw observation of
onboard/perception/state.py; any scaling lives inside the model) and one output, ``action`` [batch, 1] in
[-1, 1] (TD3; [batch, 2], steering and speed, for a racing policy of contract version 2) or
``q_values`` [batch, len(table)] (DQN), with the contract in its metadata_props
(onboard/contract.py). A file whose contract or shapes this runtime does not speak is refused with a
ConfigError before anything moves.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from onboard import contract as C
from onboard.errors import ConfigError

PURSUIT = "pursuit"
PURSUIT_RACE = "pursuit-race"


class Policy:
    """An ONNX policy: ``act(state (N, 12), theta (N,)) -> (N,)`` angular velocity, rad/s.

    Learned policies ignore ``theta`` (the heading error to the marker pair); it is part of the call so
    the pursuit baseline and a learned policy are interchangeable.
    """

    def __init__(self, path: str | Path):
        import onnxruntime as ort

        self.path = Path(path)
        if not self.path.is_file():
            raise ConfigError(f"policy file {self.path} does not exist")
        options = ort.SessionOptions()
        # One thread: the robot runs one state per cycle, and evaluation batches are large enough.
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        options.log_severity_level = 3
        try:
            self._session = ort.InferenceSession(
                str(self.path), sess_options=options, providers=["CPUExecutionProvider"]
            )
        except Exception as exc:  # onnxruntime raises its own exception types for a bad file
            first_line = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ConfigError(f"{self.path} is not a loadable ONNX policy: {first_line}") from None
        metadata = dict(self._session.get_modelmeta().custom_metadata_map)
        self.contract = C.parse_contract(metadata, source=str(self.path))
        self._check_signature()
        self._output_name = C.OUTPUT_NAMES[self.contract.algorithm]

    def _check_signature(self) -> None:
        """The model's input and output names, types and shapes must be the contract's."""
        where = str(self.path)
        inputs, outputs = self._session.get_inputs(), self._session.get_outputs()
        if [i.name for i in inputs] != [C.INPUT_NAME]:
            raise ConfigError(f"{where}: inputs are {[i.name for i in inputs]}, expected ['{C.INPUT_NAME}']")
        (obs,) = inputs
        if obs.type != "tensor(float)":
            raise ConfigError(f"{where}: input '{C.INPUT_NAME}' is {obs.type}, expected tensor(float)")
        _check_shape(where, C.INPUT_NAME, obs.shape, C.OBS_SIZE)
        algorithm = self.contract.algorithm
        name = C.OUTPUT_NAMES[algorithm]
        width = self.contract.output_width
        matching = [o for o in outputs if o.name == name]
        if not matching:
            raise ConfigError(
                f"{where}: a {algorithm} policy needs an output '{name}', it has {[o.name for o in outputs]}"
            )
        _check_shape(where, name, matching[0].shape, width)

    def outputs(self, state: np.ndarray) -> np.ndarray:
        """The model's raw output for a batch of states: (N, 1) actions or (N, len(table)) Q-values."""
        state = np.ascontiguousarray(state, dtype=np.float32)
        if state.ndim != 2 or state.shape[1] != C.OBS_SIZE:
            raise ValueError(f"state must be (N, {C.OBS_SIZE}), got {state.shape}")
        (out,) = self._session.run([self._output_name], {C.INPUT_NAME: state})
        return out

    def act(self, state: np.ndarray, theta: np.ndarray | None = None, has_pair=None) -> np.ndarray:
        """Angular velocity, rad/s, (N,) float64: TD3 a * max; DQN the table entry of argmax Q."""
        return self.command(state, theta, has_pair)[0]

    def command(self, state: np.ndarray, theta=None, has_pair=None) -> tuple[np.ndarray, np.ndarray]:
        """(angular velocity (N,) rad/s, linear speed (N,) units/s): the contract's mapping of the output."""
        return self.contract.speeds(self.outputs(state))


class PursuitPolicy:
    """The baselines, same interface: ``pursuit`` steers toward the marker pair's midpoint at the constant
    training speed (onboard/control/pursuit.py); ``pursuit-race`` steers the same way up to the racing cap
    and sets its own speed from the markers in view (a RaceProfile, the tuned defaults unless given)."""

    def __init__(self, race: bool = False, profile=None):
        from onboard.control import pursuit

        self.path = None
        self._profile = (profile or pursuit.RaceProfile()) if race else None
        if self._profile is None:
            self.contract = C.PolicyContract(algorithm=PURSUIT, metadata={"algorithm": PURSUIT})
        else:
            self.contract = C.PolicyContract(
                algorithm=PURSUIT_RACE, metadata={"algorithm": PURSUIT_RACE}, learned_speed=True,
                linear_speed_units_s=float(np.max(self._profile.max_speed_units_s)),
                max_angular_velocity_rad_s=float(np.max(self._profile.max_angular_velocity_rad_s)),
            )

    def act(self, state: np.ndarray, theta: np.ndarray, has_pair=None) -> np.ndarray:
        """Angular velocity, rad/s, (N,). ``has_pair`` defaults to all True: theta is 0 without a pair."""
        return self.command(state, theta, has_pair)[0]

    def command(self, state: np.ndarray, theta: np.ndarray, has_pair=None) -> tuple[np.ndarray, np.ndarray]:
        """(angular velocity (N,) rad/s, linear speed (N,) units/s); ``pursuit`` drives at the contract's
        constant speed."""
        from onboard.control.pursuit import pursuit_angular_velocity, pursuit_race_command

        theta = np.asarray(theta, dtype=np.float64)
        has_pair = np.ones(theta.shape, dtype=bool) if has_pair is None else np.asarray(has_pair, dtype=bool)
        if self._profile is not None:
            return pursuit_race_command(state, theta, has_pair, self._profile)
        w = pursuit_angular_velocity(theta, has_pair, max_w=self.contract.max_angular_velocity_rad_s)
        return np.asarray(w, dtype=np.float64), np.full(theta.shape, self.contract.linear_speed_units_s)


def load_policy(path_or_name: str | Path) -> Policy | PursuitPolicy:
    """An ONNX policy file, ``"pursuit"`` or ``"pursuit-race"`` for a baseline. Raises ConfigError on a
    refused file."""
    if str(path_or_name) in (PURSUIT, PURSUIT_RACE):
        return PursuitPolicy(race=str(path_or_name) == PURSUIT_RACE)
    return Policy(path_or_name)


def _check_shape(where: str, name: str, shape, width: int) -> None:
    """[batch, width] with a dynamic batch dimension (a name or None in onnxruntime's view)."""
    if len(shape) != 2 or shape[1] != width:
        raise ConfigError(f"{where}: '{name}' has shape {list(shape)}, expected [batch, {width}]")
    if isinstance(shape[0], int):
        raise ConfigError(f"{where}: '{name}' has a fixed batch size {shape[0]}, expected a dynamic batch")
