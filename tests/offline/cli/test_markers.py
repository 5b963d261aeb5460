"""`racer markers`: sheets decode back to their ids at true size, a PDF page per sheet; one-line errors."""

from __future__ import annotations

import re

import cv2
import numpy as np
import pytest

from onboard.cli import main as racer


def detect_ids(image) -> list[int]:
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_1000))
    _, ids, _ = detector.detectMarkers(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY))
    return sorted(int(i) for i in ids.ravel()) if ids is not None else []


def test_sheets_decode_to_their_ids_at_true_size(tmp_path, capsys):
    out = tmp_path / "sheets"
    assert racer(["markers", "--ids", "0-13,170", "--size-mm", "40", "--out", str(out), "--dpi", "150"]) == 0
    assert "2 sheets" in capsys.readouterr().out
    pages = sorted(out.glob("sheet-*.png"))
    assert [p.name for p in pages] == ["sheet-001.png", "sheet-002.png"]
    first, second = (cv2.imread(str(p)) for p in pages)
    assert detect_ids(first) == list(range(12))  # 12 markers of 40 mm fit an A4 page
    assert detect_ids(second) == [12, 13, 170]
    # The page is A4 at 150 dpi, and a marker's black square is 40 mm across.
    assert first.shape[:2] == pytest.approx((297 / 25.4 * 150, 210 / 25.4 * 150), abs=1)
    dark = cv2.cvtColor(first, cv2.COLOR_BGR2GRAY) < 128
    rows = np.flatnonzero(dark.any(axis=1))
    top = rows[0]  # the first marker row's top border line is solid black
    run = np.flatnonzero(dark[top + 2])
    first_run = run[: np.argmax(np.diff(run) > 1)] if np.any(np.diff(run) > 1) else run
    assert len(first_run) == pytest.approx(40 / 25.4 * 150, abs=1.5)
    pdf = (out / "markers.pdf").read_bytes()
    assert len(re.findall(rb"/Type\s*/Page\b", pdf)) == 2


def test_default_size_is_the_track_marker_one_per_page(tmp_path):
    assert racer(["markers", "--ids", "7", "--out", str(tmp_path), "--dpi", "72"]) == 0
    assert detect_ids(cv2.imread(str(tmp_path / "sheet-001.png"))) == [7]


@pytest.mark.parametrize(
    "args,message",
    [
        (["--ids", "0-1000"], "holds ids 0..999"),
        (["--size-mm", "300"], "does not fit"),
        (["--size-mm", "-4"], "positive"),
    ],
)
def test_bad_requests_are_one_line_errors(tmp_path, capsys, args, message):
    assert racer(["markers", "--out", str(tmp_path), *args]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("racer markers: error:") and message in err[0]
