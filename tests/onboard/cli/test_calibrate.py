"""`racer calibrate`: a calibration file from a folder of rendered ChArUco views; the board printout;
one-line errors."""

from __future__ import annotations

import json

import cv2
import pytest

from onboard.camera.intrinsics import load_calibration
from onboard.cli import main as racer


def test_calibration_from_a_folder_writes_the_calibration_file(tmp_path, capsys, charuco_views):
    views = charuco_views(tmp_path / "views")
    out = tmp_path / "calibration.json"
    assert racer(["calibrate", "--camera", f"replay:{views}", "--out", str(out)]) == 0
    report = capsys.readouterr().out
    assert "view 12: " in report and "RMS reprojection error" in report
    intrinsics = load_calibration(out)
    assert (intrinsics.width, intrinsics.height) == (640, 480)
    assert intrinsics.fx == pytest.approx(612.4, rel=0.01) and intrinsics.fy == pytest.approx(610.7, rel=0.01)
    assert set(json.loads(out.read_text())) == {"width", "height", "camera_matrix", "dist_coeffs"}


def test_too_few_views_is_a_clear_error(tmp_path, capsys, charuco_views):
    views = charuco_views(tmp_path / "views", count=2)
    assert racer(["calibrate", "--camera", f"replay:{views}", "--out", str(tmp_path / "c.json")]) == 1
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
    with pytest.raises(SystemExit) as exit_info:
        racer(["calibrate", "--print-board", "--out", str(tmp_path / "b.png"), "--board", "2x5"])
    assert exit_info.value.code == 2 and "at least 3x3 squares" in capsys.readouterr().err


def test_an_unwritable_board_file_is_a_clear_error(tmp_path, capsys):
    assert racer(["calibrate", "--print-board", "--out", str(tmp_path / "missing" / "board.png")]) == 1
    assert "cannot write" in capsys.readouterr().err
