"""`racer render`: one synthetic camera frame of a track from a robot pose, for a look or a replay.

    racer render oval-acw --pose 0,0,0 --out frame.png
    racer render 0,-90 --start L --calibration calibration.json --blur-px 4 --out frame.png

The pose is (x, y, yaw) in world track units and radians (append ``deg`` for degrees: ``2,0.3,10deg``);
without ``--pose`` the robot stands at the track's start (``--start`` L, C or R). ``--detect`` runs the
onboard detector on the frame and prints what it sees next to the truth.
"""

from __future__ import annotations

import argparse
import math

import cv2
import numpy as np

from offline.tools.arguments import accept_track_specs
from offline.world.render import DEFAULT_CAMERA_HEIGHT_UNITS, TrackRenderer
from offline.world.track import build_track
from onboard import contract as C
from onboard.camera.intrinsics import D435_640X480, load_calibration
from onboard.errors import RacerError


def parse_pose(text: str) -> tuple[float, float, float]:
    """ "X,Y,YAW" (units, units, rad; YAW may end in "deg") -> (x, y, yaw_rad)."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"wants X,Y,YAW, got {text!r}")
    try:
        x, y = float(parts[0]), float(parts[1])
        yaw = math.radians(float(parts[2][:-3])) if parts[2].endswith("deg") else float(parts[2])
    except ValueError:
        raise argparse.ArgumentTypeError(f"wants numbers X,Y,YAW, got {text!r}") from None
    return x, y, yaw


def add_arguments(parser: argparse.ArgumentParser) -> None:
    accept_track_specs(parser)
    parser.add_argument("spec", help="track spec, e.g. oval-acw or 0,-90")
    parser.add_argument("--pose", type=parse_pose, help="X,Y,YAW robot pose, units and rad (or ...deg)")
    parser.add_argument(
        "--start", choices=("L", "C", "R"), default="C", help="start pose when --pose is absent"
    )
    parser.add_argument("--calibration", help="intrinsics JSON file (default: a D435 at 640x480)")
    parser.add_argument("--out", required=True, help="image file to write (PNG, JPG, ...)")
    parser.add_argument("--camera-height", type=float, default=DEFAULT_CAMERA_HEIGHT_UNITS, help="units")
    parser.add_argument("--width", type=float, default=2.0, help="track width, units")
    parser.add_argument("--track-noise", action="store_true", help="displace and turn markers (seeded)")
    parser.add_argument("--seed", type=int, default=0, help="seed of track noise and image noise")
    parser.add_argument("--dictionary", default="DICT_4X4_1000")
    parser.add_argument("--blur-px", type=float, default=0.0, help="horizontal motion blur length, px")
    parser.add_argument("--image-noise", type=float, default=0.0, help="Gaussian noise, grey levels")
    parser.add_argument("--brightness", type=float, default=0.0, help="added grey levels")
    parser.add_argument("--contrast", type=float, default=1.0, help="multiplied about mid-grey")
    parser.add_argument("--detect", action="store_true", help="print the detector's view of the frame")


def run(args: argparse.Namespace) -> int:
    intrinsics = load_calibration(args.calibration) if args.calibration else D435_640X480
    track = build_track(args.spec, width=args.width, noise=args.track_noise, seed=args.seed)
    renderer = TrackRenderer(
        track, intrinsics, dictionary=args.dictionary, camera_height_units=args.camera_height
    )
    pose = args.pose or track.start_pose(args.start)
    image = renderer.render(
        pose,
        motion_blur_px=args.blur_px,
        noise_std=args.image_noise,
        brightness=args.brightness,
        contrast=args.contrast,
        seed=args.seed,
    )
    try:
        written = cv2.imwrite(args.out, image)
    except cv2.error:
        written = False
    if not written:
        raise RacerError(f"cannot write {args.out}: no such folder, or not an image type (.png, .jpg)")
    x, y, yaw = pose
    print(f"wrote {args.out}: {args.spec} from x={x:.3f} y={y:.3f} yaw={math.degrees(yaw):.1f} deg")
    if args.detect:
        from onboard.perception.detect import MarkerDetector

        truth = renderer.marker_centres_camera(pose)
        row = {int(i): j for j, i in enumerate(track.marker_ids)}
        detections = MarkerDetector(intrinsics, dictionary=args.dictionary).detect(image)
        for d in sorted(detections, key=lambda d: d.z):
            tx, _, tz = truth[row[d.id]] if d.id in row else (np.nan, np.nan, np.nan)
            print(f"  id {d.id:4d}  x {d.x:+7.3f} (true {tx:+7.3f})  z {d.z:6.3f} (true {tz:6.3f}) units")
        print(f"  {len(detections)} markers detected; unit = {C.UNIT_LENGTH_M} m")
    return 0
