"""`racer detect`: ArUco detections and the policy's 12-float state, frame by frame, from any camera.

Prints one block per new frame; with ``--json`` exactly one JSON object per frame on stdout:
``{"seq": n, "t": s, "detections": [{"id", "x", "z", "x_m", "z_m", "reproj_px"}], "state": [12]}``
(x, z in track units, camera axes: x right, z forward; t the capture time: on the monotonic clock for
a live camera, the recording's own time for a recording). A recording (replay:PATH, realsense:FILE) is
read frame by frame, as fast as possible, and the command ends with it; --fps plays it in real time.
"""

from __future__ import annotations

import argparse
import json
import time

from onboard import contract as C
from onboard.camera.frames import FrameSource
from onboard.camera.intrinsics import load_calibration
from onboard.camera.uri import open_camera
from onboard.errors import ConfigError, RacerError
from onboard.perception.detect import DEFAULT_MARKER_SIZE_M, DEFAULT_MAX_REPROJ_PX, MarkerDetector
from onboard.perception.state import build_state, detections_to_arrays

POLL_S = 0.005  # how often a live source is asked for a new frame


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--camera",
        default="v4l2:auto",
        help="v4l2:/dev/videoN, v4l2:auto, realsense, realsense:FILE, replay:PATH",
    )
    parser.add_argument("--calibration", help="intrinsics JSON file (not needed for realsense)")
    parser.add_argument(
        "--marker-size-m", type=float, default=DEFAULT_MARKER_SIZE_M, help="printed black square, m"
    )
    parser.add_argument("--unit-length-m", type=float, default=C.UNIT_LENGTH_M, help="one track unit, m")
    parser.add_argument("--dictionary", default="DICT_4X4_1000", help="ArUco dictionary (OpenCV name)")
    parser.add_argument(
        "--max-id", type=int, default=None, help="ignore ids above this (180 on a 90-pair track)"
    )
    parser.add_argument(
        "--max-reproj-px",
        type=float,
        default=DEFAULT_MAX_REPROJ_PX,
        help="drop poses that reproject worse than this, px",
    )
    parser.add_argument("--json", action="store_true", help="one JSON object per frame on stdout")
    parser.add_argument(
        "--frames", type=int, default=None, help="stop after N frames (default: until the end)"
    )
    parser.add_argument("--fps", type=float, default=None, help="play replay:PATH in real time at this rate")
    parser.add_argument(
        "--lost-timeout-s", type=float, default=5.0, help="give up when a live camera stays lost this long"
    )


def frame_record(frame, detections, state) -> dict:
    """The --json object of one frame."""
    return {
        "seq": int(frame.seq),
        "t": float(frame.t),
        "detections": [
            {"id": d.id, "x": d.x, "z": d.z, "x_m": d.x_m, "z_m": d.z_m, "reproj_px": d.reproj_px}
            for d in detections
        ],
        "state": [float(v) for v in state],
    }


def format_text(record: dict) -> str:
    lines = [f"frame {record['seq']} t={record['t']:.3f} s: {len(record['detections'])} markers"]
    for d in sorted(record["detections"], key=lambda d: d["z"]):
        lines.append(
            f"  id {d['id']:4d}  x {d['x']:+7.3f}  z {d['z']:6.3f} units  "
            f"({d['x_m']:+.3f}, {d['z_m']:.3f} m)  reproj {d['reproj_px']:.2f} px"
        )
    lines.append("  state " + " ".join(f"{v:.3f}" for v in record["state"]))
    return "\n".join(lines)


def frames(source: FrameSource, lost_timeout_s: float):
    """Each new frame once; ends with a replay, raises when a live camera stays lost."""
    last_seq = None
    lost_since = None
    while True:
        frame = source.latest()
        if source.ended:
            return
        if frame is not None and frame.seq != last_seq:
            last_seq = frame.seq
            lost_since = None
            yield frame
            continue
        if source.lost:
            lost_since = lost_since or time.monotonic()
            if time.monotonic() - lost_since > lost_timeout_s:
                raise RacerError(f"camera lost for {lost_timeout_s:.0f} s")
        time.sleep(POLL_S)


def run(args: argparse.Namespace) -> int:
    options = {"fps": args.fps, "realtime": True} if args.fps and args.camera.startswith("replay:") else {}
    intrinsics = load_calibration(args.calibration) if args.calibration else None
    with open_camera(args.camera, **options) as source:
        intrinsics = intrinsics or source.intrinsics
        if intrinsics is None:
            raise ConfigError(f"{args.camera} does not know its intrinsics: pass --calibration FILE")
        detector = MarkerDetector(
            intrinsics,
            dictionary=args.dictionary,
            marker_size_m=args.marker_size_m,
            unit_length_m=args.unit_length_m,
            max_reproj_px=args.max_reproj_px,
            max_id=args.max_id,
        )
        for count, frame in enumerate(frames(source, args.lost_timeout_s), start=1):
            detections = detector.detect(frame.image)
            state = build_state(*detections_to_arrays(detections))[0]
            record = frame_record(frame, detections, state)
            print(json.dumps(record) if args.json else format_text(record), flush=True)
            if args.frames is not None and count >= args.frames:
                break
    return 0
