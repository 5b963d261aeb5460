"""The synthetic camera: a track's ArUco markers rendered into a camera image from a robot pose.

Each marker is its dictionary's real bit pattern (cv2.aruco.generateImageMarker) on a white pad, at its
true size, centre height and facing yaw (the track's 20 degree inward rotation and noise included),
seen through a pinhole camera with the calibration file's intrinsics (onboard.camera.Intrinsics).

Geometry. World: x, y on the ground in track units, z up; the robot's pose (x, y, yaw) is the camera's
optical centre projected to the ground, the camera sits ``camera_height_units`` above it, level, and
looks along the yaw. Camera axes are OpenCV's: x right, y down, z forward. A marker's face looks
toward its normal yaw; seen from the front its top-left corner is on the viewer's left, as printed.

Speed. The software in the loop renders one 640x480 frame per control step, so only each marker's
bounding box is warped (one cv2.warpPerspective of a texture chosen near the marker's on-screen size,
grey value and coverage in two of four channels; small markers at up to 4x resolution, then
area-averaged like a camera pixel) and markers are painted far to near (the cost of a frame is in
docs/simulator.md).
A marker with a corner behind the near plane is skipped; the back of a marker that faces away is
drawn as a plain grey board (it still hides what is behind it).

Effects (keyword arguments of ``render``): the robot's own motion during the exposure (``Motion``: each
marker smeared along its image path, rows skewed by a rolling shutter), a uniform line blur, Gaussian
noise, brightness and contrast, and occluding rectangles. The camera's photometry, sensor noise and
lens distortion on top of these frames are offline/world/imaging.py's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from offline.world.imaging.kernels import line_kernel, smear_kernel
from onboard import contract as C
from onboard.camera.intrinsics import D435_640X480, Intrinsics
from onboard.perception.detect import aruco_dictionary

DEFAULT_CAMERA_HEIGHT_UNITS = 0.3  # optical centre above the ground (0.255 m at 0.85 m per unit)
PAD_SIZE_UNITS = 0.2  # white pad around the black square (original-code.md)
NEAR_PLANE_UNITS = 0.05  # the original Gazebo camera's near clip (0.05 Gazebo metres = units)
BACK_GREY = 90  # the unprinted back of a marker's board
_CELL_LEVELS = (1, 2, 4, 8, 16, 32, 64)  # texture pixels per marker bit cell
_SUPERSAMPLE_PX = 128  # small markers are warped at up to this size, then area-averaged
_MAX_SUPERSAMPLE = 4
_VELOCITY_STEP_S = 0.005  # image velocities are central differences over +/- this
_MIN_SMEAR_PX = 0.25  # shorter smears leave the pixels as they are


@dataclass(frozen=True)
class Markers:
    """The render input: M markers, world track units (the same arrays as offline.world.track.Track)."""

    ids: np.ndarray  # (M,) int
    xy: np.ndarray  # (M, 2) centre on the ground plane
    normal_yaw: np.ndarray  # (M,) rad, the world direction the printed face looks toward
    height: np.ndarray  # (M,) centre height above the ground

    @classmethod
    def of_track(cls, track) -> Markers:
        """A Track's markers (anything with marker_ids, marker_xy, marker_normal_yaw, marker_height)."""
        return cls(
            np.asarray(track.marker_ids, dtype=np.int64).reshape(-1),
            np.asarray(track.marker_xy, dtype=np.float64).reshape(-1, 2),
            np.asarray(track.marker_normal_yaw, dtype=np.float64).reshape(-1),
            np.asarray(track.marker_height, dtype=np.float64).reshape(-1),
        )


@dataclass(frozen=True)
class Motion:
    """The robot's own motion during one frame: what smears and skews the markers in the image.

    v_units_s forward speed, w_rad_s yaw rate (positive to the left), held over the frame;
    exposure_s each row's exposure time; readout_s the rolling shutter's top-to-bottom row delay
    (0 = a global shutter).
    """

    v_units_s: float = 0.0
    w_rad_s: float = 0.0
    exposure_s: float = 0.0
    readout_s: float = 0.0

    @property
    def moves(self) -> bool:
        """Whether the frame is smeared or skewed at all."""
        return bool((self.v_units_s or self.w_rad_s) and (self.exposure_s or self.readout_s))

    def pose_at(self, pose, dt_s: float) -> tuple[float, float, float]:
        """The pose dt_s after ``pose`` on the arc of constant (v, w), world units and rad."""
        mid_yaw = float(pose[2]) + 0.5 * self.w_rad_s * dt_s
        step = self.v_units_s * dt_s
        return (float(pose[0]) + step * math.cos(mid_yaw), float(pose[1]) + step * math.sin(mid_yaw),
                float(pose[2]) + self.w_rad_s * dt_s)


@dataclass(frozen=True)
class _Layout:
    """The markers a frame draws, far to near (V of them), and where: see MarkerRenderer._layout."""

    drawn: np.ndarray  # (V,) rows of the marker arrays
    corners_px: np.ndarray  # (V, 4, 2) the black square's TL TR BR BL
    shortest: np.ndarray  # (V,) shortest side, px
    lo: np.ndarray  # (V, 2) box corner x0, y0 px
    hi: np.ndarray  # (V, 2) box corner x1, y1 px (exclusive)
    factors: np.ndarray  # (V,) supersampling factor
    facing: np.ndarray  # (M,) > 0 where the printed face looks toward the camera
    smear_px: np.ndarray  # (V, 2) the line each marker moves along during the exposure


def camera_axes(pose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World directions of the camera's x (right), y (down) and z (forward) axes for a robot yaw."""
    yaw = float(pose[2])
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([s, -c, 0.0]), np.array([0.0, 0.0, -1.0]), np.array([c, s, 0.0])


class MarkerRenderer:
    """Renders marker arrays from a camera pose; :class:`TrackRenderer` feeds it a Track's markers."""

    def __init__(
        self,
        markers: Markers,
        intrinsics: Intrinsics = D435_640X480,
        *,
        dictionary: str = "DICT_4X4_1000",
        camera_height_units: float = DEFAULT_CAMERA_HEIGHT_UNITS,
        unit_length_m: float = C.UNIT_LENGTH_M,
        marker_size_m: float | None = None,
        sky_grey: int = 170,
        floor_grey: int = 110,
    ):
        self.markers = markers
        self.intrinsics = intrinsics
        self.camera_height_units = float(camera_height_units)
        self.unit_length_m = float(unit_length_m)
        # The printed black square, in track units; the pad scales with it.
        self.marker_size_units = (
            C.MARKER_SIZE_UNITS if marker_size_m is None else float(marker_size_m) / self.unit_length_m
        )
        self.pad_size_units = self.marker_size_units * PAD_SIZE_UNITS / C.MARKER_SIZE_UNITS
        self._dictionary = aruco_dictionary(dictionary)
        self._cells = self._dictionary.markerSize + 2  # bits plus the black border
        self._textures: dict[tuple[int, int], tuple[np.ndarray, int]] = {}
        self._background = self._make_background(sky_grey, floor_grey)

    # --- scene ------------------------------------------------------------------------------------
    def _make_background(self, sky: int, floor: int) -> np.ndarray:
        """A level camera's wall above the horizon row and a darker floor below, grey uint8."""
        h, w = self.intrinsics.height, self.intrinsics.width
        rows = np.arange(h, dtype=np.float64)[:, None]
        horizon = self.intrinsics.cy
        wall = sky - 25.0 * np.clip((horizon - rows) / max(horizon, 1.0), 0, 1)
        ground = floor + 30.0 * np.clip((rows - horizon) / max(h - horizon, 1.0), 0, 1)
        column = np.where(rows < horizon, wall, ground)
        return np.ascontiguousarray(np.broadcast_to(column, (h, w)).round().astype(np.uint8))

    def _texture(self, marker_id: int, cell_px: int) -> tuple[np.ndarray, int]:
        """Marker ``marker_id`` on its pad at ``cell_px`` pixels per cell: channels grey, coverage and two
        unused ones (OpenCV warps 4 channels about twice as fast as 2, and with finer interpolation).

        Returns the texture and the pad margin in texture pixels. id -1 is the back of a board.
        """
        key = (marker_id, cell_px)
        if key not in self._textures:
            side = self._cells * cell_px
            margin = round(side * (self.pad_size_units / self.marker_size_units - 1.0) / 2.0)
            n = side + 2 * margin
            texture = np.zeros((n, n, 4), dtype=np.uint8)
            texture[:, :, :2] = 255
            if marker_id < 0:
                texture[:, :, 0] = BACK_GREY
            else:
                pattern = cv2.aruco.generateImageMarker(self._dictionary, int(marker_id), side, borderBits=1)
                texture[margin : margin + side, margin : margin + side, 0] = pattern
            self._textures[key] = (texture, margin)
        return self._textures[key]

    def marker_corners_camera(self, pose) -> np.ndarray:
        """The black squares' corners (TL, TR, BR, BL as printed) in camera axes, (M, 4, 3) units."""
        m = self.markers
        right, down, forward = camera_axes(pose)
        eye = np.array([float(pose[0]), float(pose[1]), self.camera_height_units])
        centre = np.column_stack([m.xy, m.height]) - eye  # (M, 3)
        # Marker frame: +z out of the face, +y up, +x = y cross z (the viewer's right, seen from the front).
        face_x = np.column_stack([-np.sin(m.normal_yaw), np.cos(m.normal_yaw), np.zeros(len(m.ids))])
        up = np.array([0.0, 0.0, 1.0])
        h = self.marker_size_units / 2.0
        offsets = np.array([[-1, 1], [1, 1], [1, -1], [-1, -1]], dtype=np.float64) * h  # (4, 2)
        corners = (
            centre[:, None, :]
            + offsets[None, :, 0, None] * face_x[:, None, :]
            + offsets[None, :, 1, None] * up[None, None, :]
        )
        return np.stack([corners @ right, corners @ down, corners @ forward], axis=-1)

    def marker_centres_camera(self, pose) -> np.ndarray:
        """Marker centres in camera axes, (M, 3) units: the truth a detector's (x, y, z) estimates."""
        right, down, forward = camera_axes(pose)
        eye = np.array([float(pose[0]), float(pose[1]), self.camera_height_units])
        centre = np.column_stack([self.markers.xy, self.markers.height]) - eye
        return np.stack([centre @ right, centre @ down, centre @ forward], axis=-1)

    def _project(self, points: np.ndarray) -> np.ndarray:
        """Camera-axis points (..., 3) with z > 0 -> pixels (..., 2), OpenCV's distortion model."""
        k, d = self.intrinsics.camera_matrix, self.intrinsics.dist_coeffs
        a = points[..., 0] / points[..., 2]
        b = points[..., 1] / points[..., 2]
        if np.any(d):
            k1, k2, p1, p2, k3 = d
            r2 = a * a + b * b
            radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
            a, b = (
                a * radial + 2 * p1 * a * b + p2 * (r2 + 2 * a * a),
                b * radial + p1 * (r2 + 2 * b * b) + 2 * p2 * a * b,
            )
        return np.stack([k[0, 0] * a + k[0, 2], k[1, 1] * b + k[1, 2]], axis=-1)

    # --- drawing ----------------------------------------------------------------------------------
    def _draw_marker(
        self, grey: np.ndarray, marker_id: int, corners_px: np.ndarray, box, factor: int, edge_px: float,
        smear_px=(0.0, 0.0),
    ) -> None:
        """Warp one marker's texture into ``grey`` within ``box`` (x0, y0, x1, y1) px.

        corners_px (4, 2) are the black square's TL TR BR BL, edge_px its shortest side. A camera pixel
        integrates light over its area and corner detectors are tuned for that, so the box is warped at
        ``factor`` times the resolution and area-averaged down: edges land within a few hundredths of a
        pixel of the projected geometry. smear_px (dx, dy): the line the marker moves along during the
        exposure; the warped marker (grey and coverage alike) is averaged along it.
        """
        x0, y0, x1, y1 = box
        # Magnify the texture, never minify it: bilinear magnification keeps each edge where it belongs.
        edge = edge_px * factor
        cell_px = next((c for c in reversed(_CELL_LEVELS) if c * self._cells <= edge), _CELL_LEVELS[0])
        texture, margin = self._texture(marker_id, cell_px)
        # Pixel i covers [i - 0.5, i + 0.5] (texture and image alike): the black square spans
        # [margin - 0.5, margin + side - 0.5] in the texture; image pixel p holds fine pixels
        # factor * p .. factor * p + factor - 1.
        lo, hi = margin - 0.5, margin + self._cells * cell_px - 0.5
        square = np.array([[lo, lo], [hi, lo], [hi, hi], [lo, hi]], dtype=np.float32)
        target = (corners_px - (x0, y0)) * factor + (factor - 1) / 2.0
        homography = cv2.getPerspectiveTransform(square, target.astype(np.float32))
        patch = cv2.warpPerspective(
            texture,
            homography,
            ((x1 - x0) * factor, (y1 - y0) * factor),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=0,
        )
        if factor > 1:
            patch = cv2.resize(patch, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
        if math.hypot(*smear_px) >= _MIN_SMEAR_PX:
            # Kernels to the nearest eighth of a pixel, cached: markers of one frame smear alike.
            kernel = smear_kernel(round(smear_px[0] * 8) / 8, round(smear_px[1] * 8) / 8)
            patch = cv2.filter2D(patch, -1, kernel, borderType=cv2.BORDER_CONSTANT)
        # Outside the texture both channels fall to 0 together: channel 0 is grey premultiplied by coverage.
        # region * (255 - coverage) / 255 rounded (never a tie: 255 is odd), plus grey, saturated at 255.
        region = grey[y0:y1, x0:x1]
        premultiplied, coverage = cv2.split(patch)[:2]
        cv2.add(cv2.multiply(region, cv2.bitwise_not(coverage), scale=1 / 255), premultiplied, dst=region)

    def render(self, pose, **effects) -> np.ndarray:
        """The camera image (H, W, 3) BGR uint8 from robot pose (x, y, yaw): :meth:`render_grey` in colour."""
        return cv2.cvtColor(self.render_grey(pose, **effects), cv2.COLOR_GRAY2BGR)

    def render_grey(
        self,
        pose,
        *,
        motion_blur_px: float = 0.0,
        motion_blur_angle_deg: float = 0.0,
        noise_std: float = 0.0,
        brightness: float = 0.0,
        contrast: float = 1.0,
        occluders: Sequence[tuple[float, float, float, float]] = (),
        seed: int | None = None,
        motion: Motion | None = None,
    ) -> np.ndarray:
        """The camera image (H, W) grey uint8 from robot pose (x, y, yaw) world units/rad.

        motion_blur_px: length of a linear blur (0 = none) along motion_blur_angle_deg (0 = horizontal,
        as a turning robot smears); noise_std: Gaussian noise, grey levels; brightness (added, grey
        levels) and contrast (multiplied about mid-grey); occluders: dark rectangles (x0, y0, x1, y1)
        in pixels drawn over the markers; seed: the noise's random seed. motion: the robot's own
        motion during the exposure (:class:`Motion`; ``pose`` is the pose at the middle of the centre
        row's exposure): each marker is smeared along its image path and skewed by the rolling shutter.
        """
        grey = self._background.copy()
        layout = self._layout(pose, motion)
        for v, j in enumerate(layout.drawn):
            lo, hi = layout.lo[v], layout.hi[v]
            if hi[0] <= lo[0] or hi[1] <= lo[1]:
                continue  # outside the image
            marker_id = int(self.markers.ids[j]) if layout.facing[j] > 0 else -1  # -1: the board's back
            box = (int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1]))
            self._draw_marker(grey, marker_id, layout.corners_px[v], box, int(layout.factors[v]),
                              float(layout.shortest[v]), layout.smear_px[v])
        for x0, y0, x1, y1 in occluders:
            cv2.rectangle(grey, (int(x0), int(y0)), (int(x1), int(y1)), 40, thickness=-1)
        if contrast != 1.0 or brightness != 0.0:
            grey = cv2.convertScaleAbs(grey, alpha=contrast, beta=brightness + 127.5 * (1.0 - contrast))
        if motion_blur_px >= 1.0:
            grey = cv2.filter2D(grey, -1, line_kernel(motion_blur_px, motion_blur_angle_deg))
        if noise_std > 0:
            rng = np.random.default_rng(seed)
            noisy = grey + rng.standard_normal(grey.shape, dtype=np.float32) * np.float32(noise_std)
            grey = np.clip(noisy, 0, 255).astype(np.uint8)
        return grey

    def _layout(self, pose, motion: Motion | None) -> _Layout:
        """Which markers are drawn from ``pose``, far to near, and where (corners, boxes, supersampling)."""
        corners = self.marker_corners_camera(pose)  # (M, 4, 3)
        centres = corners.mean(axis=1)
        eye = np.array([float(pose[0]), float(pose[1]), self.camera_height_units])
        to_eye = eye[:2] - self.markers.xy
        facing = to_eye[:, 0] * np.cos(self.markers.normal_yaw) + to_eye[:, 1] * np.sin(
            self.markers.normal_yaw
        )
        # Skip whatever has a pad corner behind the near plane (the pad is at most this far from a corner).
        spare = (self.pad_size_units - self.marker_size_units) * math.sqrt(0.5)
        in_front = np.all(corners[:, :, 2] > NEAR_PLANE_UNITS + spare, axis=1)
        # Cheap frustum cull on the centre direction before projecting.
        half_fov = 0.5 * self.intrinsics.hfov_rad + 0.2
        ahead = np.abs(np.arctan2(centres[:, 0], np.maximum(centres[:, 2], 1e-9))) < half_fov
        drawn = np.flatnonzero(in_front & ahead)
        drawn = drawn[np.argsort(-centres[drawn, 2], kind="stable")]  # painter's order: far to near
        corners_px = self._project(corners[drawn])  # (V, 4, 2)
        smear = np.zeros((len(drawn), 2))
        if motion is not None and motion.moves:
            corners_px, smear = self._apply_motion(pose, motion, drawn, corners_px)
        edges = np.hypot(*np.moveaxis(corners_px - corners_px[:, [3, 0, 1, 2]], -1, 0))  # (V, 4) px
        reach = edges.max(axis=1) * (self.pad_size_units / self.marker_size_units - 1.0) + 2.0
        reach = reach + 0.5 * np.hypot(smear[:, 0], smear[:, 1])
        h, w = self._background.shape
        lo = np.maximum(np.floor(corners_px.min(axis=1) - reach[:, None]), 0).astype(int)
        hi = np.minimum(np.ceil(corners_px.max(axis=1) + reach[:, None]) + 1, (w, h)).astype(int)
        factors = np.clip(_SUPERSAMPLE_PX // np.maximum((hi - lo).max(axis=1), 1), 1, _MAX_SUPERSAMPLE)
        return _Layout(drawn, corners_px, edges.min(axis=1), lo, hi, factors, facing, smear)

    def _apply_motion(self, pose, motion: Motion, drawn, corners_px):
        """Corners moved by the rolling shutter, and each marker's smear over the exposure (V, 2) px.

        Each corner's image velocity (px/s) comes from projecting it from the poses a few ms either
        side of ``pose``. Row y is exposed around (y / H - 0.5) * readout_s after the centre row, so a
        corner moves by its velocity times that (an affine skew of the marker, drawn exactly by the
        warp through the moved corners); during the exposure the marker's centre travels its mean
        velocity times exposure_s, the line it is smeared along.
        """
        dt = _VELOCITY_STEP_S
        ahead = self._project(self.marker_corners_camera(motion.pose_at(pose, dt))[drawn])
        behind = self._project(self.marker_corners_camera(motion.pose_at(pose, -dt))[drawn])
        velocity = (ahead - behind) / (2.0 * dt)  # (V, 4, 2) px/s
        row_time = (corners_px[..., 1:] / self.intrinsics.height - 0.5) * motion.readout_s
        return corners_px + velocity * row_time, velocity.mean(axis=1) * motion.exposure_s

class TrackRenderer(MarkerRenderer):
    """The synthetic camera of an offline.world.track.Track (its markers, with their heights and noise)."""

    def __init__(self, track, intrinsics: Intrinsics = D435_640X480, **options):
        self.track = track
        super().__init__(Markers.of_track(track), intrinsics, **options)
