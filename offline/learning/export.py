"""`racer export CHECKPOINT --out POLICY.onnx`: a training checkpoint -> an ONNX policy with its contract.

A checkpoint is the dict ``torch.save``'d by ``racer train`` (offline/learning/checkpoints.py):
``{"algo": "td3" | "dqn", "preset": str, "noise": bool, "seed": int, "episodes": int, "config": dict
(the hyperparameter dataclass), "policy_state": state_dict of the exported module, ...}`` plus the
training-internal state for resuming. ``offline.learning.checkpoints.load_policy_module(path)`` turns it into
``(module, metadata)``: the module maps the raw observation float32 [batch, 12] (any scaling inside)
to the TD3 normalised action [batch, 1] in [-1, 1] (a racing policy's [batch, 2]: steering and speed)
or the DQN Q-values [batch, 2]. Optional metadata keys ``linear_speed_units_s``, ``control_rate_hz``,
``unit_length_m``, ``max_angular_velocity_rad_s`` and ``dqn_angular_velocities_rad_s`` override the
contract's defaults when training used others. A racing run (config action "race") exports contract
version 2: ``learned_speed``, its speed cap RACE_MAX_SPEED_UNITS_S and steering cap
RACE_MAX_ANGULAR_VELOCITY, the mapping it trained with (contract.race_speeds).

The export writes the ONNX graph (input ``obs``, output ``action`` or ``q_values``, dynamic batch),
stores the contract and the training settings in metadata_props, runs onnx.checker, compares
onnxruntime with torch on random observations (max abs difference <= 1e-5) and finally loads the
file through onboard.control.policy, exactly as the robot will. Any failure removes the file.
"""

from __future__ import annotations

import os
import tempfile
import warnings
from pathlib import Path

import numpy as np

from onboard import contract as C
from onboard.contract import software_version
from onboard.errors import ConfigError, RacerError

# onnxruntime vs torch: max abs difference on outputs of magnitude <= 1 (TD3 actions). DQN Q-values reach
# ~10 / (1 - gamma) and float32 keeps about 7 significant digits, so their tolerance scales with the
# largest |Q| of the check batch.
TOLERANCE = 1e-5
CHECK_SAMPLES = 4096
OPSET = 17


def contract_from_metadata(meta: dict) -> tuple[C.PolicyContract, dict]:
    """The policy's contract and its training settings (metadata_props keys) from a checkpoint's metadata."""
    algorithm = meta.get("algo")
    if algorithm not in C.OUTPUT_NAMES:
        raise ConfigError(f"checkpoint algo is {algorithm!r}, expected one of {sorted(C.OUTPUT_NAMES)}")
    racing = meta.get("config", {}).get("action") == "race"
    speed = C.RACE_MAX_SPEED_UNITS_S if racing else C.LINEAR_SPEED_UNITS_S
    max_w = C.RACE_MAX_ANGULAR_VELOCITY if racing else C.TD3_MAX_ANGULAR_VELOCITY
    contract = C.PolicyContract(
        algorithm=algorithm,
        linear_speed_units_s=float(meta.get("linear_speed_units_s", speed)),
        control_rate_hz=float(meta.get("control_rate_hz", C.CONTROL_RATE_HZ)),
        unit_length_m=float(meta.get("unit_length_m", C.UNIT_LENGTH_M)),
        max_angular_velocity_rad_s=float(meta.get("max_angular_velocity_rad_s", max_w)),
        learned_speed=racing,
        angular_velocities_rad_s=tuple(
            float(w) for w in meta.get("dqn_angular_velocities_rad_s", C.DQN_ANGULAR_VELOCITIES)
        ),
    )
    training = {
        "training_preset": str(meta.get("preset", "unknown")),
        "training_noise": bool(meta.get("noise", False)),
        "training_conditions": str(meta.get("conditions", "ideal")),
        "training_seed": meta.get("seed"),
        "training_episodes": meta.get("episodes"),
        "training_config": meta.get("config", {}),
        "software_version": software_version(),
    }
    return contract, training


def random_observations(n: int, seed: int = 0) -> np.ndarray:
    """Observations across the whole observation box, with some rows padded as when markers are missing."""
    rng = np.random.default_rng(seed)
    obs = np.empty((n, C.MARKER_COUNT, 2), dtype=np.float32)
    obs[:, :, 0] = rng.uniform(-C.OBS_X_LIMIT, C.OBS_X_LIMIT, (n, C.MARKER_COUNT))
    obs[:, :, 1] = np.sort(rng.uniform(0.0, C.OBS_Z_LIMIT, (n, C.MARKER_COUNT)), axis=1)
    visible = rng.integers(0, C.MARKER_COUNT + 1, n)
    missing = np.arange(C.MARKER_COUNT)[None, :] >= visible[:, None]
    obs[:, :, 0][missing] = C.PAD_X
    obs[:, :, 1][missing] = C.PAD_Z
    return obs.reshape(n, C.OBS_SIZE)


def export_module(module, out: str | Path, contract: C.PolicyContract, training: dict | None = None,
                  *, check_samples: int = CHECK_SAMPLES) -> Path:
    """Write ``module`` as an ONNX policy at ``out`` and verify it; returns the path.

    Raises RacerError when the module has the wrong output shape, onnx.checker refuses the graph,
    onnxruntime disagrees with torch, or the runtime refuses the file. The file is written under a
    temporary name and takes its own name only once every check has passed.
    """
    out = Path(out)
    module = module.eval()
    obs = random_observations(check_samples)
    expected = torch_outputs(module, obs, contract)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=out.name + ".", suffix=".tmp", dir=out.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write_onnx(module, tmp, obs[:1], contract, training or {})
        check_runtime(tmp, out, obs, expected, contract)
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return out


def torch_outputs(module, obs: np.ndarray, contract: C.PolicyContract) -> np.ndarray:
    """The module's outputs on `obs`; RacerError unless there is one per row of the contract's width."""
    import torch

    width = contract.output_width
    with torch.no_grad():
        expected = module(torch.from_numpy(obs)).numpy()
    if expected.shape != (len(obs), width):
        raise RacerError(
            f"the {contract.algorithm} module maps [batch, {C.OBS_SIZE}] to {list(expected.shape[1:])}, "
            f"expected [{width}]"
        )
    return expected


def write_onnx(module, path: Path, example_obs: np.ndarray, contract: C.PolicyContract,
               training: dict) -> None:
    """The ONNX graph of `module` (dynamic batch) at `path`, the contract and `training` in its
    metadata_props; RacerError when onnx.checker refuses it."""
    import onnx
    import torch

    output_name = C.OUTPUT_NAMES[contract.algorithm]
    with warnings.catch_warnings():  # TorchScript exporter notices (dynamo would need onnxscript)
        warnings.simplefilter("ignore", DeprecationWarning)
        warnings.simplefilter("ignore", torch.jit.TracerWarning)  # constants: check_runtime compares
        torch.onnx.export(
            module, (torch.from_numpy(example_obs),), str(path),
            input_names=[C.INPUT_NAME], output_names=[output_name],
            dynamic_axes={C.INPUT_NAME: {0: "batch"}, output_name: {0: "batch"}},
            opset_version=OPSET, dynamo=False,
        )
    model = onnx.load(str(path))
    del model.metadata_props[:]
    for key, value in C.encode_contract(contract, **training).items():
        model.metadata_props.add(key=key, value=value)
    model.doc_string = f"aruco-racer {contract.algorithm} policy: input obs [batch, {C.OBS_SIZE}]"
    try:
        onnx.checker.check_model(model, full_check=True)
    except onnx.checker.ValidationError as exc:
        raise RacerError(f"onnx.checker refuses the exported graph: {str(exc).splitlines()[0]}") from None
    onnx.save(model, str(path))


def check_runtime(path: Path, out: Path, obs: np.ndarray, expected: np.ndarray,
                  contract: C.PolicyContract) -> None:
    """Load the file at `path` through onboard.control.policy, as the robot will, and compare its outputs
    with torch's `expected` (for DQN also the chosen actions); errors name the file `out`."""
    from onboard.control.policy import Policy

    try:
        policy = Policy(path)
    except ConfigError as exc:
        message = str(exc).replace(str(path), str(out))
        raise RacerError(f"the runtime refuses the exported graph: {message}") from None
    got = policy.outputs(obs).astype(np.float64)
    want = expected.astype(np.float64)
    diff = float(np.max(np.abs(got - want)))
    allowed = TOLERANCE * max(1.0, float(np.max(np.abs(want))))
    if not diff <= allowed:
        raise RacerError(
            f"onnxruntime and torch disagree: max abs difference {diff:.3g} > {allowed:.3g} "
            f"on {len(obs)} random observations"
        )
    if contract.algorithm == "dqn":
        top2 = np.sort(want, axis=1)[:, -2:]
        clear = top2[:, 1] - top2[:, 0] > 2 * allowed  # actions whose choice float error cannot flip
        if np.any(np.argmax(got, axis=1)[clear] != np.argmax(want, axis=1)[clear]):
            raise RacerError("onnxruntime and torch choose different DQN actions")


def export_checkpoint(checkpoint: str | Path, out: str | Path) -> Path:
    """``racer export``: load the checkpoint's policy module and export it with its contract."""
    from offline.learning.checkpoints import load_policy_module

    checkpoint = Path(checkpoint)
    if checkpoint.is_dir():  # a training directory: its latest checkpoint, else its policy (models/NAME/)
        has_checkpoint = (checkpoint / "checkpoint.pt").is_file() or not (checkpoint / "policy.pt").is_file()
        checkpoint = checkpoint / ("checkpoint.pt" if has_checkpoint else "policy.pt")
    if not checkpoint.is_file():
        raise ConfigError(f"checkpoint {checkpoint} does not exist")
    try:
        module, meta = load_policy_module(checkpoint)
    except (KeyError, RuntimeError, EOFError, ValueError, OSError) as exc:
        raise ConfigError(f"{checkpoint} is not a readable training checkpoint: {exc}") from None
    contract, training = contract_from_metadata(meta)
    return export_module(module, out, contract, training)
