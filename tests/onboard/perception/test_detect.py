"""MarkerDetector on rendered markers at known poses: pose, axes, units, guards."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from offline.world.render import MarkerRenderer, Markers, TrackRenderer
from offline.world.track import build_track
from onboard import contract as C
from onboard.camera.intrinsics import D435_640X480, Intrinsics
from onboard.errors import ConfigError, RacerError
from onboard.perception.detect import Detection, FrameSizeError, MarkerDetector, marker_object_points
from onboard.perception.state import build_state, detections_to_arrays


def test_fronto_parallel_centred_marker_gives_a_finite_exact_pose(render_markers, one_marker):
    # Camera at the marker's height, marker straight ahead and square to the optical axis; a principal
    # point on the exact image centre makes the projected marker perfectly symmetric.
    intrinsics = Intrinsics.pinhole(640, 480, 600.0, 600.0, 319.5, 239.5)
    markers = one_marker(5, 1.0, 0.0, height=0.3)
    image, renderer = render_markers(markers, intrinsics=intrinsics, camera_height_units=0.3)
    (d,) = MarkerDetector(intrinsics).detect(image)
    assert d.id == 5
    assert all(math.isfinite(v) for v in (d.x, d.z, d.x_m, d.z_m, d.reproj_px))
    assert d.z == pytest.approx(1.0, rel=0.005)
    assert abs(d.x) < 0.002


def test_exact_fronto_parallel_corners_solve_finite():
    intrinsics = Intrinsics.pinhole(640, 480, 600.0, 600.0, 320.0, 240.0)
    detector = MarkerDetector(intrinsics)
    h = detector.marker_size_m / 2 * 600.0 / 0.5  # half side in px at 0.5 m
    corners = np.array([[320 - h, 240 - h], [320 + h, 240 - h], [320 + h, 240 + h], [320 - h, 240 + h]])
    tvec, error = detector.solve_pose(corners)
    assert np.all(np.isfinite(tvec)) and tvec == pytest.approx([0.0, 0.0, 0.5], abs=1e-6)
    assert error < 1e-6


def test_a_pose_facing_away_is_refused():
    # The corners a marker would show if its printed face looked away from the camera (seen mirrored):
    # the only poses that fit them face away, which no printed marker can show.
    detector = MarkerDetector(D435_640X480)
    k = D435_640X480.camera_matrix
    obj = marker_object_points(detector.marker_size_m)
    facing_away = obj @ np.diag([1.0, 1.0, 1.0]) + [0.1, 0.0, 1.0]  # marker +z along the camera's +z
    px = (facing_away[:, :2] / facing_away[:, 2:]) * [k[0, 0], k[1, 1]] + [k[0, 2], k[1, 2]]
    assert detector.solve_pose(px) is None


def test_a_marker_facing_away_is_not_detected(render_markers, one_marker):
    image, _ = render_markers(one_marker(5, 1.2, 0.0, normal_yaw=0.0))
    assert MarkerDetector(D435_640X480).detect(image) == []


@pytest.mark.parametrize("corners", [np.full((4, 2), 100.0), np.full((4, 2), np.nan), np.zeros((4, 2))])
def test_degenerate_corners_give_no_pose(corners):
    assert MarkerDetector(D435_640X480).solve_pose(corners) is None


def test_marker_on_the_left_has_negative_x(render_markers):
    # World +y is the robot's left at yaw 0; ids 1 (left) and 2 (right) as on the track.
    markers = Markers(
        np.array([1, 2]),
        np.array([[2.0, 0.5], [2.0, -0.5]]),
        np.array([math.pi, math.pi]),
        np.array([0.3, 0.3]),
    )
    image, _ = render_markers(markers)
    by_id = {d.id: d for d in MarkerDetector(D435_640X480).detect(image)}
    assert by_id[1].x == pytest.approx(-0.5, abs=0.01)
    assert by_id[2].x == pytest.approx(0.5, abs=0.01)
    assert by_id[1].z == pytest.approx(2.0, rel=0.01)


def test_turned_robot_sees_marker_ahead_on_the_right(render_markers, one_marker):
    # Robot at the origin facing +y (yaw 90 deg): a marker at world (0.5, 2) is 0.5 to its right.
    image, _ = render_markers(one_marker(9, 0.5, 2.0, normal_yaw=-math.pi / 2), pose=(0.0, 0.0, math.pi / 2))
    (d,) = MarkerDetector(D435_640X480).detect(image)
    assert d.x == pytest.approx(0.5, abs=0.01) and d.z == pytest.approx(2.0, rel=0.01)


def test_units_follow_unit_length_and_marker_size(render_markers, one_marker):
    image, _ = render_markers(one_marker(3, 1.5, -0.3))  # 1 unit = 0.85 m, marker 0.1778 units
    default = MarkerDetector(D435_640X480).detect(image)[0]
    assert default.z == pytest.approx(1.5, rel=0.01)
    assert default.z_m == pytest.approx(default.z * C.UNIT_LENGTH_M)
    assert default.x_m == pytest.approx(default.x * C.UNIT_LENGTH_M)
    # The same print measured as a 0.1778 m marker with 1 m units: metres and units agree.
    metres = MarkerDetector(D435_640X480, marker_size_m=0.1778, unit_length_m=1.0).detect(image)[0]
    assert metres.z == metres.z_m == pytest.approx(1.5, rel=0.01)
    # A detector told the marker is twice as big reads twice the distance.
    doubled = MarkerDetector(D435_640X480, marker_size_m=2 * 0.1778 * 0.85).detect(image)[0]
    assert doubled.z == pytest.approx(2 * default.z, rel=1e-6)


def test_frame_size_must_match_the_calibration(render_markers, one_marker):
    image, _ = render_markers(one_marker(3, 1.5, 0.0))
    detector = MarkerDetector(Intrinsics.pinhole(848, 480, 612.0, 612.0, 424.0, 240.0))
    with pytest.raises(FrameSizeError, match="640x480.*848x480") as caught:
        detector.detect(image)
    assert isinstance(caught.value, ValueError) and isinstance(caught.value, RacerError)


def test_unknown_dictionary_is_a_config_error():
    with pytest.raises(ConfigError, match="DICT_4X4_1000"):
        MarkerDetector(D435_640X480, dictionary="DICT_NOPE")


def test_other_dictionary(render_markers, one_marker):
    image, _ = render_markers(one_marker(42, 1.2, 0.1), dictionary="DICT_6X6_250")
    assert [d.id for d in MarkerDetector(D435_640X480, dictionary="DICT_6X6_250").detect(image)] == [42]
    assert 42 not in [d.id for d in MarkerDetector(D435_640X480).detect(image)]


def test_noise_frames_give_only_finite_detections():
    rng = np.random.default_rng(0)
    detector = MarkerDetector(D435_640X480)
    for _ in range(5):
        image = rng.integers(0, 256, size=(480, 640, 3), dtype=np.uint8)
        for d in detector.detect(image):
            assert all(math.isfinite(v) for v in (d.x, d.z, d.x_m, d.z_m, d.reproj_px))


@pytest.mark.parametrize("spec,start", [("0,-90", "C"), ("90", "L"), ("oval-acw", "R")])
def test_track_markers_within_3m_meet_the_accuracy_goal(spec, start):
    track = build_track(spec, noise=True, seed=3)
    renderer = TrackRenderer(track)
    detector = MarkerDetector(renderer.intrinsics)
    x0, y0, yaw0 = track.start_pose(start)
    checked = 0
    for step, turn in ((0.0, 0.0), (1.3, 0.2), (2.6, -0.25)):
        pose = (x0 + step * math.cos(yaw0), y0 + step * math.sin(yaw0), yaw0 + turn)
        truth = renderer.marker_centres_camera(pose)
        row = {int(i): j for j, i in enumerate(track.marker_ids)}
        for d in detector.detect(renderer.render(pose)):
            tx, _, tz = truth[row[d.id]]
            if tz * C.UNIT_LENGTH_M <= 3.0:
                assert abs(d.z - tz) <= 0.02 * tz
                assert abs(d.x - tx) <= 0.012
                checked += 1
    assert checked >= 4


def test_detections_build_the_policy_state(render_markers):
    markers = Markers(
        np.array([1, 2, 0]),
        np.array([[2.0, 0.7], [1.5, -0.7], [3.0, 0.0]]),
        np.array([math.pi] * 3),
        np.array([0.3, 0.3, 0.3]),
    )
    image, _ = render_markers(markers)
    detections = MarkerDetector(D435_640X480).detect(image)
    assert all(isinstance(d, Detection) for d in detections) and {d.id for d in detections} == {0, 1, 2}
    state = build_state(*detections_to_arrays(detections))[0]
    # Nearest first (id 2 at z 1.5, then id 1 at 2.0); the finish marker is not in the state.
    assert state[:4] == pytest.approx([0.7, 1.5, -0.7, 2.0], abs=0.02)
    assert list(state[4:]) == [C.PAD_X, C.PAD_Z] * 4


def test_renderer_and_detector_agree_on_a_distorted_camera(render_markers, one_marker):
    k = D435_640X480.camera_matrix
    intrinsics = Intrinsics(640, 480, k, np.array([0.05, -0.02, 0.0, 0.0, 0.0]))
    image, renderer = render_markers(one_marker(7, 1.5, 0.4), intrinsics=intrinsics)
    (d,) = MarkerDetector(intrinsics).detect(image)
    tx, _, tz = renderer.marker_centres_camera((0.0, 0.0, 0.0))[0]
    assert d.z == pytest.approx(tz, rel=0.01) and d.x == pytest.approx(tx, abs=0.01)


def test_marker_renderer_accepts_plain_arrays():
    renderer = MarkerRenderer(
        Markers(np.array([4]), np.array([[1.0, 0.0]]), np.array([math.pi]), np.array([0.3]))
    )
    assert renderer.render((0.0, 0.0, 0.0)).shape == (480, 640, 3)


@pytest.mark.parametrize("conversion", [None, cv2.COLOR_BGR2GRAY, cv2.COLOR_BGR2BGRA])
def test_bgr_grey_and_bgra_frames_give_the_same_pose(render_markers, one_marker, conversion):
    image, _ = render_markers(one_marker(3, 1.5, 0.2))
    frame = image if conversion is None else cv2.cvtColor(image, conversion)
    (d,) = MarkerDetector(D435_640X480).detect(frame)
    assert d.id == 3 and d.z == pytest.approx(1.5, rel=0.01)


@pytest.mark.parametrize("distance_m,yaw_deg", [(0.6, 0.0), (1.2, 30.0), (2.0, -40.0), (2.8, 15.0)])
def test_pose_on_a_plain_perspective_warp(distance_m, yaw_deg):
    # A frame made the way OpenCV's own ArUco tests make one (project the corners at a known pose,
    # warp the marker image over the whole frame), independent of offline/world/render.py.
    k = D435_640X480.camera_matrix
    size_m = 0.1778 * 0.85
    marker = cv2.aruco.generateImageMarker(
        cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_1000), 23, 240
    )
    padded = cv2.copyMakeBorder(marker, 30, 30, 30, 30, cv2.BORDER_CONSTANT, value=255)
    pad_m = size_m * padded.shape[0] / marker.shape[0]
    yaw = math.radians(yaw_deg)
    # Marker frame: +z out of the face toward the camera, turned about the vertical (camera y) axis.
    rotation = np.array([[math.cos(yaw), 0, math.sin(yaw)], [0, 1, 0], [-math.sin(yaw), 0, math.cos(yaw)]])
    rotation = rotation @ np.diag([1.0, -1.0, -1.0])
    tvec = np.array([0.15 * distance_m, 0.05, distance_m])
    pad_corners = marker_object_points(pad_m)
    projected, _ = cv2.projectPoints(pad_corners, cv2.Rodrigues(rotation)[0], tvec, k, np.zeros(5))
    n = padded.shape[0]
    source = np.float32([[-0.5, -0.5], [n - 0.5, -0.5], [n - 0.5, n - 0.5], [-0.5, n - 0.5]])
    homography = cv2.getPerspectiveTransform(source, projected.reshape(4, 2).astype(np.float32))
    frame = cv2.warpPerspective(padded, homography, (640, 480), flags=cv2.INTER_LINEAR, borderValue=120)
    (d,) = MarkerDetector(D435_640X480, marker_size_m=size_m, unit_length_m=1.0).detect(frame)
    assert d.id == 23
    assert d.z_m == pytest.approx(distance_m, rel=0.01)
    assert d.x_m == pytest.approx(tvec[0], abs=0.01)


def test_ids_beyond_max_id_are_dropped(render_markers):
    scene = Markers(
        np.array([5, 432]), np.array([[1.5, 0.3], [1.5, -0.3]]), np.array([math.pi] * 2), np.array([0.3, 0.3])
    )
    image, _ = render_markers(scene)
    assert sorted(d.id for d in MarkerDetector(D435_640X480).detect(image)) == [5, 432]
    assert [d.id for d in MarkerDetector(D435_640X480, max_id=180).detect(image)] == [5]


def test_a_grey_plane_seen_as_bgr_detects_as_the_grey_and_the_colour_image(render_markers):
    scene = Markers(
        np.array([5, 8]), np.array([[1.5, 0.3], [2.5, -0.4]]), np.array([math.pi] * 2), np.array([0.3, 0.1])
    )
    image, renderer = render_markers(scene, effects={"noise_std": 2.0, "seed": 3})
    grey = renderer.render_grey((0.0, 0.0, 0.0), noise_std=2.0, seed=3)
    assert np.array_equal(image, cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR))
    view = np.broadcast_to(grey[:, :, None], image.shape)  # the sim camera's frames, no copy
    detector = MarkerDetector(D435_640X480)
    expected = detector.detect(image)
    assert sorted(d.id for d in expected) == [5, 8]
    assert detector.detect(view) == expected == detector.detect(grey)


def test_the_daemons_detector_takes_the_marker_size_from_the_config_or_the_track_unit():
    from onboard.config import load_config
    from onboard.perception.detect import build_detector, policy_marker_size_m

    assert policy_marker_size_m(0.5) == C.MARKER_SIZE_UNITS * 0.5
    built = build_detector(load_config(None), D435_640X480, unit_length_m=0.5)
    assert built.marker_size_m == policy_marker_size_m(0.5) and built.unit_length_m == 0.5
    assert built.max_id is None
    config = load_config(None, {"camera.marker_size_m": 0.1, "run.pairs": 6})
    sized = build_detector(config, D435_640X480, 0.5)
    assert sized.marker_size_m == 0.1 and sized.max_id == 12
