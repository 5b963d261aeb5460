"""The racing baseline (pursuit-race): its speed falls with the heading error and where the corridor in view
bends, and is the cap on a straight; it steers as the pursuit baseline, up to the racing cap."""

import numpy as np
import pytest

from onboard import contract as C
from onboard.control.policy import load_policy
from onboard.control.pursuit import RaceProfile, pursuit_angular_velocity, race_speed_units_s

# A profile that slows (the tuned defaults drive at the cap throughout: docs/evaluation.md).
SLOWING = RaceProfile(min_speed_units_s=0.4, slow_bearing_rad=0.3, full_horizon_units=4.0)
# The 6 nearest markers of a straight corridor 2 units wide, the robot on its centre line, facing along it.
STRAIGHT = np.array([-1, 2.9, 1, 2.9, -1, 3.9, 1, 3.9, -1, 4.9, 1, 4.9], dtype=np.float32)


def test_the_speed_falls_with_the_heading_error_down_to_the_minimum():
    profile = SLOWING
    theta = np.array([0.0, 0.05, 0.1, 0.2, 0.4, 1.0, 3.0])
    states, pairs = np.tile(STRAIGHT, (len(theta), 1)), np.ones(len(theta), bool)
    v = race_speed_units_s(states, theta, pairs, profile)
    assert v[0] == pytest.approx(profile.max_speed_units_s)
    assert np.all(np.diff(v[: np.argmax(v == profile.min_speed_units_s) + 1]) < 0)
    assert v[-1] == pytest.approx(profile.min_speed_units_s)
    np.testing.assert_allclose(race_speed_units_s(states, -theta, pairs, profile), v)


def test_a_bending_corridor_or_a_missing_pair_slows_the_robot():
    bend = np.array([1.1, 3.1, -0.8, 3.6, 1.5, 4.3, -0.3, 5.2, 3.0, 6.4, 0.5, 6.6], dtype=np.float32)
    states, pairs = np.stack([STRAIGHT, bend, STRAIGHT]), np.array([True, True, False])
    v = race_speed_units_s(states, np.zeros(3), pairs, SLOWING)
    assert v[1] < v[0] == pytest.approx(C.RACE_MAX_SPEED_UNITS_S)
    assert v[2] == pytest.approx(SLOWING.min_speed_units_s)
    far_only = race_speed_units_s(states[:1], np.zeros(1), pairs[:1], RaceProfile(min_speed_units_s=0.4,
                                                                                full_horizon_units=6.0))
    assert far_only[0] < C.RACE_MAX_SPEED_UNITS_S  # the straight's farthest marker, 4.9 units, is short of 6


def test_pursuit_race_steers_as_pursuit_up_to_the_racing_cap():
    policy = load_policy("pursuit-race")
    theta = np.array([0.1, -0.2, 2.0])
    w, v = policy.command(np.tile(STRAIGHT, (3, 1)), theta, np.ones(3, bool))
    profile = RaceProfile()
    cap = C.RACE_MAX_ANGULAR_VELOCITY
    steer = pursuit_angular_velocity(theta, np.ones(3, bool), gain=profile.gain, max_w=cap)
    np.testing.assert_array_equal(w, steer)
    assert w[2] == -C.RACE_MAX_ANGULAR_VELOCITY and np.all(v <= C.RACE_MAX_SPEED_UNITS_S)
    assert policy.contract.learned_speed and policy.contract.linear_speed_units_s == C.RACE_MAX_SPEED_UNITS_S
    np.testing.assert_array_equal(policy.act(np.tile(STRAIGHT, (3, 1)), theta, np.ones(3, bool)), w)


def test_the_constant_speed_baseline_commands_the_training_speed():
    w, v = load_policy("pursuit").command(np.tile(STRAIGHT, (2, 1)), np.array([0.1, 3.0]))
    np.testing.assert_array_equal(w, pursuit_angular_velocity(np.array([0.1, 3.0]), np.ones(2, bool)))
    np.testing.assert_array_equal(v, [C.LINEAR_SPEED_UNITS_S] * 2)
