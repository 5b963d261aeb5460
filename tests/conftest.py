"""Scenes for the perception tests: hand-placed markers rendered by the synthetic camera."""

from __future__ import annotations

import math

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
