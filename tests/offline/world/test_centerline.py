"""The one centre-line projection, progress, world window and crash rule, as the simulator and the
software in the loop both use them."""

import math

import numpy as np
import pytest

from kobuki.emulator import KobukiEmulator
from offline.sil.world import World
from offline.world.centerline import near_pieces, pairs_passed, project
from offline.world.rules import crash_rule, world_window
from offline.world.sim import BatchSim
from offline.world.track import build_track
from onboard import contract as C
from onboard.clocks import VirtualClock


def test_project_finds_the_nearest_point_and_its_arc_length():
    track = build_track("straight")
    every = np.arange(track.pieces.shape[1])[:, None]
    piece, s, distance = project(track.pieces, every, np.array([3.1]), np.array([0.4]))
    assert s[0] == pytest.approx(3.1) and distance[0] == pytest.approx(0.4)
    assert track.centerline_s[piece[0]] <= s[0] <= track.centerline_s[piece[0] + 1]


def test_near_pieces_stay_on_the_track():
    first, last = np.zeros(3, dtype=int), np.full(3, 20)
    candidates = near_pieces(np.arange(-1, 3), np.array([0, 10, 20]), first, last)
    np.testing.assert_array_equal(candidates[:, 0], [0, 0, 1, 2])
    np.testing.assert_array_equal(candidates[:, 2], [19, 20, 20, 20])


@pytest.mark.parametrize("spec", ["oval-acw", "-90,45", "180@0.5x30"])
def test_pairs_passed_counts_the_pair_midpoints_behind_an_arc_length(spec):
    track = build_track(spec)
    s = np.linspace(0.0, track.length, 4001)
    piece = np.clip(np.searchsorted(track.centerline_s, s, side="right") - 1, 0, track.pieces.shape[1] - 1)
    counted = pairs_passed(track.passed_at_piece, track.next_pair_s, piece, s)
    np.testing.assert_array_equal(counted, np.searchsorted(track.pair_s, s + 1e-9, side="right"))


def test_crash_rule_takes_the_nearest_marker_of_the_window():
    distance2 = np.array([[0.36, 4.0], [0.24, 0.26], [9.0, 1.0]])
    nearest, nearest2, crashed = crash_rule(distance2)
    np.testing.assert_array_equal(nearest, [1, 1])
    np.testing.assert_allclose(nearest2, [0.24, 0.26])
    np.testing.assert_array_equal(crashed, [True, False])
    assert C.CRASH_DISTANCE_UNITS == 0.5


@pytest.mark.parametrize("spec, start", [
    ("oval-acw", "L"), ("-90,45", "R"), ("right", "C"),
    ("180@5x20", "C"), ("0x5,-135@6x20,60@14", "R"), ("0x5,-180@2x8,-180@4x12,0x10", "C"),  # fold back
])
def test_the_software_in_the_loop_and_the_simulator_agree_on_a_pose(spec, start):
    """Along a drive: the same piece, arc length, progress, markers that exist and crash answer in both."""
    track = build_track(spec)
    sim = BatchSim(1, tracks=[spec], starts=start, seed=0, autoreset=False)
    sim.reset()
    window = world_window(track, sim.camera.max_range)
    with KobukiEmulator(stepped=True) as emulator:
        world = World(track, emulator, VirtualClock(), start=start)
        for step in range(60):
            obs, r, terminated, truncated, info = sim.step(np.array([0.3 * math.sin(step / 7)]))
            x, y, yaw = sim.poses[0]
            emulator.set_pose(x * C.UNIT_LENGTH_M, y * C.UNIT_LENGTH_M, yaw)
            world.clock.sleep_until(world.clock.now() + 0.05)
            assert world._vertex == sim._vertex[0]
            assert world.s == pytest.approx(sim._s[0], abs=1e-9)
            assert world.progress() == pytest.approx(info["progress"][0])
            np.testing.assert_array_equal(world.window(), window.markers(world._vertex))
            sim_ids = sim.detect()[0][0]
            assert sorted(sim_ids[sim_ids >= 0]) == sorted(track.marker_ids[world.window()])
            assert (world.crash is not None) == bool(info["crashed"][0])
            if terminated[0] or truncated[0]:
                break
