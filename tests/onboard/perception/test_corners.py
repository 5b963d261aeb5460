"""Edge-line corner refinement: corners of an area-sampled square land on the true corners; a marker
without edges to fit keeps its corners."""

from __future__ import annotations

import cv2
import numpy as np

from onboard.perception.corners import refine_corners_on_edges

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
