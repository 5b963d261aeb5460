"""Intrinsics and calibration files: the JSON round trip, clear errors naming the file, the field of view."""

from __future__ import annotations

import json

import numpy as np
import pytest

from onboard.camera.intrinsics import D435_640X480, Intrinsics, load_calibration, save_calibration
from onboard.errors import ConfigError


def test_calibration_round_trip(tmp_path):
    path = tmp_path / "calibration.json"
    save_calibration(D435_640X480, path)
    loaded = load_calibration(path)
    assert (loaded.width, loaded.height) == (640, 480)
    assert np.array_equal(loaded.camera_matrix, D435_640X480.camera_matrix)
    assert json.loads(path.read_text())["camera_matrix"][0] == [612.4, 0.0, 314.3]


@pytest.mark.parametrize(
    "content,message",
    [
        ("{not json", "not valid JSON"),
        ("[1, 2]", "JSON object"),
        ('{"width": 640, "height": 480, "camera_matrix": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}', "dist_coeffs"),
        (
            '{"width": 640, "height": 480, "camera_matrix": [[1, 0], [0, 1]], '
            '"dist_coeffs": [0, 0, 0, 0, 0]}',
            "3x3",
        ),
        ('{"width": 640, "height": 480, "camera_matrix": "x", "dist_coeffs": [0, 0, 0, 0, 0]}', "numbers"),
        (
            '{"width": 640, "height": 480, "camera_matrix": [[-5, 0, 1], [0, 5, 1], [0, 0, 1]], '
            '"dist_coeffs": [0, 0, 0, 0, 0]}',
            "fx, fy > 0",
        ),
        (
            '{"width": 640.5, "height": 480, "camera_matrix": [[5, 0, 1], [0, 5, 1], [0, 0, 1]], '
            '"dist_coeffs": [0, 0, 0, 0, 0]}',
            "integers",
        ),
        (
            '{"width": 640, "height": 480, "camera_matrix": [[5, 0, 1], [0, 5, 1], [0, 0, 1]], '
            '"dist_coeffs": [0, 0, 0]}',
            "5 numbers",
        ),
    ],
)
def test_bad_calibration_file_is_a_config_error_naming_the_file(tmp_path, content, message):
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.raises(ConfigError, match=message) as caught:
        load_calibration(path)
    assert str(path) in str(caught.value)


def test_missing_calibration_file(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_calibration(tmp_path / "nope.json")


def test_intrinsics_field_of_view():
    assert np.degrees(D435_640X480.hfov_rad) == pytest.approx(55.2, abs=0.3)
    assert Intrinsics.pinhole(640, 480, 320.0, 320.0, 320.0, 240.0).hfov_rad == pytest.approx(np.pi / 2)


def test_focal_lengths_and_principal_point_read_the_camera_matrix():
    i = Intrinsics.pinhole(320, 240, 300.0, 310.0, 160.5, 119.5)
    assert (i.fx, i.fy, i.cx, i.cy) == (300.0, 310.0, 160.5, 119.5)
    assert i.camera_matrix.tolist() == [[300.0, 0.0, 160.5], [0.0, 310.0, 119.5], [0.0, 0.0, 1.0]]
