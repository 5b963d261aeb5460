"""Scenes for the perception tests: hand-placed markers rendered by the synthetic camera, and views
of a ChArUco calibration board."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from offline.world.render import MarkerRenderer, Markers
from onboard.camera.intrinsics import D435_640X480


@pytest.fixture
def one_marker():
    """one_marker(id, x, y, height=0.3, normal_yaw=pi): one marker at world (x, y) units, facing -x."""

    def make(marker_id: int, x: float, y: float, *, height: float = 0.3, normal_yaw: float = math.pi):
        return Markers(np.array([marker_id]), np.array([[x, y]]), np.array([normal_yaw]), np.array([height]))

    return make


@pytest.fixture
def render_markers():
    """render(markers, pose, intrinsics=D435, **options) -> (image, renderer)."""

    def render(markers, pose=(0.0, 0.0, 0.0), intrinsics=D435_640X480, effects=None, **options):
        renderer = MarkerRenderer(markers, intrinsics, **options)
        return renderer.render(pose, **(effects or {})), renderer

    return render



@pytest.fixture
def charuco_views():
    """charuco_views(folder, count=12, seed=0): 640x480 PNG views of the default calibration board
    (7x5 squares of 30 mm, 22 mm DICT_5X5_100 markers) through D435_640X480 from varied poses."""

    def render(folder, count=12, seed=0):
        board = cv2.aruco.CharucoBoard(
            (7, 5), 0.030, 0.022, cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_100)
        )
        px_per_square = 120
        texture = board.generateImage((7 * px_per_square, 5 * px_per_square), marginSize=0)
        s = 0.030 / px_per_square  # texture pixel (centres at integers) -> board m, origin top-left, y down
        to_board = np.array([[s, 0, 0.5 * s], [0, s, 0.5 * s], [0, 0, 1]])
        centre = np.array([0.105, 0.075, 0.0])
        rng = np.random.default_rng(seed)
        folder.mkdir()
        for k in range(count):
            rvec = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3)])
            rotation, _ = cv2.Rodrigues(rvec)
            t = np.array([rng.uniform(-0.08, 0.08), rng.uniform(-0.05, 0.05), rng.uniform(0.35, 0.6)])
            t = t - rotation @ centre  # the board's centre at t
            plane_to_image = D435_640X480.camera_matrix @ np.column_stack([rotation[:, 0], rotation[:, 1], t])
            frame = cv2.warpPerspective(
                texture, plane_to_image @ to_board, (640, 480), flags=cv2.INTER_AREA, borderValue=160
            )
            cv2.imwrite(str(folder / f"view_{k:02d}.png"), cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR))
        return folder

    return render
