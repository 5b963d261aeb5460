"""The pursuit baseline: its sign convention, and a smoke test of the rules on single segments."""

import numpy as np
import pytest

from offline.world.sim import BatchSim
from onboard import contract as C
from onboard.control.pursuit import pursuit_angular_velocity
from onboard.perception.state import find_pair


def test_turns_toward_the_midpoint_clipped_and_straight_without_a_pair():
    w = pursuit_angular_velocity(np.array([0.1, -0.1, 3.0, 0.2]), np.array([True, True, True, False]))
    assert w[0] < 0 < w[1]  # midpoint to the right (theta > 0): turn clockwise
    assert w[2] == -C.TD3_MAX_ANGULAR_VELOCITY and w[3] == 0.0


@pytest.mark.parametrize("spec", ["straight", "left", "right"])
def test_pursuit_finishes_single_segments_from_all_three_starts(spec):
    sim = BatchSim(3, tracks=[spec], starts=["L", "C", "R"], seed=0, autoreset=False)
    sim.reset()
    has_pair, theta = sim.observed_pair()
    ended = np.zeros(3, bool)
    for _ in range(C.MAX_EPISODE_STEPS):
        _, _, term, trunc, info = sim.step(pursuit_angular_velocity(theta, has_pair))
        theta, has_pair = info["theta"], info["has_pair"]
        ended |= term | trunc
        if ended.all():
            break
    assert info["finished"].all() or all(sim.step(np.zeros(3))[2])
    assert (info["progress"] == 1.0).all()
    assert not info["crashed"].any() and not info["lost"].any()


def test_the_oval_lap_starts_clear_of_its_end_and_finishes_after_a_whole_lap():
    sim = BatchSim(6, tracks=["oval-acw", "oval-cw"], starts=["L", "L", "C", "C", "R", "R"], autoreset=False)
    sim.reset()
    ids, _, _, valid = sim.detect()
    assert not (valid & ((ids == 0) | (ids > 100))).any()  # the lap's end lies over the start, unseen
    theta, has_pair = np.zeros(6), np.zeros(6, bool)
    steps = np.zeros(6, int)
    for _ in range(C.MAX_EPISODE_STEPS):
        _, _, term, trunc, info = sim.step(pursuit_angular_velocity(theta, has_pair))
        theta, has_pair = info["theta"], info["has_pair"]
        steps = info["episode_steps"]
        if (term | trunc).all():
            break
    assert (info["progress"] == 1.0).all()
    lap = sim.track(0).length - sim.camera.max_range  # the finish comes into range 8 units before it
    assert (steps * 0.1 > 0.95 * lap).all()


def test_observed_pair_is_that_of_the_returned_observation_also_after_an_auto_reset():
    sim = BatchSim(6, tracks=["0x3", "-30x4"], starts=["L", "C", "R"], seed=0)
    sim.reset()
    has_pair, theta = sim.observed_pair()
    expected = find_pair(*sim.detect())  # no detection noise: the same detections as the reset's
    np.testing.assert_array_equal(has_pair, expected[0])
    np.testing.assert_allclose(theta, expected[3], rtol=1e-6)  # detect() widens float32 to float64
    assert has_pair.all() and theta[0] > 0 > theta[2]  # from the left start the midpoint lies right
    restarted = 0
    for _ in range(200):
        _, _, term, trunc, info = sim.step(pursuit_angular_velocity(theta, has_pair))
        has_pair, theta = sim.observed_pair()
        ended = term | trunc
        np.testing.assert_array_equal(has_pair[~ended], info["has_pair"][~ended])
        np.testing.assert_array_equal(theta[~ended], info["theta"][~ended])
        first = find_pair(*sim.detect())
        np.testing.assert_array_equal(has_pair, first[0])
        np.testing.assert_allclose(theta, first[3], rtol=1e-6)
        restarted += ended.sum()
    assert restarted >= 6  # short tracks: every robot began new episodes along the way
