"""The simulated camera: its model (CameraModel, the presets) and what it sees of the markers.

A marker is detected when all of these hold -
  - its depth z (distance along the optical axis) is within [min_range, max_range];
  - both ends of its printed square lie inside the horizontal field of view;
  - its projected width is at least min_width_px pixels (foreshortening included);
  - its face turns toward the camera by at most max_facing_deg (angle between the marker's normal and
    the line to the camera);
  - no nearer marker hides it: each marker covers an interval of horizontal and of vertical image
    slope (its two ends; its bottom and top edges seen from the camera height); a marker whose image
    rectangle overlaps that of a nearer marker in front of the camera is hidden. Within the world
    window only markers at most OCCLUDER_SPAN places apart in track order (3 to 4 pairs) are tested
    against each other: cheap, and on this layout the markers that line up are those of the same side
    two pairs apart. A fold-back marker (another part of the track in view, offline/world/rules.py)
    is tested against every other marker.
Under every condition but ideal, the measured detection model (offline/world/imaging/detection_model.py)
replaces the first, third and fourth rules (see ``see``). Then, optionally: Gaussian noise on x and z
with a standard deviation proportional to the distance, and dropout of single detections. Every
random draw comes from the generator the caller passes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from onboard import contract as C
from onboard.errors import ConfigError

OCCLUDER_SPAN = 7  # occluders are tested among the markers at most this many places away in track order


@dataclass(frozen=True)
class CameraModel:
    """The simulated camera. Distances in track units, angles in degrees."""

    hfov_deg: float = 60.0  # horizontal field of view
    image_width_px: int = 640
    image_height_px: int = 480
    min_range: float = 0.05  # depth clip planes (the original's Gazebo camera: 0.05 to 8)
    max_range: float = 8.0
    min_width_px: float = 6.0  # narrowest detectable marker (OpenCV's default minimum perimeter ~ 4.8 px)
    max_facing_deg: float = 70.0  # ArUco fails on markers seen more obliquely than this
    height: float = 0.3  # optical centre above the ground; between the low and the high markers
    noise_per_unit: float = 0.0  # std of the x and z noise per unit of distance to the marker
    dropout: float = 0.0  # probability that a detectable marker is missed in a step
    latency_steps: int = 0  # detections reach the policy this many steps late

    @property
    def focal_px(self) -> float:
        return (self.image_width_px / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)

    def validate(self) -> CameraModel:
        if not 0 < self.hfov_deg < 180:
            raise ConfigError(f"camera hfov_deg must be in (0, 180), got {self.hfov_deg}")
        if not 0 <= self.min_range < self.max_range:
            raise ConfigError(
                f"camera needs 0 <= min_range < max_range, got {self.min_range}, {self.max_range}"
            )
        if not 0 <= self.dropout < 1 or self.noise_per_unit < 0 or self.latency_steps < 0:
            raise ConfigError("camera noise_per_unit and latency_steps must be >= 0 and dropout in [0, 1)")
        return self


CAMERA_PRESETS: dict[str, CameraModel] = {
    "paper": CameraModel(),  # the stock Gazebo camera of the paper's simulation: 60 deg, 640x480
    "d435": CameraModel(hfov_deg=55.0),  # RealSense D435 colour stream at 640x480 (4:3), ~55 deg
}


def camera_model(camera: str | CameraModel) -> CameraModel:
    """A preset name or a CameraModel -> a validated CameraModel."""
    if isinstance(camera, CameraModel):
        return camera.validate()
    if camera not in CAMERA_PRESETS:
        raise ConfigError(f"unknown camera preset {camera!r}: use one of {', '.join(CAMERA_PRESETS)}")
    return CAMERA_PRESETS[camera]


def see(cam: CameraModel, markers, pose: np.ndarray, occluder_offsets, rng: np.random.Generator,
        window_rows: int | None = None, fold_rows: int = 0, sight=None, ids=None):
    """What each robot's camera sees of its candidate markers.

    markers: x, y, normal x, normal y (world) and bottom edge above the camera, each (K, R) - candidate
    marker, robot - in track order; pose (R, 3) x, y, yaw. The first window_rows rows (all by default)
    are the world window's, tested for hiding each other at the distances occluder_offsets in track
    order; the next fold_rows rows are markers of other parts of the track (offline/world/rules.py),
    each tested against every row above it; any rows after them are far padding markers. Returns
    (x, z, visible, distance2), (K, R) each: camera axes (x to the right, z along the optical axis)
    and squared true distances, units. With ``sight`` (offline/world/imaging/detection_model.py Sight,
    under every condition but ideal) the measured detection model replaces the range, width and
    facing limits: each marker in the field of view, facing the camera and not hidden is detected
    with its measured probability, with its measured x and z errors; a sight with glare also needs
    the markers' ``ids`` (K, R) (each pad's glare depends on its id).
    Works on (K, R) arrays so that comparing each marker with its neighbours along the track slices
    whole contiguous rows.
    """
    mx, my, nx, ny, bottom = markers
    px, py = pose[:, 0], pose[:, 1]
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    dx, dy = mx - px, my - py
    z = dx * c + dy * s
    x = dx * s - dy * c  # camera x points to the robot's right
    distance2 = dx * dx + dy * dy
    # The marker's ends are its centre -/+ half its width along the face (-ny, nx), in camera axes.
    half = np.float32(C.MARKER_SIZE_UNITS / 2.0)
    hz = half * (nx * s - ny * c)
    hx = -half * (nx * c + ny * s)
    front, lo, hi = _image_rectangles(cam, x, z, hx, hz, bottom)
    tan_half = math.tan(math.radians(cam.hfov_deg) / 2.0)
    visible = front & (lo[0] >= -tan_half) & (hi[0] <= tan_half)
    # Facing: cos(angle between the normal and the line to the camera) >= cos(max_facing); n.d, with
    # d from the camera to the marker, is negative when the face looks at the camera.
    n_dot_d = nx * dx + ny * dy
    visible &= n_dot_d < 0
    if sight is None:
        visible &= (z <= cam.max_range) & ((hi[0] - lo[0]) >= cam.min_width_px / cam.focal_px)
        cos_max = math.cos(math.radians(cam.max_facing_deg))
        visible &= n_dot_d * n_dot_d >= cos_max * cos_max * distance2
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            cos_view = -n_dot_d / np.sqrt(distance2)
        pads = None
        if sight.glare is not None:  # the glare rule needs each pad's id, normal and bearing to the camera
            pads = (ids, np.arctan2(ny, nx), np.arctan2(-dy, -dx))
        found, x_seen, z_seen = sight.detect(cam.focal_px, x, z, distance2, cos_view, rng, pads)
        visible &= found
    window_rows = len(z) if window_rows is None else window_rows
    visible &= ~_hidden(lo, hi, z, occluder_offsets, window_rows, fold_rows)
    if sight is not None:  # the errors after the occlusion test, which compares true depths
        x, z = x_seen, z_seen
    if cam.dropout > 0:
        visible &= rng.random(visible.shape) >= cam.dropout
    if cam.noise_per_unit > 0:
        sigma = cam.noise_per_unit * np.sqrt(distance2)
        x = x + sigma * rng.standard_normal(x.shape, dtype=np.float32)
        z = z + sigma * rng.standard_normal(z.shape, dtype=np.float32)
    return x, z, visible, distance2


def _image_rectangles(cam: CameraModel, x, z, hx, hz, bottom):
    """(in front (K, R), lo, hi (2, K, R)): each marker's image rectangle, the lower and upper ends of
    its horizontal slope range (its two ends) and of its vertical one (bottom and top edges), stacked
    so that occlusion compares both ranges in one operation. Not in front: NaN, neither seen nor
    hiding anything."""
    z1, z2 = z + hz, z - hz
    front = (z >= cam.min_range) & (z1 > 1e-6) & (z2 > 1e-6)
    lo, hi = np.empty((2, 2, *z.shape), dtype=np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (x + hx) / z1, (x - hx) / z2  # horizontal image slope of the two ends
        tlo = np.minimum(t1, t2, out=lo[0])
        np.maximum(t1, t2, out=hi[0])
        np.copyto(tlo, np.float32(np.nan), where=~front)
        np.divide(bottom, z, out=lo[1])
        np.add(lo[1], np.float32(C.MARKER_SIZE_UNITS) / z, out=hi[1])
    return front, lo, hi


def _hidden(lo, hi, z, occluder_offsets, k: int, fold_rows: int) -> np.ndarray:
    """Markers whose image rectangle overlaps that of a nearer marker (NaN never overlaps): among the
    window's k rows, neighbours in track order, and each of the next fold_rows rows against all rows
    above it. Padding rows after them stand too far away to hide anything or to be seen."""
    hidden = np.zeros(z.shape, dtype=bool)
    for o in occluder_offsets:
        a, b = (slice(None), slice(None, k - o)), (slice(None), slice(o, k))  # markers j - o and j
        overlap = _overlap(lo, hi, a, b)
        a_nearer = z[: k - o] < z[o:k]
        hidden[o:k] |= overlap & a_nearer
        hidden[: k - o] |= overlap > a_nearer  # overlap and not a_nearer, in one operation
    for j in range(k, k + fold_rows):
        a, b = (slice(None), slice(None, j)), (slice(None), slice(j, j + 1))  # markers above j, and j
        overlap = _overlap(lo, hi, a, b)
        a_nearer = z[:j] < z[j]
        hidden[j] |= (overlap & a_nearer).any(axis=0)
        hidden[:j] |= overlap > a_nearer
    return hidden


def _overlap(lo, hi, a, b) -> np.ndarray:
    """Whether the image rectangles of markers a and b (index tuples into lo, hi (2, K, R)) overlap."""
    horizontal, vertical = (lo[a] < hi[b]) & (lo[b] < hi[a])
    return horizontal & vertical


class Latency:
    """Detections (ids, x, z, valid), each (N, K), handed on `steps` steps late."""

    def __init__(self, steps: int):
        self.steps = steps
        self._history: list[np.ndarray] | None = None  # the last `steps` steps' detections

    def prime(self, rows, num_envs: int, detections) -> None:
        """Fill robots rows' history with their first detections (at a reset: nothing older exists)."""
        if self._history is None:
            shape = (self.steps, num_envs, detections[0].shape[1])
            ids = np.full(shape, -1, np.int64)
            self._history = [ids, np.zeros(shape), np.zeros(shape), np.zeros(shape, bool)]
        for buffer, current in zip(self._history, detections, strict=True):
            buffer[:, rows] = current

    def delay(self, detections):
        """This step's detections in, those of `steps` steps ago out."""
        out = []
        for buffer, current in zip(self._history, detections, strict=True):
            oldest = buffer[0].copy()
            buffer[:-1] = buffer[1:]
            buffer[-1] = current
            out.append(oldest)
        return tuple(out)
