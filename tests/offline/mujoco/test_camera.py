"""offline/mujoco/camera.py and scene.py: the MuJoCo D435 against the session's intrinsics and the
markers' known poses, through the project's own detector."""

from __future__ import annotations

import numpy as np
import pytest

from offline.mujoco.camera import SceneRenderer
from offline.mujoco.scene import TrackScene
from offline.sil.camera import CAMERA_INTRINSICS
from offline.world.render import MarkerRenderer, Markers
from offline.world.track import build_track
from onboard import contract as C
from onboard.perception.detect import MarkerDetector, policy_marker_size_m

# Tolerances, for markers up to NEAR_UNITS away (the detector's depth error grows with depth, in the
# fast world's frames as in MuJoCo's): the estimated position within 1 % (across) and 2 % (depth) of
# the depth, the corners within 1 px of the pinhole projection (no multisampling; texture filtering
# moves corners by a fraction of a pixel). Farther markers only within 10 %: the right id, where it is.
NEAR_UNITS = 5.0
ACROSS_TOLERANCE, DEPTH_TOLERANCE, FAR_TOLERANCE = 0.01, 0.02, 0.1
CORNER_TOLERANCE_PX = 1.0


@pytest.fixture(scope="module", params=sorted(CAMERA_INTRINSICS))
def world(request):
    """A straight track's scene, its MuJoCo renderer and the fast renderer's geometry, per camera."""
    intrinsics = CAMERA_INTRINSICS[request.param]
    track = build_track("0x8")
    renderer = SceneRenderer(TrackScene(track, intrinsics))
    yield track, renderer, MarkerRenderer(Markers.of_track(track), intrinsics)
    renderer.close()


def detector(intrinsics):
    return MarkerDetector(intrinsics, marker_size_m=policy_marker_size_m(C.UNIT_LENGTH_M))


def test_detection_recovers_each_markers_known_position_and_id(world):
    track, renderer, geometry = world
    pose = (0.3, -0.2, 0.05)  # off the centre line and turned, so the pairs are not symmetric
    detections = detector(renderer.intrinsics).detect(renderer.render_grey(pose))
    truth = geometry.marker_centres_camera(pose)  # (M, 3) units, camera axes
    rows = {int(i): row for row, i in enumerate(track.marker_ids)}
    assert len(detections) >= 8
    assert sum(truth[rows[d.id], 2] <= NEAR_UNITS for d in detections) >= 4
    for d in detections:
        # A mirrored texture reads as no id or as another marker's, which would sit elsewhere.
        x, _, z = truth[rows[d.id]]
        across, depth = (ACROSS_TOLERANCE, DEPTH_TOLERANCE) if z <= NEAR_UNITS else (FAR_TOLERANCE,) * 2
        assert abs(d.x - x) <= across * z and abs(d.z - z) <= depth * z, d


def test_corners_land_on_the_intrinsics_projection(world):
    track, renderer, geometry = world
    pose = track.start_pose("C")
    corners, ids = detector(renderer.intrinsics).detect_corners(renderer.render_grey(pose))
    projected = geometry._project(geometry.marker_corners_camera(pose))  # (M, 4, 2) px, TL TR BR BL
    depth = geometry.marker_centres_camera(pose)[:, 2]
    rows = [int(np.flatnonzero(track.marker_ids == i)[0]) for i in ids]
    near = [(c, r) for c, r in zip(corners, rows, strict=True) if depth[r] <= NEAR_UNITS]
    assert len(near) >= 6
    for c, row in near:
        assert np.abs(c - projected[row]).max() <= CORNER_TOLERANCE_PX, track.marker_ids[row]


def test_hidden_markers_are_not_drawn_and_the_backs_read_as_nothing(world):
    track, renderer, _ = world
    pose = track.start_pose("C")
    m = Markers.of_track(track)
    shown = np.array([4, 5])  # pair 3
    renderer.markers = Markers(m.ids[shown], m.xy[shown], m.normal_yaw[shown], m.height[shown])
    try:
        ids = {d.id for d in detector(renderer.intrinsics).detect(renderer.render_grey(pose))}
    finally:
        renderer.markers = m
    assert ids == set(track.marker_ids[shown].tolist())
    # From beyond the finish, looking back, every board shows its plain back.
    heading = track.start_pose("C")[2]
    finish = track.finish_xy + np.array([np.cos(heading), np.sin(heading)])
    behind = (finish[0], finish[1], heading + np.pi)
    assert detector(renderer.intrinsics).detect(renderer.render_grey(behind)) == []
