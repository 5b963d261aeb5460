"""ArUco detection and per-marker pose: camera image -> detections (id, x, z) in track units.

cv2.aruco.ArucoDetector finds the markers (sub-pixel corner refinement); each marker's sides are then
refined as straight lines through sub-pixel edge points (onboard/perception/corners.py), and
cv2.solvePnP with SOLVEPNP_IPPE_SQUARE gives each marker's pose from its four corners. IPPE_SQUARE
can report success with a non-finite pose (an exactly fronto-parallel centred marker) or a pose that
faces away from the camera, so every pose is checked: finite, in front of the camera, face toward the
camera, and reprojection error within ``max_reproj_px``. A pose that fails is solved again with
SOLVEPNP_SQPNP; if that fails too the detection is dropped. Nothing non-finite ever leaves the detector.

Output axes are the contract's (OpenCV camera frame): x to the right (a marker on the left has negative
x), z forward, in track units (``unit_length_m`` metres each) and in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from onboard import contract as C
from onboard.camera.intrinsics import Intrinsics
from onboard.config import DaemonConfig
from onboard.errors import ConfigError
from onboard.perception.corners import dark_inside, refine_corners_on_edges

DEFAULT_MARKER_SIZE_M = C.MARKER_SIZE_UNITS * C.UNIT_LENGTH_M  # black square edge, 0.151 m
# RMS corner reprojection error above which a pose is refused, px: above what true detections
# reproject at, below the misreads (docs/perception.md, step 3).
DEFAULT_MAX_REPROJ_PX = 1.0
# Shortest marker side kept, px: smaller markers are misread as ids on the track (seen 11-18 m away at
# 5 px), and the detections' range stays where the daemon's finish rule expects it (about 9 units: a
# finish marker seen farther would end a run early); the detector still finds more markers than plain
# OpenCV (docs/perception.md, "On independently rendered frames").
DEFAULT_MIN_SIDE_PX = 10.0


class FrameSizeError(ConfigError, ValueError):
    """A frame whose size differs from the calibration's: its poses would be silently wrong."""


@dataclass(frozen=True)
class Detection:
    """One marker: id, position in track units (x right, z forward), the same in m, fit error in px."""

    id: int
    x: float
    z: float
    x_m: float
    z_m: float
    reproj_px: float


def aruco_dictionary(name: str) -> cv2.aruco.Dictionary:
    """A predefined dictionary by its OpenCV name, e.g. "DICT_4X4_1000"."""
    code = getattr(cv2.aruco, name, None) if name.startswith("DICT_") else None
    if not isinstance(code, int):
        known = ", ".join(n for n in dir(cv2.aruco) if n.startswith("DICT_"))
        raise ConfigError(f"unknown ArUco dictionary {name!r}; known: {known}")
    return cv2.aruco.getPredefinedDictionary(code)


def marker_object_points(size: float) -> np.ndarray:
    """A square marker's corners in its own frame, (4, 3), in the order ArUco reports them.

    TL, TR, BR, BL of the printed marker = (-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2), z = 0;
    the marker's +z axis comes out of the printed face. SOLVEPNP_IPPE_SQUARE requires exactly this.
    """
    h = size / 2.0
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]], dtype=np.float64)


class MarkerDetector:
    """Finds ArUco markers in a frame and estimates each one's position relative to the camera."""

    def __init__(
        self,
        intrinsics: Intrinsics,
        *,
        dictionary: str = "DICT_4X4_1000",
        marker_size_m: float = DEFAULT_MARKER_SIZE_M,
        unit_length_m: float = C.UNIT_LENGTH_M,
        max_reproj_px: float = DEFAULT_MAX_REPROJ_PX,
        min_side_px: float = DEFAULT_MIN_SIDE_PX,
        max_id: int | None = None,
        refine_edges: bool = True,
    ):
        if not (marker_size_m > 0 and math.isfinite(marker_size_m)):
            raise ConfigError(f"marker size must be a positive length in metres, got {marker_size_m}")
        if not (unit_length_m > 0 and math.isfinite(unit_length_m)):
            raise ConfigError(f"unit length must be a positive length in metres, got {unit_length_m}")
        self.intrinsics = intrinsics
        self.marker_size_m = float(marker_size_m)
        self.unit_length_m = float(unit_length_m)
        self.max_reproj_px = float(max_reproj_px)
        self.min_side_px = float(min_side_px)
        self.max_id = max_id
        self.refine_edges = refine_edges
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        # Candidates smaller than the detections kept are not worth ArUco's time (a third of it).
        params.minMarkerPerimeterRate = 4.0 * self.min_side_px / max(intrinsics.width, intrinsics.height)
        # Bits read from 8 x 8 px per cell of the unwarped marker (OpenCV: 4): blurred and dim markers
        # decode more often (docs/perception.md, "Detection and pose", step 1).
        params.perspectiveRemovePixelPerCell = 8
        self._dictionary = aruco_dictionary(dictionary)
        self._detector = cv2.aruco.ArucoDetector(self._dictionary, params)
        self._object_points = marker_object_points(self.marker_size_m)
        self._k = np.ascontiguousarray(intrinsics.camera_matrix)
        self._dist = np.ascontiguousarray(intrinsics.dist_coeffs)

    def detect_corners(self, image: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
        """Marker corners (each (4, 2) px, TL TR BR BL) and ids (K,) in a BGR, BGRA or grey uint8 frame."""
        h, w = image.shape[:2]
        if (w, h) != (self.intrinsics.width, self.intrinsics.height):
            raise FrameSizeError(
                f"frame is {w}x{h} but the calibration is for "
                f"{self.intrinsics.width}x{self.intrinsics.height}: calibrate at this size or set the "
                f"camera to {self.intrinsics.width}x{self.intrinsics.height}"
            )
        if image.ndim == 2:
            grey = image
        elif image.strides[2] == 0:  # one grey plane seen as BGR (the sim camera's frames): exact, free
            grey = image[:, :, 0]
        else:
            grey = cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
        corners, ids, _ = self._detector.detectMarkers(grey)
        if ids is None or len(ids) == 0:
            return [], np.zeros(0, dtype=np.int64)
        corners = np.array([c.reshape(4, 2) for c in corners], dtype=np.float64)
        ids = ids.reshape(-1).astype(np.int64)
        sides = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2)
        keep = sides.min(axis=1) >= self.min_side_px
        if self.max_id is not None:  # ids beyond the track's are misreads
            keep &= ids <= self.max_id
        corners, ids = corners[keep], ids[keep]
        if not len(ids):
            return [], ids
        if self.refine_edges:
            cells = self._dictionary.markerSize + 2
            corners = refine_corners_on_edges(grey, corners, cells)
            keep = dark_inside(grey, corners, cells)  # not a pad's outline
            corners, ids = corners[keep], ids[keep]
        return list(corners), ids

    def solve_pose(self, corners: np.ndarray) -> tuple[np.ndarray, float] | None:
        """One marker's translation (3,) m in camera axes and RMS reprojection error px, or None."""
        corners = np.ascontiguousarray(corners, dtype=np.float64).reshape(4, 1, 2)
        for method in (cv2.SOLVEPNP_IPPE_SQUARE, cv2.SOLVEPNP_SQPNP):
            try:
                ok, rvec, tvec = cv2.solvePnP(self._object_points, corners, self._k, self._dist, flags=method)
            except cv2.error:
                continue
            if not ok or not (np.isfinite(rvec).all() and np.isfinite(tvec).all()):
                continue
            tvec = tvec.reshape(3)
            if tvec[2] <= 0:  # behind the camera
                continue
            rotation, _ = cv2.Rodrigues(rvec)
            if rotation[2, 2] >= 0:  # the printed face would look away from the camera
                continue
            projected, _ = cv2.projectPoints(self._object_points, rvec, tvec, self._k, self._dist)
            squared = ((projected.reshape(4, 2) - corners.reshape(4, 2)) ** 2).sum(axis=1)  # per corner, px^2
            error = math.sqrt(float(squared.sum()) / 4)  # RMS over the 4 corners
            if math.isfinite(error) and error <= self.max_reproj_px:
                return tvec, error
        return None

    def detect(self, image: np.ndarray) -> list[Detection]:
        """The markers in a frame with their positions, in the order ArUco found them."""
        corners, ids = self.detect_corners(image)
        detections = []
        for marker_id, marker_corners in zip(ids, corners, strict=True):
            pose = self.solve_pose(marker_corners)
            if pose is None:
                continue
            tvec, error = pose
            x_m, z_m = float(tvec[0]), float(tvec[2])
            detections.append(
                Detection(
                    id=int(marker_id),
                    x=x_m / self.unit_length_m,
                    z=z_m / self.unit_length_m,
                    x_m=x_m,
                    z_m=z_m,
                    reproj_px=error,
                )
            )
        return detections


def policy_marker_size_m(unit_length_m: float) -> float:
    """The printed marker's black square at this track scale (marker sheets print at this size), m."""
    return C.MARKER_SIZE_UNITS * unit_length_m


def build_detector(config: DaemonConfig, intrinsics: Intrinsics, unit_length_m: float) -> MarkerDetector:
    """The daemon's MarkerDetector for this configuration and track unit (m).

    The marker size is camera.marker_size_m, else the contract's size at this track unit. With the
    track's pair count known (run.pairs) ids beyond the track's last, 2 * pairs, are dropped: they can
    only be misreads (distant markers' bits), and one would otherwise enter the state.
    """
    pairs = config.run.pairs
    return MarkerDetector(
        intrinsics,
        dictionary=config.camera.dictionary,
        marker_size_m=config.camera.marker_size_m or policy_marker_size_m(unit_length_m),
        unit_length_m=unit_length_m,
        max_id=2 * pairs if pairs else None,
    )
