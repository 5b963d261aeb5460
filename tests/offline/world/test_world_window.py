"""offline/world/rules.py world_window: the markers that exist for a robot, the window along the track
and the fold-back markers of other parts of the track in reach, as the simulator and the software in
the loop see, hide and hit them."""

import math

import numpy as np
import pytest

from kobuki.emulator import KobukiEmulator
from offline.sil.camera import CAMERA_INTRINSICS, SimCamera
from offline.sil.world import World
from offline.world.camera import CameraModel, see
from offline.world.rules import lap_length, world_window
from offline.world.sim import BatchSim
from offline.world.track import build_track
from onboard import contract as C
from onboard.clocks import VirtualClock
from onboard.perception.detect import MarkerDetector

# Two left hairpins of growing radius: the last leg runs back beside the first, in the same direction.
SPIRAL = "0x2,-180@2x8,-180@4x12,0x10"
# The same after a longer lead-in: the second hairpin crosses it, its marker 41 on the lead-in's path.
CROSSING = "0x5,-180@2x8,-180@4x12,0x10"
RANGE = CameraModel().max_range


def piece_pose(track, piece: int, turn_deg: float = 0.0) -> np.ndarray:
    """x, y, yaw at the start of centre-line piece `piece`, heading along it turned by turn_deg (+ = left)."""
    x, y, dx, dy = track.pieces[:4, piece]
    return np.array([x, y, math.atan2(dy, dx) + math.radians(turn_deg)])


def sim_at(spec: str, pose) -> BatchSim:
    sim = BatchSim(1, tracks=[spec], starts="C", seed=0, autoreset=False)
    sim.reset()
    sim.set_poses([pose])
    return sim


def seen(sim: BatchSim) -> set[int]:
    ids, _, _, valid = sim.detect()
    return set(ids[0][valid[0]].tolist())


def world_at(track, emulator, pose) -> World:
    """A software-in-the-loop world whose robot was carried along the centre line to pose."""
    world = World(track, emulator, VirtualClock(), start="C")
    s, _ = track.project(np.asarray(pose[:2])[None])
    target = int(np.searchsorted(track.centerline_s, s[0], side="right")) - 1
    for piece in [*range(0, target, 4), None]:
        x, y, yaw = pose if piece is None else piece_pose(track, piece)
        emulator.set_pose(x * C.UNIT_LENGTH_M, y * C.UNIT_LENGTH_M, yaw)
        world.clock.sleep_until(world.clock.now() + 0.05)
    return world


def fold_ids(track, piece: int) -> set[int]:
    """Ids of the markers that exist on `piece` outside its window along the track."""
    window = world_window(track, RANGE)
    outside = [m for m in window.markers(piece) if not window.lo[piece] <= m < window.hi[piece]]
    return set(track.marker_ids[outside].tolist())


@pytest.mark.parametrize("spec, piece, turn, far_ids", [
    (SPIRAL, 1, -30, {43, 45, 47, 48}),  # from the first leg, the last leg's markers to the right
    ("180@5x20", 8, -25, {24}),  # across the inside of a tight half circle
])
def test_a_marker_on_another_part_of_the_track_in_view_is_seen_by_the_simulator(spec, piece, turn, far_ids):
    track = build_track(spec)
    sim = sim_at(spec, piece_pose(track, piece, turn))
    assert far_ids <= fold_ids(track, int(sim._vertex[0]))
    assert far_ids <= seen(sim)


def test_the_software_in_the_loop_draws_and_detects_the_far_leg():
    track = build_track(SPIRAL)
    pose = piece_pose(track, 1, -30)
    with KobukiEmulator(stepped=True) as emulator:
        world = world_at(track, emulator, pose)
        assert world.crash is None and {43, 48} <= fold_ids(track, world._vertex)
        assert {43, 48} <= set(track.marker_ids[world.window()].tolist())
        frame = SimCamera(world, CAMERA_INTRINSICS["paper"]).latest()
        detected = {d.id for d in MarkerDetector(CAMERA_INTRINSICS["paper"]).detect(frame.image)}
    assert {43, 48} <= detected
    assert {43, 48} <= seen(sim_at(SPIRAL, pose))


def test_markers_of_other_parts_hide_and_are_hidden_by_those_of_the_window():
    """Rows: window markers W0 at (2, 0) and W1 at (4, 2); fold-back rows F0 at (4, 0), behind W0 from
    the camera at the origin looking along +x, and F1 at (2, 1), in front of W1. Far apart in row order,
    yet each nearer one hides the one behind it."""
    xy = np.array([[2.0, 0.0], [4.0, 2.0], [4.0, 0.0], [2.0, 1.0]])
    face = np.arctan2(-xy[:, 1], -xy[:, 0])  # every face looks at the camera
    bottom = np.full(4, 0.1 - C.MARKER_SIZE_UNITS / 2 - 0.3)
    markers = [a[:, None].astype(np.float32) for a in (*xy.T, np.cos(face), np.sin(face), bottom)]
    pose = np.zeros((1, 3), dtype=np.float32)
    rng = np.random.default_rng(0)
    _, _, visible, _ = see(CameraModel(), markers, pose, range(1, 2), rng, window_rows=2, fold_rows=2)
    np.testing.assert_array_equal(visible[:, 0], [True, False, False, True])
    _, _, alone, _ = see(CameraModel(), markers, pose, range(1, 2), rng)
    assert alone[2, 0]  # as window rows two apart, F0 and W0 were not compared


def test_a_window_marker_hides_one_of_the_far_leg_in_the_simulator():
    # On the half circle, pair 10's right marker (20) lines up in front of pair 20's (40).
    sim = sim_at("180@5x20", [6.768, -5.36, -2.447])
    ids = sim.detect()[0][0]
    assert 40 in fold_ids(sim.track(0), int(sim._vertex[0])) and 40 in ids
    assert 20 in seen(sim) and 40 not in seen(sim)


def test_a_marker_of_another_part_of_the_track_is_hit_in_both_worlds():
    track = build_track(CROSSING)
    sim = BatchSim(1, tracks=[CROSSING], starts="C", seed=0, autoreset=False)
    sim.reset()
    for _ in range(30):  # straight down the lead-in
        *_, info = sim.step(np.zeros(1))
        if info["crashed"][0]:
            break
    pose = sim.poses[0]
    assert info["crashed"][0] and pose[0] == pytest.approx(1.7)  # 0.44 units before marker 41
    assert 41 in fold_ids(track, int(sim._vertex[0]))
    with KobukiEmulator(stepped=True) as emulator:
        world = world_at(track, emulator, pose)
    assert world.crash is not None and world.crash.marker_id == 41


@pytest.mark.parametrize("spec", ["oval-acw", "oval-cw"])
def test_the_ovals_lap_seam_stays_hidden_until_the_lap_ends(spec):
    """The lap's last pairs and the finish marker lie over the start: they exist only at the lap's end,
    and the ovals have no fold-back markers."""
    track = build_track(spec)
    window = world_window(track, RANGE)
    assert lap_length(track) == pytest.approx(track.pair_s[-1]) and window.fold.shape[1] == 0
    at_start = set(track.marker_ids[window.markers(0)].tolist())
    assert at_start == set(range(1, 13))  # pairs 1 to 6; not the finish (0) nor pairs 85 to 90
    at_end = set(track.marker_ids[window.markers(len(window.lo) - 1)].tolist())
    assert at_end == {0}
    for start in "LCR":
        sim = BatchSim(1, tracks=[spec], starts=start, seed=0, autoreset=False)
        sim.reset()
        assert 0 not in sim.detect()[0][0] and seen(sim) <= set(range(1, 13))


def test_open_tracks_have_no_lap():
    assert lap_length(build_track("180@5x20")) is None and lap_length(build_track(SPIRAL)) is None
