"""`racer calibrate`: intrinsics recovered from rendered ChArUco views; the board printout; errors."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from onboard.camera.intrinsics import load_calibration
from onboard.cli import main as racer

TRUE_K = np.array([[612.4, 0.0, 314.3], [0.0, 610.7, 237.8], [0.0, 0.0, 1.0]])


def render_board_views(folder, count=12, seed=0):
    """Views of the default board (7x5 squares of 30 mm) through TRUE_K from varied poses."""
    board = cv2.aruco.CharucoBoard(
        (7, 5), 0.030, 0.022, cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_100)
    )
    px_per_square = 120
    texture = board.generateImage((7 * px_per_square, 5 * px_per_square), marginSize=0)
    s = 0.030 / px_per_square  # texture pixel (centres at integers) -> board metres, origin top-left, y down
    to_board = np.array([[s, 0, 0.5 * s], [0, s, 0.5 * s], [0, 0, 1]])
    centre = np.array([0.105, 0.075, 0.0])
    rng = np.random.default_rng(seed)
    folder.mkdir()
    for k in range(count):
        rvec = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3)])
        rotation, _ = cv2.Rodrigues(rvec)
        t = np.array([rng.uniform(-0.08, 0.08), rng.uniform(-0.05, 0.05), rng.uniform(0.35, 0.6)])
        t = t - rotation @ centre  # the board's centre at t
        plane_to_image = TRUE_K @ np.column_stack([rotation[:, 0], rotation[:, 1], t])
        frame = cv2.warpPerspective(
            texture, plane_to_image @ to_board, (640, 480), flags=cv2.INTER_AREA, borderValue=160
        )
        cv2.imwrite(str(folder / f"view_{k:02d}.png"), cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR))


def test_calibration_from_a_folder_recovers_the_intrinsics(tmp_path, capsys):
    render_board_views(tmp_path / "views")
    out = tmp_path / "calibration.json"
    assert racer(["calibrate", "--camera", f"replay:{tmp_path / 'views'}", "--out", str(out)]) == 0
    report = capsys.readouterr().out
    assert "RMS reprojection error" in report
    intrinsics = load_calibration(out)
    assert (intrinsics.width, intrinsics.height) == (640, 480)
    assert intrinsics.fx == pytest.approx(612.4, rel=0.01) and intrinsics.fy == pytest.approx(610.7, rel=0.01)
    assert intrinsics.cx == pytest.approx(314.3, abs=4) and intrinsics.cy == pytest.approx(237.8, abs=4)
    assert set(json.loads(out.read_text())) == {"width", "height", "camera_matrix", "dist_coeffs"}


def test_too_few_views_is_a_clear_error(tmp_path, capsys):
    render_board_views(tmp_path / "views", count=2)
    assert (
        racer(["calibrate", "--camera", f"replay:{tmp_path / 'views'}", "--out", str(tmp_path / "c.json")])
        == 1
    )
    assert "found in 2 views" in capsys.readouterr().err
    assert not (tmp_path / "c.json").exists()


def test_print_board_decodes_as_the_board(tmp_path):
    out = tmp_path / "board.png"
    assert racer(["calibrate", "--print-board", "--out", str(out), "--dpi", "100"]) == 0
    image = cv2.imread(str(out), cv2.IMREAD_GRAYSCALE)
    margin = round(10 * 100 / 25.4)
    assert image.shape == (round(150 * 100 / 25.4) + 2 * margin, round(210 * 100 / 25.4) + 2 * margin)
    board = cv2.aruco.CharucoBoard(
        (7, 5), 0.030, 0.022, cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_100)
    )
    corners, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(image)
    assert len(ids) == 6 * 4  # every inner corner of 7x5 squares


def test_board_options_are_checked(tmp_path, capsys):
    assert racer(["calibrate", "--print-board", "--out", str(tmp_path / "b.png"), "--marker-mm", "40"]) == 2
    assert "--marker-mm" in capsys.readouterr().err
