"""`racer calibrate`: camera intrinsics from views of a ChArUco board, live or from a folder of images.

    racer calibrate --print-board --out board.png            # print it, measure a square
    racer calibrate --camera v4l2:auto --square-mm 30.1 --out calibration.json
    racer calibrate --camera replay:calib_images/ --out calibration.json

The board (default 7x5 squares of 30 mm with 22 mm markers of DICT_5X5_100, a dictionary the track
does not use) is found with cv2.aruco.CharucoDetector; cv2.calibrateCamera fits the pinhole model with
OpenCV's 5 distortion coefficients. A live camera contributes a view every ``--interval-s`` while
the board is in sight (move and tilt it between views); a replay source contributes every image in
which the board is found. The RMS reprojection error is reported (well under 1 px is a good fit) and
the result is written in the calibration JSON format of onboard.camera.
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from onboard.camera.intrinsics import Intrinsics, save_calibration
from onboard.camera.replay import ReplaySource
from onboard.camera.uri import open_camera
from onboard.errors import ConfigError, RacerError
from onboard.perception.detect import aruco_dictionary

MIN_CORNERS = 6  # ChArUco corners a view needs to count
MIN_VIEWS = 4


def parse_board(text: str) -> tuple[int, int]:
    """ "7x5" -> (7 squares across, 5 down)."""
    try:
        columns, rows = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"board as COLUMNSxROWS of squares, e.g. 7x5, got {text!r}"
        ) from None
    if columns < 3 or rows < 3:
        raise argparse.ArgumentTypeError(f"a board needs at least 3x3 squares, got {text!r}")
    return columns, rows


def make_board(args) -> cv2.aruco.CharucoBoard:
    if not 0 < args.marker_mm < args.square_mm:
        raise ConfigError(f"--marker-mm ({args.marker_mm}) must be positive and smaller than --square-mm")
    return cv2.aruco.CharucoBoard(
        args.board, args.square_mm / 1000.0, args.marker_mm / 1000.0, aruco_dictionary(args.board_dictionary)
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--camera", default="v4l2:auto", help="v4l2:/dev/videoN, v4l2:auto, realsense, replay:DIR"
    )
    parser.add_argument(
        "--out", required=True, help="calibration JSON to write (board PNG with --print-board)"
    )
    parser.add_argument("--print-board", action="store_true", help="write the board image to --out and stop")
    parser.add_argument("--board", type=parse_board, default=(7, 5), help="squares across x down, e.g. 7x5")
    parser.add_argument("--square-mm", type=float, default=30.0, help="printed square edge, mm (measure it)")
    parser.add_argument("--marker-mm", type=float, default=22.0, help="printed marker edge, mm")
    parser.add_argument("--board-dictionary", default="DICT_5X5_100")
    parser.add_argument("--dpi", type=int, default=300, help="--print-board resolution")
    parser.add_argument("--views", type=int, default=20, help="live: views to collect")
    parser.add_argument("--interval-s", type=float, default=1.0, help="live: seconds between views")
    parser.add_argument("--timeout-s", type=float, default=300.0, help="live: give up after this long")


def print_board(board, args) -> int:
    columns, rows = args.board
    px_per_mm = args.dpi / 25.4
    margin = int(round(10 * px_per_mm))
    size = (
        int(round(columns * args.square_mm * px_per_mm)) + 2 * margin,
        int(round(rows * args.square_mm * px_per_mm)) + 2 * margin,
    )
    image = board.generateImage(size, marginSize=margin)
    try:
        written = cv2.imwrite(args.out, image)
    except cv2.error:
        written = False
    if not written:
        raise RacerError(f"cannot write {args.out}: no such folder, or not an image type (.png)")
    print(
        f"wrote {args.out}: {columns}x{rows} squares of {args.square_mm:g} mm at {args.dpi} dpi. Print at "
        f"100 %, glue it flat, measure a square and pass --square-mm with what you measured."
    )
    return 0


def collect_views(source, detector, board, args):
    """(object points, image points, image size) per usable view of the board."""
    views = []
    size = None
    replay = isinstance(source, ReplaySource)
    start = time.monotonic()
    last_seq, last_view_t = None, -np.inf
    while replay or len(views) < args.views:
        frame = source.latest()
        if replay and frame is None:
            break
        if not replay and time.monotonic() - start > args.timeout_s:
            raise RacerError(f"only {len(views)} of {args.views} board views in {args.timeout_s:.0f} s")
        if frame is None or frame.seq == last_seq or (not replay and frame.t - last_view_t < args.interval_s):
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
        objects, points = board.matchImagePoints(corners, ids)
        views.append((objects, points))
        last_view_t = frame.t
        print(f"view {len(views)}: {len(ids)} corners (frame {frame.seq})", flush=True)
    return views, size


def run(args: argparse.Namespace) -> int:
    board = make_board(args)
    if args.print_board:
        return print_board(board, args)
    detector = cv2.aruco.CharucoDetector(board)
    with open_camera(args.camera) as source:
        views, size = collect_views(source, detector, board, args)
    if len(views) < MIN_VIEWS:
        raise RacerError(
            f"the board was found in {len(views)} views; calibration needs at least {MIN_VIEWS} "
            f"(15 or more, from different angles, give a good fit)"
        )
    objects, points = zip(*views, strict=True)
    rms, k, dist, _, _ = cv2.calibrateCamera(list(objects), list(points), size, None, None)
    intrinsics = Intrinsics(size[0], size[1], k, np.asarray(dist).reshape(-1)[:5])
    save_calibration(intrinsics, args.out)
    i = intrinsics
    print(
        f"calibrated {i.width}x{i.height} from {len(views)} views: fx {i.fx:.1f} fy {i.fy:.1f} "
        f"cx {i.cx:.1f} cy {i.cy:.1f} px, RMS reprojection error {rms:.3f} px -> {args.out}"
    )
    return 0
