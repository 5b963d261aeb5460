"""The synthetic camera: geometry against projection, clipping, painter's order, effects."""

from __future__ import annotations

import math

import numpy as np
import pytest

from offline.world.render import MarkerRenderer, Markers, TrackRenderer
from offline.world.track import build_track
from onboard.camera.intrinsics import D435_640X480, Intrinsics
from onboard.perception.detect import MarkerDetector


def markers(*rows):
    """rows of (id, x, y, normal_yaw, height)."""
    a = np.array(rows, dtype=np.float64)
    return Markers(a[:, 0].astype(np.int64), a[:, 1:3], a[:, 3], a[:, 4])


def test_marker_lands_where_the_pinhole_model_puts_it():
    intrinsics = Intrinsics.pinhole(640, 480, 500.0, 500.0, 320.0, 240.0)
    renderer = MarkerRenderer(markers((3, 2.0, 0.5, math.pi, 0.3)), intrinsics, camera_height_units=0.3)
    grey = renderer.render((0.0, 0.0, 0.0))[:, :, 0]
    dark = np.argwhere(grey < 60)
    # The black square's centre: 0.5 units left at 2 units ahead -> u = 320 - 500 * 0.25, v = 240.
    assert dark[:, 1].mean() == pytest.approx(320 - 125, abs=0.5)
    assert dark[:, 0].mean() == pytest.approx(240, abs=1.5)  # bits are not symmetric in v
    # Along a row through the top border, the summed darkness is the square's width in pixels.
    row = grey[dark[:, 0].min() + 3, dark[:, 1].min() - 2 : dark[:, 1].max() + 3]
    assert np.sum((255.0 - row) / 255.0) == pytest.approx(500 * 0.1778 / 2.0, abs=0.1)


def test_camera_axes_follow_the_pose():
    renderer = MarkerRenderer(markers((1, 1.0, 2.0, 0.0, 0.3)), camera_height_units=0.3)
    x, y, z = renderer.marker_centres_camera((1.0, 0.0, math.pi / 2))[0]  # looking along +y
    assert (x, y, z) == pytest.approx((0.0, 0.0, 2.0))
    x, y, z = renderer.marker_centres_camera((0.0, 2.0, 0.0))[0]  # marker 1 ahead, level
    assert (x, y, z) == pytest.approx((0.0, 0.0, 1.0))
    x, _, _ = renderer.marker_centres_camera((0.0, 0.0, 0.0))[0]  # marker on the left: negative x
    assert x == pytest.approx(-2.0)


def test_markers_behind_or_across_the_camera_plane_are_skipped():
    nothing = Markers(np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros(0), np.zeros(0))
    background = MarkerRenderer(nothing).render((0.0, 0.0, 0.0))
    scene = markers(
        (1, -1.0, 0.0, 0.0, 0.3),  # behind, facing the camera's back
        (2, 0.0, 0.05, 0.0, 0.3),  # straddling the camera plane, right beside the lens
        (3, 0.02, -0.1, math.pi / 2, 0.3),  # almost on the camera plane
    )
    image = MarkerRenderer(scene).render((0.0, 0.0, 0.0))
    assert np.array_equal(image, background)


def test_painter_order_near_marker_hides_the_far_one():
    near, far = (4, 1.0, 0.0, math.pi, 0.3), (7, 3.0, 0.0, math.pi, 0.3)
    for rows in ((near, far), (far, near)):  # input order must not matter
        image = MarkerRenderer(markers(*rows), camera_height_units=0.3).render((0.0, 0.0, 0.0))
        assert [d.id for d in MarkerDetector(D435_640X480).detect(image)] == [4]


def test_the_back_of_a_board_hides_what_is_behind_it():
    far = (7, 3.0, 0.0, math.pi, 0.3)
    board_back = (4, 1.0, 0.0, 0.0, 0.3)  # faces away from the camera
    image = MarkerRenderer(markers(board_back, far), camera_height_units=0.3).render((0.0, 0.0, 0.0))
    assert MarkerDetector(D435_640X480).detect(image) == []


def test_effects_change_the_image_and_noise_is_seeded():
    renderer = TrackRenderer(build_track("0"))
    pose = (0.0, 0.0, 0.0)
    clean = renderer.render(pose)
    for effects in (
        {"motion_blur_px": 5},
        {"noise_std": 3, "seed": 1},
        {"brightness": -30},
        {"contrast": 0.5},
        {"occluders": [(100, 100, 300, 300)]},
    ):
        assert not np.array_equal(renderer.render(pose, **effects), clean), effects
    assert np.array_equal(
        renderer.render(pose, noise_std=3, seed=5), renderer.render(pose, noise_std=3, seed=5)
    )
    dark = renderer.render(pose, brightness=-60, contrast=0.6)
    assert dark.mean() < clean.mean()


def test_occluder_hides_a_marker():
    renderer = MarkerRenderer(markers((4, 1.5, 0.0, math.pi, 0.3)), camera_height_units=0.3)
    assert len(MarkerDetector(D435_640X480).detect(renderer.render((0.0, 0.0, 0.0)))) == 1
    occluded = renderer.render((0.0, 0.0, 0.0), occluders=[(300, 180, 360, 300)])
    assert MarkerDetector(D435_640X480).detect(occluded) == []


def test_track_renderer_shows_the_track_markers_with_their_heights():
    track = build_track("0")
    renderer = TrackRenderer(track, camera_height_units=0.3)
    _, y, _ = renderer.marker_centres_camera(track.start_pose("C")).T
    # Camera y points down: low markers (0.1) are below the lens (y > 0), high ones (0.5) above.
    heights = track.marker_height
    assert np.all(np.sign(y[heights < 0.3]) > 0) and np.all(np.sign(y[heights > 0.3]) < 0)
    detections = MarkerDetector(renderer.intrinsics).detect(renderer.render(track.start_pose("C")))
    seen = {d.id for d in detections}
    assert len(seen) >= 6 and seen <= set(track.marker_ids.tolist())


def test_track_noise_moves_the_rendered_markers():
    pose = (0.0, 0.0, 0.0)
    plain = TrackRenderer(build_track("0")).render(pose)
    noisy = TrackRenderer(build_track("0", noise=True, seed=2)).render(pose)
    assert not np.array_equal(plain, noisy)
