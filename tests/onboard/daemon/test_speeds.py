"""Deployment speeds (onboard/daemon/speeds.py): the training speed on this track, scaled; the warnings."""

import pytest

from onboard.config import load_config
from onboard.contract import PolicyContract
from onboard.daemon.speeds import DeploymentSpeeds

CONTRACT = PolicyContract("td3", linear_speed_units_s=0.5, unit_length_m=0.85)


def test_deployment_speeds_from_the_contract_and_the_drive_section():
    same = DeploymentSpeeds.from_contract(CONTRACT, load_config(None).drive)
    assert same.linear_speed_m_s == pytest.approx(0.425) and same.scale == 1.0
    assert same.warnings(CONTRACT) == []
    slow = DeploymentSpeeds.from_contract(CONTRACT, load_config(None, {"drive.linear_speed_m_s": 0.2}).drive)
    assert slow.scale == pytest.approx(0.2 / 0.425) and slow.linear_speed_m_s == pytest.approx(0.2)
    (warning,) = slow.warnings(CONTRACT)
    assert "0.200 m/s differs from the training speed 0.425 m/s" in warning
    small = DeploymentSpeeds.from_contract(CONTRACT, load_config(None, {"drive.unit_length_m": 0.5}).drive)
    assert small.linear_speed_m_s == pytest.approx(0.25) and small.scale == 1.0
    assert "track unit 0.500 m differs" in small.warnings(CONTRACT)[0]


def test_a_speed_scale_scales_the_training_speed_and_says_what_the_policy_sees():
    drive = load_config(None, {"drive.speed_scale": 0.5}).drive
    half = DeploymentSpeeds.from_contract(CONTRACT, drive)
    assert (half.scale, half.training_speed_m_s) == (0.5, pytest.approx(0.425))
    assert half.linear_speed_m_s == pytest.approx(0.2125) and half.unit_length_m == 0.85
    (warning,) = half.warnings(CONTRACT)
    assert "scale 0.500" in warning and "0.050 units per step instead of 0.100" in warning
