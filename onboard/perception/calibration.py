"""Camera calibration from a ChArUco board: the board, views of it collected from a frame source, and
the solve for the camera's :class:`Intrinsics` (``racer calibrate``; docs/perception.md).

The board (by default 7x5 squares of 30 mm with 22 mm markers of DICT_5X5_100, a dictionary the track
does not use) is found with cv2.aruco.CharucoDetector; cv2.calibrateCamera fits the pinhole model with
OpenCV's 5 distortion coefficients.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import cv2
import numpy as np

from onboard.camera.frames import Frame, FrameSource
from onboard.camera.intrinsics import Intrinsics
from onboard.camera.replay import ReplaySource
from onboard.errors import ConfigError, RacerError
from onboard.perception.detect import aruco_dictionary

MIN_CORNERS = 6  # ChArUco corners a view needs to count
MIN_VIEWS = 4

# One usable view: the board corners' positions on the board (M, 1, 3) m and in the image (M, 1, 2) px.
View = tuple[np.ndarray, np.ndarray]


def charuco_board(
    squares: tuple[int, int], square_mm: float, marker_mm: float, dictionary: str
) -> cv2.aruco.CharucoBoard:
    """A board of squares (across, down) with square and marker edges in mm."""
    return cv2.aruco.CharucoBoard(
        squares, square_mm / 1000.0, marker_mm / 1000.0, aruco_dictionary(dictionary)
    )


def board_image(board: cv2.aruco.CharucoBoard, square_mm: float, dpi: int) -> np.ndarray:
    """The board as a grey image to print at ``dpi``, with a 10 mm white margin."""
    columns, rows = board.getChessboardSize()
    px_per_mm = dpi / 25.4
    margin = int(round(10 * px_per_mm))
    size = (
        int(round(columns * square_mm * px_per_mm)) + 2 * margin,
        int(round(rows * square_mm * px_per_mm)) + 2 * margin,
    )
    return board.generateImage(size, marginSize=margin)


def collect_views(
    source: FrameSource,
    board: cv2.aruco.CharucoBoard,
    *,
    views: int,
    interval_s: float,
    timeout_s: float,
    on_view: Callable[[int, int, Frame], None] | None = None,
) -> tuple[list[View], tuple[int, int] | None]:
    """The usable views of the board and the image size (width, height) px.

    A live source contributes a view every ``interval_s`` while the board is in sight, until ``views``
    (RacerError after ``timeout_s``); a replay source contributes every frame in which it is found.
    ``on_view(count, corners, frame)`` is called for each view taken.
    """
    detector = cv2.aruco.CharucoDetector(board)
    taken: list[View] = []
    size = None
    replay = isinstance(source, ReplaySource)
    start = time.monotonic()
    last_seq, last_view_t = None, -np.inf
    while replay or len(taken) < views:
        frame = source.latest()
        if replay and frame is None:
            break
        if not replay and time.monotonic() - start > timeout_s:
            raise RacerError(f"only {len(taken)} of {views} board views in {timeout_s:.0f} s")
        if frame is None or frame.seq == last_seq or (not replay and frame.t - last_view_t < interval_s):
            time.sleep(0 if replay else 0.01)
            continue
        last_seq = frame.seq
        grey = cv2.cvtColor(frame.image, cv2.COLOR_BGR2GRAY)
        if size is not None and grey.shape[::-1] != size:
            raise ConfigError(
                f"frame {frame.seq} is {grey.shape[1]}x{grey.shape[0]}, earlier frames {size[0]}x{size[1]}"
            )
        size = grey.shape[::-1]
        corners, ids, _, _ = detector.detectBoard(grey)
        if ids is None or len(ids) < MIN_CORNERS:
            continue
        taken.append(board.matchImagePoints(corners, ids))
        last_view_t = frame.t
        if on_view is not None:
            on_view(len(taken), len(ids), frame)
    return taken, size


def calibrate(views: list[View], size: tuple[int, int]) -> tuple[Intrinsics, float]:
    """The intrinsics that fit the views and their RMS reprojection error, px; RacerError on too few."""
    if len(views) < MIN_VIEWS:
        raise RacerError(
            f"the board was found in {len(views)} views; calibration needs at least {MIN_VIEWS} "
            f"(15 or more, from different angles, give a good fit)"
        )
    objects, points = zip(*views, strict=True)
    rms, k, dist, _, _ = cv2.calibrateCamera(list(objects), list(points), size, None, None)
    return Intrinsics(size[0], size[1], k, np.asarray(dist).reshape(-1)[:5]), rms
