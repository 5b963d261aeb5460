"""`racer calibrate`: camera intrinsics from views of a ChArUco board, live or from a folder of images.

    racer calibrate --print-board --out board.png            # print it, measure a square
    racer calibrate --camera v4l2:auto --square-mm 30.1 --out calibration.json
    racer calibrate --camera replay:calib_images/ --out calibration.json

A live camera contributes a view every ``--interval-s`` while the board is in sight (move and tilt it
between views); a replay source contributes every image in which the board is found. The RMS
reprojection error is reported (well under 1 px is a good fit) and the result is written as a
calibration file (onboard/camera/intrinsics.py). The board and the solve: onboard/perception/calibration.py.
"""

from __future__ import annotations

import argparse

import cv2

from onboard.camera.intrinsics import save_calibration
from onboard.camera.uri import open_camera
from onboard.errors import ConfigError, RacerError
from onboard.perception.calibration import board_image, calibrate, charuco_board, collect_views


def _board_squares(text: str) -> tuple[int, int]:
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


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--camera", default="v4l2:auto", help="v4l2:/dev/videoN, v4l2:auto, realsense, replay:DIR"
    )
    parser.add_argument(
        "--out", required=True, help="calibration JSON to write (board PNG with --print-board)"
    )
    parser.add_argument("--print-board", action="store_true", help="write the board image to --out and stop")
    parser.add_argument(
        "--board", type=_board_squares, default=(7, 5), help="squares across x down, e.g. 7x5"
    )
    parser.add_argument("--square-mm", type=float, default=30.0, help="printed square edge, mm (measure it)")
    parser.add_argument("--marker-mm", type=float, default=22.0, help="printed marker edge, mm")
    parser.add_argument("--board-dictionary", default="DICT_5X5_100")
    parser.add_argument("--dpi", type=int, default=300, help="--print-board resolution")
    parser.add_argument("--views", type=int, default=20, help="live: views to collect")
    parser.add_argument("--interval-s", type=float, default=1.0, help="live: seconds between views")
    parser.add_argument("--timeout-s", type=float, default=300.0, help="live: give up after this long")


def _print_board(board, args) -> int:
    image = board_image(board, args.square_mm, args.dpi)
    try:
        written = cv2.imwrite(args.out, image)
    except cv2.error:
        written = False
    if not written:
        raise RacerError(f"cannot write {args.out}: no such folder, or not an image type (.png)")
    columns, rows = args.board
    print(
        f"wrote {args.out}: {columns}x{rows} squares of {args.square_mm:g} mm at {args.dpi} dpi. Print at "
        f"100 %, glue it flat, measure a square and pass --square-mm with what you measured."
    )
    return 0


def _report_view(count: int, corners: int, frame) -> None:
    print(f"view {count}: {corners} corners (frame {frame.seq})", flush=True)


def run(args: argparse.Namespace) -> int:
    if not 0 < args.marker_mm < args.square_mm:
        raise ConfigError(f"--marker-mm ({args.marker_mm}) must be positive and smaller than --square-mm")
    board = charuco_board(args.board, args.square_mm, args.marker_mm, args.board_dictionary)
    if args.print_board:
        return _print_board(board, args)
    with open_camera(args.camera) as source:
        views, size = collect_views(
            source, board, views=args.views, interval_s=args.interval_s, timeout_s=args.timeout_s,
            on_view=_report_view,
        )
    intrinsics, rms = calibrate(views, size)
    save_calibration(intrinsics, args.out)
    i = intrinsics
    print(
        f"calibrated {i.width}x{i.height} from {len(views)} views: fx {i.fx:.1f} fy {i.fy:.1f} "
        f"cx {i.cx:.1f} cy {i.cy:.1f} px, RMS reprojection error {rms:.3f} px -> {args.out}"
    )
    return 0
