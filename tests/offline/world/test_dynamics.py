"""The simulator under conditions: kobuki_core's limiter on a step response, latency delaying the
observation and not the crash rule, and ideal conditions moving exactly as without them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from offline.world.conditions import FULL_SPEED_M_S, Dynamics, arc, conditions
from offline.world.rules import STEP_S
from offline.world.sim import BatchSim
from onboard import contract as C

LIMITED_ONLY = dataclasses.replace(conditions("ideal"), name="limited", acceleration_limits=True)


def latency_only(ms: float):
    return dataclasses.replace(conditions("ideal"), name="late", latency_ms=(ms, ms))


def test_ideal_conditions_are_no_dynamics():
    assert Dynamics.of("ideal", 4) is None
    assert Dynamics.of("lab", 4) is not None


def test_a_step_response_climbs_at_kobuki_cores_limits():
    """From rest the forward speed climbs 0.5 m/s^2 (0.1 m/s per 0.2 s step) to the training speed,
    and a step in w climbs 3.5 rad/s^2 and falls 4.2 rad/s^2."""
    dynamics = Dynamics(LIMITED_ONLY, 1)
    pose = np.zeros((1, 3))
    dynamics.start_episodes(np.array([0]), pose, np.random.default_rng(0))
    speeds = []
    for _ in range(6):
        dynamics.move(pose, np.array([1.0]))
        speeds.append(dynamics.v_m_s[0])
    assert speeds == pytest.approx([0.1, 0.2, 0.3, 0.4, FULL_SPEED_M_S, FULL_SPEED_M_S])
    assert dynamics.w_rad_s[0] == pytest.approx(1.0)  # 0.7 rad/s after one step, 1.0 after two
    dynamics.move(pose, np.array([-1.0]))
    assert dynamics.w_rad_s[0] == pytest.approx(1.0 - 4.2 * STEP_S)
    # The first step moved at the mean of 0 and 0.1 m/s: 0.01 m.
    first = Dynamics(LIMITED_ONLY, 1)
    start = np.zeros((1, 3))
    first.start_episodes(np.array([0]), start, np.random.default_rng(0))
    first.move(start, np.array([0.0]))
    assert start[0, 0] == pytest.approx(0.05 * STEP_S / C.UNIT_LENGTH_M)


def test_latency_shows_the_camera_an_earlier_pose_on_the_same_arc():
    dynamics = Dynamics(latency_only(80.0), 1)
    pose = np.array([[0.0, 0.0, 0.3]])
    start = pose.copy()
    dynamics.start_episodes(np.array([0]), pose, np.random.default_rng(0))
    dynamics.move(pose, np.array([0.5]))
    v = C.LINEAR_SPEED_UNITS_S
    assert pose == pytest.approx(arc(start, v, 0.5, STEP_S))
    assert dynamics.capture_pose == pytest.approx(arc(start, v, 0.5, STEP_S - 0.08))


def run(sim, w, steps):
    sim.reset(seed=0)
    seen, poses = [], []
    for _ in range(steps):
        obs, _, terminated, _, info = sim.step(np.full(sim.num_envs, w))
        seen.append(obs.copy())
        poses.append(sim.poses)
    return np.array(seen), np.array(poses)


def test_latency_delays_the_observation_not_the_motion():
    ideal = BatchSim(1, tracks=["0x10"], starts="C", seed=0, autoreset=False)
    late = BatchSim(1, tracks=["0x10"], starts="C", seed=0, autoreset=False, conditions=latency_only(100.0))
    seen_ideal, poses_ideal = run(ideal, 0.0, 5)
    seen_late, poses_late = run(late, 0.0, 5)
    assert poses_late == pytest.approx(poses_ideal)  # the robot is where it would be
    # Straight ahead the markers come 0.05 units (half a step) less close: z is larger by that.
    z = slice(1, None, 2)
    # (From the second step: on the first, the nearest pair is still in the lagging camera's view.)
    assert seen_late[1:, 0, z] - seen_ideal[1:, 0, z] == pytest.approx(0.05, abs=1e-4)


def test_the_crash_rule_takes_the_true_pose():
    """A step that ends within the crash distance of a marker crashes, although the lagging camera's
    pose (0.12 s before the step's end) is still outside it."""
    from onboard.perception.state import C as contract

    sim = BatchSim(1, tracks=["0x10"], starts="C", seed=0, autoreset=False, conditions=latency_only(120.0))
    sim.reset(seed=0)
    _, xy, _ = sim.marker_positions(0)
    marker = xy[4]
    before = contract.CRASH_DISTANCE_UNITS + 0.05  # one step is 0.1 units
    sim.set_poses([[marker[0] - before, marker[1], 0.0]])
    _, _, terminated, _, info = sim.step(np.zeros(1))
    assert terminated[0] and info["crashed"][0]
    seen_distance = before - C.LINEAR_SPEED_UNITS_S * (STEP_S - 0.12)
    assert seen_distance > contract.CRASH_DISTANCE_UNITS
    assert np.hypot(*(sim.poses[0, :2] - marker)) < contract.CRASH_DISTANCE_UNITS


def test_every_condition_runs_and_draws_per_robot():
    for name in ("lab", "dim", "bright", "random"):
        sim = BatchSim(8, tracks=["0x10"], starts="C", seed=1, autoreset=False, conditions=name)
        sim.reset(seed=1)
        samples = sim._dynamics.samples
        assert len({s.latency_ms for s in samples}) == (1 if conditions(name).latency_ms[0] ==
                                                        conditions(name).latency_ms[1] else 8)
        for _ in range(3):
            sim.step(np.zeros(8))
