"""ONNX export round trip and the runtime's refusal of policies whose contract it does not speak."""

import json

import numpy as np
import onnx
import pytest
import torch
from torch import nn

from offline.learning.export import export_module, random_observations
from onboard import contract as C
from onboard.control.policy import Policy, load_policy
from onboard.errors import ConfigError, RacerError


def td3_actor():
    torch.manual_seed(1)
    return nn.Sequential(
        nn.Linear(12, 64), nn.ReLU(), nn.Linear(64, 64), nn.ReLU(), nn.Linear(64, 32), nn.ReLU(),
        nn.Linear(32, 1), nn.Tanh(),
    )


def dqn_net(scale=1.0):
    torch.manual_seed(2)
    net = nn.Sequential(nn.Linear(12, 1024), nn.ReLU(), nn.Linear(1024, 512), nn.ReLU(), nn.Linear(512, 2))
    with torch.no_grad():
        net[-1].weight.mul_(scale)  # Q-values of the size a trained DQN reaches
    return net


TRAINING = {"training_preset": "fast", "training_noise": True, "training_seed": 7, "software_version": "0.1"}


@pytest.fixture(scope="module")
def td3_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("td3") / "td3.onnx"
    return export_module(td3_actor(), path, C.PolicyContract("td3"), TRAINING)


@pytest.fixture(scope="module")
def dqn_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("dqn") / "dqn.onnx"
    return export_module(dqn_net(50.0), path, C.PolicyContract("dqn"), TRAINING)


def rewrite(src, dst, *, metadata=None, drop=()):
    """A copy of a policy file with some metadata changed or removed."""
    model = onnx.load(str(src))
    props = {p.key: p.value for p in model.metadata_props}
    props.update(metadata or {})
    for key in drop:
        props.pop(key)
    del model.metadata_props[:]
    for key, value in props.items():
        model.metadata_props.add(key=key, value=value)
    onnx.save(model, str(dst))
    return dst


def test_td3_round_trip_matches_torch_and_scales_to_rad_s(td3_file):
    model = onnx.load(str(td3_file))
    onnx.checker.check_model(model, full_check=True)
    props = {p.key: p.value for p in model.metadata_props}
    assert props["algorithm"] == "td3" and props["obs_version"] == str(C.OBS_VERSION)
    assert props["marker_count"] == "6" and float(props["pad_z"]) == C.PAD_Z
    assert json.loads(props["action_mapping"]) == {"kind": "scale", "max_rad_s": C.TD3_MAX_ANGULAR_VELOCITY}
    assert props["training_preset"] == "fast" and props["training_noise"] == "true"
    assert props["training_seed"] == "7"

    policy = load_policy(str(td3_file))
    obs = random_observations(3000, seed=11)  # other observations than the export's own check
    with torch.no_grad():
        a = td3_actor().eval()(torch.from_numpy(obs)).numpy()[:, 0]
    for batch in (obs[:1], obs[:7], obs):  # the batch dimension is dynamic
        out = policy.outputs(batch)
        assert out.shape == (len(batch), 1)
        assert np.max(np.abs(out[:, 0] - a[: len(batch)])) <= 1e-5
    w = policy.act(obs, np.zeros(len(obs)))
    np.testing.assert_allclose(w, a * C.TD3_MAX_ANGULAR_VELOCITY, atol=1e-5)
    assert policy.contract.linear_speed_units_s == C.LINEAR_SPEED_UNITS_S
    assert policy.contract.control_rate_hz == C.CONTROL_RATE_HZ


def test_dqn_round_trip_maps_argmax_to_the_table(dqn_file):
    policy = load_policy(str(dqn_file))
    obs = random_observations(2000, seed=12)
    with torch.no_grad():
        q = dqn_net(50.0).eval()(torch.from_numpy(obs)).numpy()
    out = policy.outputs(obs)
    assert out.shape == (2000, 2)
    assert np.max(np.abs(out - q)) <= 1e-5 * max(1.0, np.abs(q).max())
    w = policy.act(obs)
    expected = np.asarray(C.DQN_ANGULAR_VELOCITIES)[np.argmax(q, axis=1)]
    clear = np.abs(q[:, 0] - q[:, 1]) > 1e-3
    np.testing.assert_array_equal(w[clear], expected[clear])
    assert set(np.unique(w)) == set(C.DQN_ANGULAR_VELOCITIES)  # both actions occur in this sample


def test_a_contract_trained_with_other_speeds_travels_with_the_policy(tmp_path):
    contract = C.PolicyContract("td3", linear_speed_units_s=0.3, max_angular_velocity_rad_s=0.25)
    path = export_module(td3_actor(), tmp_path / "slow.onnx", contract, TRAINING)
    policy = load_policy(path)
    assert policy.contract.linear_speed_units_s == 0.3
    assert policy.contract.linear_speed_m_s == pytest.approx(0.3 * C.UNIT_LENGTH_M)
    obs = random_observations(50)
    np.testing.assert_allclose(policy.act(obs), policy.outputs(obs)[:, 0] * 0.25, rtol=1e-6)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"obs_version": "2"}, "obs_version is 2"),
        ({"marker_count": "8"}, "marker_count is 8"),
        ({"pad_z": "100.0"}, "pad_z is 100.0"),
        ({"pad_x": "100.0"}, "pad_x is 100.0"),
        ({"algorithm": "ppo"}, "unknown algorithm 'ppo'"),
        ({"algorithm": "dqn"}, "not a dqn mapping"),
        ({"action_mapping": "0.4"}, "not a td3 mapping"),
        ({"control_rate_hz": "fast"}, "control_rate_hz='fast' is not a valid number"),
        ({"linear_speed_units_s": "0"}, "linear_speed_units_s must be positive"),
    ],
)
def test_runtime_refuses_another_contract(td3_file, tmp_path, change, message):
    bad = rewrite(td3_file, tmp_path / "bad.onnx", metadata=change)
    with pytest.raises(ConfigError, match=message):
        load_policy(bad)


def test_runtime_refuses_missing_contract_keys(td3_file, tmp_path):
    bad = rewrite(td3_file, tmp_path / "bare.onnx", drop=("obs_version", "unit_length_m"))
    with pytest.raises(ConfigError, match="lacks the contract key.*obs_version, unit_length_m"):
        load_policy(bad)


def test_runtime_refuses_a_dqn_file_posing_as_td3(dqn_file, tmp_path):
    bad = rewrite(dqn_file, tmp_path / "pose.onnx", metadata={
        "algorithm": "td3", "action_mapping": json.dumps({"kind": "scale", "max_rad_s": 0.4})})
    with pytest.raises(ConfigError, match="needs an output 'action'"):
        load_policy(bad)


def export_raw(module, path, obs_width, *, input_name="obs", output_name="action", dynamic=True):
    """A graph exported without the contract checks, as another tool might write it."""
    example = torch.zeros(1, obs_width)
    axes = {input_name: {0: "batch"}, output_name: {0: "batch"}} if dynamic else None
    torch.onnx.export(module.eval(), (example,), str(path), input_names=[input_name],
                      output_names=[output_name], dynamic_axes=axes, dynamo=False)
    return rewrite(path, path, metadata=C.encode_contract(C.PolicyContract("td3")))


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
@pytest.mark.parametrize(
    "width, kwargs, message",
    [
        (10, {}, r"'obs' has shape \['batch', 10\], expected \[batch, 12\]"),
        (12, {"input_name": "state"}, r"inputs are \['state'\], expected \['obs'\]"),
        (12, {"output_name": "mu"}, "needs an output 'action'"),
        (12, {"dynamic": False}, "fixed batch size 1"),
    ],
)
def test_runtime_refuses_wrong_names_and_shapes(tmp_path, width, kwargs, message):
    path = export_raw(nn.Sequential(nn.Linear(width, 1), nn.Tanh()), tmp_path / "raw.onnx", width, **kwargs)
    with pytest.raises(ConfigError, match=message):
        load_policy(path)


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_runtime_refuses_two_wide_td3_output(tmp_path):
    path = export_raw(nn.Linear(12, 2), tmp_path / "wide.onnx", 12)
    with pytest.raises(ConfigError, match=r"'action' has shape \['batch', 2\], expected \[batch, 1\]"):
        load_policy(path)


def test_runtime_refuses_corrupt_and_missing_files(td3_file, tmp_path):
    truncated = tmp_path / "truncated.onnx"
    truncated.write_bytes(td3_file.read_bytes()[:300])
    text = tmp_path / "notes.onnx"
    text.write_text("this is not a model\n")
    for path in (truncated, text):
        with pytest.raises(ConfigError, match="is not a loadable ONNX policy"):
            load_policy(path)
    with pytest.raises(ConfigError, match="does not exist"):
        load_policy(tmp_path / "nowhere.onnx")



def test_export_refuses_a_module_of_the_wrong_shape(tmp_path):
    with pytest.raises(RacerError, match=r"maps \[batch, 12\] to \[3\], expected \[2\]"):
        export_module(nn.Linear(12, 3), tmp_path / "q3.onnx", C.PolicyContract("dqn"))
    assert not (tmp_path / "q3.onnx").exists()


class DriftingActor(nn.Module):
    """Answers differently on its first call than when traced: the export's comparison must catch it."""

    def __init__(self):
        super().__init__()
        self.actor = td3_actor()
        self.calls = 0

    def forward(self, obs):
        self.calls += 1
        return self.actor(obs) + (1e-3 if self.calls == 1 else 0.0)


def test_export_fails_clearly_when_onnxruntime_disagrees_with_torch(tmp_path):
    out = tmp_path / "drift.onnx"
    with pytest.raises(RacerError, match="onnxruntime and torch disagree: max abs difference 0.001"):
        export_module(DriftingActor(), out, C.PolicyContract("td3"))
    assert not out.exists() and not list(tmp_path.iterdir())  # no file, no temporary left behind


def test_policy_rejects_a_state_of_the_wrong_width(td3_file):
    with pytest.raises(ValueError, match=r"state must be \(N, 12\)"):
        Policy(td3_file).act(np.zeros((3, 10), dtype=np.float32))
