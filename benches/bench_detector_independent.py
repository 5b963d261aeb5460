"""The project's detector against plain OpenCV on frames the project's renderer did not draw.

    python benches/bench_detector_independent.py [--frames 400] [--seed 0] [--mujoco 60]

A second, independent rendering path (written here, sharing nothing with offline/world/render.py): an
800 px marker image from cv2.aruco.generateImageMarker on its white pad, warped into a D435 frame by
cv2.warpPerspective through the homography of a random marker pose (0.5-7 m, turned up to 60 degrees
about the vertical, tilted a few degrees), at 4x resolution from a texture level near the on-screen
size and area-averaged down, over a random textured background; then defocus (Gaussian), a line
motion blur of random length and direction, dim or bright light with clipping, and Gaussian noise.

On the same frames, side by side: the project's detector (onboard/perception/detect.py MarkerDetector,
edge-line corner refinement on, ids up to 180 as the daemon's on a 90-pair track), the same without
the refinement, and plain OpenCV (ArucoDetector
with CORNER_REFINE_SUBPIX, solvePnP with SOLVEPNP_IPPE_SQUARE). Printed: detection rate (the right id
with its position within 20 % + 0.1 m), wrong reports, and the x and z error of the detections, by
distance and by blur. With ``--mujoco N``, also N frames of the MuJoCo world (offline/mujoco/, the
track's markers as textured pads, rendered by MuJoCo's own OpenGL pipeline) from poses along the
oval, turning at up to 0.6 rad/s during a 25 ms exposure, then defocused, lit and noised as above:
every marker of the track in front of the camera is scored. The figures: docs/perception.md, "On
independently rendered frames".
"""

from __future__ import annotations

import argparse
import math

import cv2
import numpy as np

from onboard.camera.intrinsics import D435_640X480
from onboard.perception.detect import DEFAULT_MARKER_SIZE_M, MarkerDetector, marker_object_points

DICTIONARY = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_1000)
TEXTURE_MARKER_PX = 800  # the black square of the high-resolution marker image
PAD_PER_MARKER = 0.2 / 0.1778  # the pad's side over the black square's (the track's markers)
FINE = 4  # frames are warped at this many times the resolution, then area-averaged
DISTANCE_BINS_M = (0.5, 2.0, 3.5, 5.0, 7.0)
BLUR_BINS_PX = (0.0, 2.0, 4.0, 8.0, 12.0)


def _textures(marker_id: int) -> list[tuple[np.ndarray, float]]:
    """The marker on its pad at 800 px and two Gaussian pyramid levels below: (grey, metres per px)."""
    margin = round(TEXTURE_MARKER_PX * (PAD_PER_MARKER - 1.0) / 2.0)
    side = TEXTURE_MARKER_PX + 2 * margin
    texture = np.full((side, side), 255, np.uint8)
    marker = cv2.aruco.generateImageMarker(DICTIONARY, marker_id, TEXTURE_MARKER_PX, borderBits=1)
    texture[margin : margin + TEXTURE_MARKER_PX, margin : margin + TEXTURE_MARKER_PX] = marker
    levels, metres_per_px = [], DEFAULT_MARKER_SIZE_M / TEXTURE_MARKER_PX
    for _ in range(4):
        levels.append((texture, metres_per_px))
        texture, metres_per_px = cv2.pyrDown(texture), metres_per_px * 2.0
    return levels


def _rotation(yaw_deg: float, pitch_deg: float, roll_deg: float) -> np.ndarray:
    """Marker axes (x right, y up, z out of the face) in camera axes, the face toward the camera."""
    facing = np.diag([1.0, -1.0, -1.0])
    turn, _ = cv2.Rodrigues(np.radians([pitch_deg, yaw_deg, roll_deg]))
    return turn @ facing


def independent_frame(rng: np.random.Generator, marker_id: int, distance_m: float, yaw_deg: float,
                      blur_px: float, light: float) -> tuple[np.ndarray, np.ndarray, float]:
    """One frame (480, 640) grey uint8, the marker centre's true position (3,) m in camera axes, and
    the black square's shortest side in the frame, px."""
    k = D435_640X480.camera_matrix
    bearing = rng.uniform(-0.35, 0.35)  # within the 55 degree field of view
    t = np.array([distance_m * math.tan(bearing), rng.uniform(-0.1, 0.1) * distance_m, distance_m])
    rotation = _rotation(yaw_deg, rng.uniform(-8, 8), rng.uniform(-5, 5))
    on_screen_px = k[0, 0] * DEFAULT_MARKER_SIZE_M / distance_m * FINE
    levels = _textures(marker_id)
    texture, metres_per_px = next(((tx, m) for tx, m in levels[::-1] if tx.shape[0] >= 2 * on_screen_px),
                                  levels[0])
    c = texture.shape[0] / 2.0 - 0.5  # texture pixel centres are integers; the pad's centre at c
    to_plane = np.array([[metres_per_px, 0, -c * metres_per_px], [0, -metres_per_px, c * metres_per_px],
                         [0, 0, 1.0]])
    fine = np.array([[FINE, 0, (FINE - 1) / 2.0], [0, FINE, (FINE - 1) / 2.0], [0, 0, 1.0]])
    homography = fine @ k @ np.column_stack([rotation[:, 0], rotation[:, 1], t]) @ to_plane
    size = (640 * FINE, 480 * FINE)
    warped = cv2.warpPerspective(texture, homography, size, flags=cv2.INTER_LINEAR)
    cover = cv2.warpPerspective(np.full_like(texture, 255), homography, size, flags=cv2.INTER_LINEAR)
    warped = cv2.resize(warped, (640, 480), interpolation=cv2.INTER_AREA).astype(np.float32)
    cover = cv2.resize(cover, (640, 480), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
    frame = _background(rng) * (1.0 - cover) + warped * cover
    frame = _degrade(rng, frame, blur_px, light)
    square = marker_object_points(DEFAULT_MARKER_SIZE_M) @ rotation.T + t
    corners = (square @ k.T)[:, :2] / (square @ k.T)[:, 2:]
    return frame, t, float(np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=1).min())


def _background(rng) -> np.ndarray:
    """A grey wall with a vertical gradient and soft blobs (nothing like the project's background)."""
    rows = np.linspace(0.0, 1.0, 480, dtype=np.float32)[:, None]
    wall = rng.uniform(90, 190) + rng.uniform(-40, 40) * rows + np.zeros((480, 640), np.float32)
    blobs = cv2.resize(rng.uniform(-25, 25, size=(6, 8)).astype(np.float32), (640, 480),
                       interpolation=cv2.INTER_CUBIC)
    return wall + blobs


def _degrade(rng, frame: np.ndarray, blur_px: float, light: float) -> np.ndarray:
    """Defocus, a line motion blur of blur_px at a random angle, light with clipping, noise; uint8."""
    frame = cv2.GaussianBlur(frame, (0, 0), rng.uniform(0.3, 1.0))
    if blur_px > 0.5:
        frame = cv2.filter2D(frame, -1, _line_kernel(blur_px, rng.uniform(-30, 30)))
    noise = rng.standard_normal(frame.shape).astype(np.float32) * rng.uniform(0.5, 4.0)
    return np.clip(frame * light + 8.0 * (1.0 - light) + noise, 0, 255).round().astype(np.uint8)


def _line_kernel(length_px: float, angle_deg: float) -> np.ndarray:
    """A line of length_px pixels at angle_deg, drawn anti-aliased at 8x and area-averaged, summing to 1."""
    n = int(math.ceil(length_px)) + 3
    big = np.zeros((8 * n, 8 * n), np.float32)
    dx, dy = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    c, half = 4.0 * n, 4.0 * length_px
    cv2.line(big, (round(c - dx * half), round(c - dy * half)), (round(c + dx * half), round(c + dy * half)),
             1.0, thickness=8, lineType=cv2.LINE_AA)
    kernel = cv2.resize(big, (n, n), interpolation=cv2.INTER_AREA)
    return kernel / kernel.sum()


class PlainOpenCV:
    """ArucoDetector with CORNER_REFINE_SUBPIX and solvePnP(SOLVEPNP_IPPE_SQUARE): (id, x_m, z_m) list."""

    def __init__(self):
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        self._detector = cv2.aruco.ArucoDetector(DICTIONARY, params)
        self._points = marker_object_points(DEFAULT_MARKER_SIZE_M)

    def detect(self, grey: np.ndarray) -> list[tuple[int, float, float]]:
        corners, ids, _ = self._detector.detectMarkers(grey)
        found = []
        for marker_corners, marker_id in zip(corners, [] if ids is None else ids.reshape(-1), strict=True):
            ok, _, tvec = cv2.solvePnP(self._points, marker_corners.reshape(4, 1, 2).astype(np.float64),
                                       D435_640X480.camera_matrix, D435_640X480.dist_coeffs,
                                       flags=cv2.SOLVEPNP_IPPE_SQUARE)
            if ok and np.isfinite(tvec).all():
                found.append((int(marker_id), float(tvec[0, 0]), float(tvec[2, 0])))
        return found


def detectors() -> dict:
    """name -> detect(grey) -> [(id, x_m, z_m)]: the project's, without its refinement, plain OpenCV."""
    def project(refine: bool):  # as build_detector makes it for a 90-pair track: ids up to 180
        detector = MarkerDetector(D435_640X480, refine_edges=refine, max_id=180)
        return lambda grey: [(d.id, d.x_m, d.z_m) for d in detector.detect(grey)]

    return {"project": project(True), "project, no edge refinement": project(False),
            "plain OpenCV": PlainOpenCV().detect}


def scenes(count: int, seed: int):
    """count frames: (frame, truth (3,) m, marker id, distance m, blur px, shortest side px), seeded."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        marker_id = int(rng.integers(0, 181))  # a 90-pair track's ids
        distance = rng.uniform(*DISTANCE_BINS_M[::len(DISTANCE_BINS_M) - 1])
        blur = rng.choice([0.0, rng.uniform(0, BLUR_BINS_PX[-1])])
        light = math.exp(rng.uniform(math.log(0.35), math.log(1.6)))
        frame, truth, side = independent_frame(rng, marker_id, distance, rng.uniform(-60, 60), blur, light)
        yield frame, truth, marker_id, distance, blur, side


def score(found, truth, marker_id) -> tuple[bool, int, float, float]:
    """(detected, wrong reports, x error m, z error m) of one detector's output on one frame."""
    hits = [(x, z) for i, x, z in found if i == marker_id and abs(z - truth[2]) < 0.2 * truth[2] + 0.1]
    wrong = len(found) - len(hits)
    if not hits:
        return False, wrong, math.nan, math.nan
    x, z = hits[0]
    return True, wrong, abs(x - truth[0]), abs(z - truth[2])


def compare(count: int, seed: int) -> dict[str, dict[str, np.ndarray]]:
    """Per detector: per frame detected, wrong, x and z error, and the frames' distance and blur."""
    run = detectors()
    rows = {name: [] for name in run}
    for frame, truth, marker_id, distance, blur, side in scenes(count, seed):
        for name, detect in run.items():
            rows[name].append((*score(detect(frame), truth, marker_id), distance, blur, side))
    keys = ("detected", "wrong", "x_err_m", "z_err_m", "distance_m", "blur_px", "side_px")
    return {name: dict(zip(keys, np.array(r, dtype=np.float64).T, strict=True)) for name, r in rows.items()}


def summary(table: dict[str, np.ndarray]) -> str:
    found = table["detected"] > 0
    x, z = 100 * table["x_err_m"][found], 100 * table["z_err_m"][found]
    return (f"{100 * found.mean():6.1f} % {int(table['wrong'].sum()):4d} wrong  x {np.median(x):5.2f} "
            f"/ {np.percentile(x, 95):5.2f} cm  z {np.median(z):5.2f} / {np.percentile(z, 95):5.2f} cm")


def mujoco_compare(count: int, seed: int) -> dict[str, tuple[int, int, np.ndarray]]:
    """Per detector on MuJoCo frames: (markers found at their place, wrong reports, z errors m)."""
    from offline.mujoco.camera import SceneRenderer
    from offline.mujoco.scene import TrackScene
    from offline.world.render import Motion
    from offline.world.track import build_track
    from onboard import contract as C

    rng = np.random.default_rng(seed)
    track = build_track("oval-acw")
    renderer = SceneRenderer(TrackScene(track, D435_640X480))
    row = {int(i): j for j, i in enumerate(track.marker_ids)}
    run = detectors()
    out = {name: [0, 0, []] for name in run}
    try:
        for _ in range(count):
            i = int(rng.integers(0, len(track.centerline) - 1))
            step = track.centerline[i + 1] - track.centerline[i]
            pose = (*(track.centerline[i] + rng.uniform(-0.4, 0.4, 2)), math.atan2(step[1], step[0]))
            motion = Motion(C.LINEAR_SPEED_UNITS_S, rng.choice([0.0, 0.3, 0.6]), 0.025, 0.0)
            frame = _degrade(rng, renderer.render_grey(pose, motion=motion).astype(np.float32), 0.0,
                             math.exp(rng.uniform(math.log(0.5), math.log(1.4))))
            truth = renderer.marker_centres_camera(pose) * C.UNIT_LENGTH_M
            for name, detect in run.items():
                for marker_id, _, z in detect(frame):
                    j = row.get(marker_id)
                    if j is None or abs(z - truth[j, 2]) > 0.2 * truth[j, 2] + 0.1:
                        out[name][1] += 1
                    else:
                        out[name][0] += 1
                        out[name][2].append(abs(z - truth[j, 2]))
    finally:
        renderer.close()
    return {name: (found, wrong, np.array(z)) for name, (found, wrong, z) in out.items()}


def print_warped(results, frames: int, seed: int) -> None:
    """The warped frames' comparison: the whole set, then by distance and by blur."""
    print(f"{frames} independent frames, seed {seed}: detection rate, wrong reports, "
          "median / p95 error of x and z")
    for name, table in results.items():
        print(f"  {name:<30} {summary(table)}")
    for key, bins, unit in (("distance_m", DISTANCE_BINS_M, "m"), ("blur_px", BLUR_BINS_PX, "px")):
        print(f"by {key}:")
        for lo, hi in zip(bins[:-1], bins[1:], strict=True):
            cells = []
            for table in results.values():
                pick = (table[key] >= lo) & (table[key] < hi) if hi != bins[-1] else (table[key] >= lo)
                found = table["detected"][pick] > 0
                z = 100 * np.median(table["z_err_m"][pick][found]) if found.any() else math.nan
                cells.append(f"{100 * found.mean():5.1f} % z {z:5.2f} cm")
            print(f"  {lo:4.1f}-{hi:4.1f} {unit} (n {int(pick.sum()):3d}): " + " | ".join(cells))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=400)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--mujoco", type=int, default=0, help="also this many MuJoCo frames")
    args = parser.parse_args()
    if args.frames:
        print_warped(compare(args.frames, args.seed), args.frames, args.seed)
    if args.mujoco:
        print(f"{args.mujoco} MuJoCo frames of oval-acw: markers found at their place, wrong ones, z error")
        for name, (found, wrong, z) in mujoco_compare(args.mujoco, args.seed).items():
            print(f"  {name:<30} {found:5d} found {wrong:3d} wrong  z median {100 * np.median(z):5.2f} cm, "
                  f"p95 {100 * np.percentile(z, 95):5.2f} cm")


if __name__ == "__main__":
    main()
