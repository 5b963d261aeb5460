"""A racing policy (contract version 2) through the daemon: the base is sent the policy's own speed.

Real parts as in test_loop.py: a real ONNX file run by onnxruntime, rendered frames, the real detector,
the real KobukiDriver on the Kobuki emulator's pty; ``base[k]`` is what the base had been told when
cycle k began.
"""

from __future__ import annotations

import pytest
from daemon_rig import Rig, write_racing_policy

from kobuki.kinematics import velocity_to_speed_radius
from onboard import contract as C

# action (0.25, 0.5): w = 0.25 x 0.8 = 0.2 rad/s, v = (0.5 + 1) / 2 x 0.7 = 0.525 m/s
BIAS = (0.25, 0.5)
W_RAD_S = 0.25 * C.RACE_MAX_ANGULAR_VELOCITY
V_M_S = 0.75 * C.RACE_MAX_SPEED_UNITS_S * C.UNIT_LENGTH_M


@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_the_base_receives_the_racing_policys_speed_times_the_deployment_scale(
    tmp_path, scenes, detector, emulator, driver, scale
):
    policy = write_racing_policy(tmp_path / "race.onnx", BIAS)
    overrides = {"drive.speed_scale": scale}
    rig = Rig(tmp_path, scenes, detector, emulator, driver, lambda k: "pair", policy=policy, **overrides)
    rig.run(max_cycles=4)
    (log,) = rig.logs()
    assert log.header["policy"]["contract"]["learned_speed"] is True
    for cycle in log.cycles[:-1]:
        assert cycle.safety.move
        assert cycle.v == pytest.approx(scale * V_M_S) and cycle.w == pytest.approx(scale * W_RAD_S)
        assert cycle.w_policy == pytest.approx(W_RAD_S)
    expected = velocity_to_speed_radius(scale * V_M_S, scale * W_RAD_S)
    assert rig.base[2] == log.cycles[1].command
    assert rig.base[2] == pytest.approx(expected, abs=1)
    assert V_M_S != pytest.approx(C.LINEAR_SPEED_UNITS_S * C.UNIT_LENGTH_M)  # not the constant speed


def test_a_racing_policy_that_asks_to_stop_stands_still_while_armed(
    tmp_path, scenes, detector, emulator, driver
):
    policy = write_racing_policy(tmp_path / "race.onnx", (0.0, -1.0))  # v = 0
    rig = Rig(tmp_path, scenes, detector, emulator, driver, lambda k: "pair", policy=policy)
    rig.run(max_cycles=3)
    (log,) = rig.logs()
    assert all(c.safety.move and c.v == 0.0 for c in log.cycles[:-1])
    assert rig.base[2] == (0, 0)
