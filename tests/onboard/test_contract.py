"""The policy-file contract: version 1 files as they always were; version 2 racing files set the speed."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "daemon"))  # for daemon_rig

from daemon_rig import write_racing_policy  # noqa: E402

from onboard import contract as C
from onboard.control.policy import Policy
from onboard.errors import ConfigError

RACING = C.PolicyContract(
    "td3",
    linear_speed_units_s=C.RACE_MAX_SPEED_UNITS_S,
    max_angular_velocity_rad_s=C.RACE_MAX_ANGULAR_VELOCITY,
    learned_speed=True,
)


def test_a_steering_policy_is_written_and_read_as_version_1_without_the_version_key():
    props = C.encode_contract(C.PolicyContract("td3"), training_preset="fast")
    assert "contract_version" not in props
    contract = C.parse_contract(props)
    assert contract.contract_version == 1 and not contract.learned_speed and contract.output_width == 1


def test_a_racing_policy_round_trips_as_version_2():
    props = C.encode_contract(RACING)
    assert props["contract_version"] == "2"
    assert C.parse_contract(props) == RACING


def test_the_race_mapping_is_refused_without_version_2_and_newer_versions_are_refused():
    props = C.encode_contract(RACING)
    without_version = {k: v for k, v in props.items() if k != "contract_version"}
    with pytest.raises(ConfigError, match="action_mapping"):
        C.parse_contract(without_version)
    with pytest.raises(ConfigError, match="contract_version 3"):
        C.parse_contract({**props, "contract_version": "3"})


def test_race_speeds_map_the_corners_of_the_action_square_and_clip_beyond_them():
    w, v = C.race_speeds(np.array([[-1.0, -1.0], [1.0, 1.0], [0.0, 0.0], [3.0, -7.0]]))
    np.testing.assert_allclose(w, [-0.8, 0.8, 0.0, 0.8])
    np.testing.assert_allclose(v * C.UNIT_LENGTH_M, [0.0, 0.7, 0.35, 0.0])


def test_steering_policies_keep_their_constant_speed():
    dqn = C.PolicyContract("dqn")
    w, v = dqn.speeds(np.array([[1.0, 0.0], [0.0, 2.0]]))
    np.testing.assert_allclose(w, [0.2, -0.2])
    np.testing.assert_allclose(v, [C.LINEAR_SPEED_UNITS_S] * 2)


def test_onnxruntime_runs_a_racing_file_into_steering_and_speed(tmp_path):
    policy = Policy(write_racing_policy(tmp_path / "race.onnx", [0.5, 0.0]))
    w, v = policy.command(np.zeros((3, C.OBS_SIZE), np.float32))
    np.testing.assert_allclose(w, [0.4] * 3, rtol=1e-6)
    np.testing.assert_allclose(v * C.UNIT_LENGTH_M, [0.35] * 3, rtol=1e-6)
    np.testing.assert_allclose(policy.act(np.zeros((1, C.OBS_SIZE), np.float32)), [0.4], rtol=1e-6)
