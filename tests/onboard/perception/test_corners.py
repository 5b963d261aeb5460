"""Edge-line corner refinement: corners of an area-sampled square land on the true corners; a marker
without edges to fit keeps its corners."""

from __future__ import annotations

import math

import cv2
import numpy as np

from offline.world.render import MarkerRenderer, Markers
from onboard.camera.intrinsics import D435_640X480
from onboard.perception.corners import dark_inside, refine_corners_on_edges
from onboard.perception.detect import MarkerDetector

SUPERSAMPLE = 16


def square_image(corners: np.ndarray, size=(160, 120)) -> np.ndarray:
    """A black quadrilateral on white, area-sampled as a camera pixel integrates light (pixel centres
    at integer coordinates)."""
    big = np.full((size[1] * SUPERSAMPLE, size[0] * SUPERSAMPLE), 230, np.uint8)
    scaled = np.round(((corners + 0.5) * SUPERSAMPLE - 0.5) * 256).astype(np.int32)
    cv2.fillConvexPoly(big, scaled, 20, shift=8)  # vertices with 8 fractional bits
    return cv2.resize(big, size, interpolation=cv2.INTER_AREA)


def test_refined_corners_land_on_the_true_corners():
    truth = np.array([[50.0, 30.0], [110.0, 34.0], [106.0, 92.0], [47.0, 88.0]])  # TL TR BR BL
    image = square_image(truth)
    start = truth + np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])  # 1.4 px inside
    (refined,) = refine_corners_on_edges(image, start[None], cells=6)
    assert np.linalg.norm(refined - truth, axis=1).max() < 0.2


def test_a_marker_without_edges_keeps_its_corners():
    flat = np.full((120, 160), 128, np.uint8)
    corners = np.array([[[50.0, 30.0], [110.0, 30.0], [110.0, 90.0], [50.0, 90.0]]])
    assert np.array_equal(refine_corners_on_edges(flat, corners, cells=6), corners)


def test_a_near_markers_pad_outline_is_refined_to_its_border_or_refused():
    # Near markers: ArUco may report the white pad's outline (the same id, 12.5 % too big, which reads
    # as 11 % too near). The refinement reaches the black border; an outline left as it is is refused.
    markers = Markers(np.array([97]), np.array([[0.95, 0.1]]), np.array([math.pi + 0.35]), np.array([0.3]))
    renderer = MarkerRenderer(markers, D435_640X480)
    grey = renderer.render_grey((0.0, 0.0, 0.0))
    detector = MarkerDetector(D435_640X480)
    raw, _, _ = detector._detector.detectMarkers(grey)
    outline = raw[0].reshape(1, 4, 2).astype(np.float64)
    truth = renderer._project(renderer.marker_corners_camera((0.0, 0.0, 0.0)))[0]
    assert cv2.norm(outline[0, 0] - outline[0, 2]) / cv2.norm(truth[0] - truth[2]) > 1.1  # the pad's
    assert not dark_inside(grey, outline, 6)[0]
    refined = refine_corners_on_edges(grey, outline, 6)
    assert dark_inside(grey, refined, 6)[0]
    assert np.abs(refined[0] - truth).max() < 0.3
    (found,) = detector.detect(grey)
    z = renderer.marker_centres_camera((0.0, 0.0, 0.0))[0, 2]
    assert abs(found.z - z) / z < 0.005
