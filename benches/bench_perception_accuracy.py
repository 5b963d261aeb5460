"""Marker pose accuracy and detection rate on rendered scenes of the real tracks.

Renders the paper's tracks (the oval and two-segment tracks, with track noise) through the default
D435 camera from many robot poses along the track (lateral offsets up to +/-0.6 units, headings up to
+/-20 degrees off the track direction), runs the onboard detector and compares every detection with
the rendered truth. Prints z error (%) and x error (units) for markers within 3 m, per image
condition, and the detection rate by distance (of markers whose pad is fully inside the frame and
facing the camera; nearer markers hiding farther ones count as misses).

    python benches/bench_perception_accuracy.py [--poses 300]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from offline.world.render import TrackRenderer
from offline.world.track import build_track
from onboard import contract as C
from onboard.perception.detect import MarkerDetector

TRACKS = ("oval-acw", "oval-cw", "0,-90", "-45,60", "90,0", "-30,-75")
CONDITIONS = {
    "clean": {},
    "noise 3": {"noise_std": 3.0},
    "blur 3 px": {"motion_blur_px": 3.0},
    "dim, low contrast": {"brightness": -40.0, "contrast": 0.6, "noise_std": 2.0},
}
BINS_M = np.arange(0.0, 7.01, 0.5)


def poses_along(track, count: int, rng) -> list[tuple[float, float, float]]:
    """Poses on the centre line, offset sideways and turned, facing along the track."""
    line = track.centerline
    heading = np.arctan2(*np.gradient(line, axis=0)[:, ::-1].T)
    picks = rng.integers(0, len(line) - 20, size=count)
    poses = []
    for i in picks:
        yaw = heading[i]
        offset = rng.uniform(-0.6, 0.6)
        x = line[i, 0] - math.sin(yaw) * offset
        y = line[i, 1] + math.cos(yaw) * offset
        poses.append((x, y, yaw + rng.uniform(-math.radians(20), math.radians(20))))
    return poses


def in_view(renderer, pose) -> np.ndarray:
    """(M,) markers whose whole pad projects inside the image, in front of the camera and facing it."""
    corners = renderer.marker_corners_camera(pose)
    scale = renderer.pad_size_units / renderer.marker_size_units
    centre = corners.mean(axis=1, keepdims=True)
    pad = centre + (corners - centre) * scale
    ok = np.all(pad[:, :, 2] > 0.05, axis=1)
    px = renderer._project(np.where(ok[:, None, None], pad, 1.0))
    w, h = renderer.intrinsics.width, renderer.intrinsics.height
    inside = np.all(
        (px[..., 0] >= 0) & (px[..., 0] <= w - 1) & (px[..., 1] >= 0) & (px[..., 1] <= h - 1), axis=1
    )
    to_eye = np.array(pose[:2]) - renderer.markers.xy
    yaw = renderer.markers.normal_yaw
    facing = to_eye[:, 0] * np.cos(yaw) + to_eye[:, 1] * np.sin(yaw) > 0
    return ok & inside & facing


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=300, help="robot poses per condition")
    parser.add_argument(
        "--aruco-corners-only",
        action="store_true",
        help="skip the edge-line corner refinement (for comparison)",
    )
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    tracks = [build_track(spec, noise=True, seed=k) for k, spec in enumerate(TRACKS)]
    renderers = [TrackRenderer(t) for t in tracks]
    detector = MarkerDetector(renderers[0].intrinsics, refine_edges=not args.aruco_corners_only)
    per_track = max(1, args.poses // len(tracks))
    corners = "ArUco SUBPIX corners only" if args.aruco_corners_only else "edge-refined corners"
    print(
        f"{per_track * len(tracks)} poses per condition over {', '.join(TRACKS)} (track noise on), {corners}"
    )
    print(
        f"{'condition':<18} {'n<=3m':>6} {'z err % med':>11} {'p95':>6} {'max':>6} "
        f"{'x err u med':>11} {'p95':>7} {'max':>7} {'false':>5}"
    )
    rates = {}
    for name, effects in CONDITIONS.items():
        z_err, x_err, false = [], [], 0
        seen = np.zeros(len(BINS_M) - 1)
        found = np.zeros(len(BINS_M) - 1)
        for track, renderer in zip(tracks, renderers, strict=True):
            row = {int(i): j for j, i in enumerate(track.marker_ids)}
            for pose in poses_along(track, per_track, rng):
                image = renderer.render(pose, seed=int(rng.integers(1 << 30)), **effects)
                truth = renderer.marker_centres_camera(pose)
                visible = in_view(renderer, pose)
                distance_m = np.hypot(truth[:, 0], truth[:, 2]) * C.UNIT_LENGTH_M
                detected = set()
                for d in detector.detect(image):
                    j = row.get(d.id)
                    if j is None or abs(d.z - truth[j, 2]) > 0.2 * truth[j, 2] + 0.1:
                        false += 1
                        continue
                    detected.add(j)
                    if distance_m[j] <= 3.0:
                        z_err.append(100.0 * abs(d.z - truth[j, 2]) / truth[j, 2])
                        x_err.append(abs(d.x - truth[j, 0]))
                bins = np.digitize(distance_m, BINS_M) - 1
                for j in np.flatnonzero(visible & (bins < len(seen))):
                    seen[bins[j]] += 1
                    found[bins[j]] += j in detected
        z, x = np.array(z_err), np.array(x_err)
        print(
            f"{name:<18} {len(z):>6} {np.median(z):>11.3f} {np.percentile(z, 95):>6.3f} {z.max():>6.3f} "
            f"{np.median(x):>11.4f} {np.percentile(x, 95):>7.4f} {x.max():>7.4f} {false:>5}"
        )
        rates[name] = (seen, found)
    print("\ndetection rate by distance (markers fully in frame and facing the camera)")
    print(f"{'distance m':<12}" + "".join(f"{name:>19}" for name in CONDITIONS))
    for b in range(len(BINS_M) - 1):
        seen_clean = rates["clean"][0][b]
        if seen_clean == 0:
            continue
        cells = "".join(
            f"{100 * found[b] / max(seen[b], 1):>13.1f} % {int(seen[b]):>4}" for seen, found in rates.values()
        )
        print(f"{BINS_M[b]:.1f}-{BINS_M[b + 1]:.1f}{'':<5}{cells}")


if __name__ == "__main__":
    main()
