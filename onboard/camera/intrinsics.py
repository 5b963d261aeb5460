"""Camera intrinsics and their calibration file: :class:`Intrinsics`, the D435 preset, load and save.

The calibration file is JSON in OpenCV's pinhole model and distortion order (see docs/perception.md,
"Calibration file"); ``racer calibrate`` writes one. A bad file is a ConfigError naming the file.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from onboard.errors import ConfigError


@dataclass(frozen=True, eq=False)
class Intrinsics:
    """Pinhole camera intrinsics for one image size (pixels), OpenCV's model and distortion order."""

    width: int
    height: int
    camera_matrix: np.ndarray  # (3, 3) [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], pixels
    dist_coeffs: np.ndarray  # (5,) k1, k2, p1, p2, k3

    def __post_init__(self):
        k = np.array(self.camera_matrix, dtype=np.float64).reshape(3, 3)
        d = np.array(self.dist_coeffs, dtype=np.float64).reshape(-1)
        if d.shape != (5,):
            raise ConfigError(f"dist_coeffs must hold 5 numbers (k1, k2, p1, p2, k3), got {d.size}")
        if not (np.all(np.isfinite(k)) and np.all(np.isfinite(d))):
            raise ConfigError("camera_matrix and dist_coeffs must be finite numbers")
        if k[0, 0] <= 0 or k[1, 1] <= 0 or k[2, 2] != 1 or k[1, 0] or k[2, 0] or k[2, 1]:
            raise ConfigError("camera_matrix must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0")
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise ConfigError(f"image size must be positive, got {self.width}x{self.height}")
        k.setflags(write=False)
        d.setflags(write=False)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        object.__setattr__(self, "camera_matrix", k)
        object.__setattr__(self, "dist_coeffs", d)

    @classmethod
    def pinhole(cls, width: int, height: int, fx: float, fy: float, cx: float, cy: float) -> Intrinsics:
        """Distortion-free intrinsics from focal lengths and principal point, pixels."""
        return cls(width, height, np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]], float), np.zeros(5))

    fx = property(lambda self: float(self.camera_matrix[0, 0]), doc="Focal length along x, px.")
    fy = property(lambda self: float(self.camera_matrix[1, 1]), doc="Focal length along y, px.")
    cx = property(lambda self: float(self.camera_matrix[0, 2]), doc="Principal point x, px.")
    cy = property(lambda self: float(self.camera_matrix[1, 2]), doc="Principal point y, px.")

    @property
    def hfov_rad(self) -> float:
        """Horizontal field of view, rad."""
        return math.atan2(self.cx, self.fx) + math.atan2(self.width - self.cx, self.fx)

    def to_dict(self) -> dict:
        """The calibration file's JSON form."""
        return {
            "width": self.width,
            "height": self.height,
            "camera_matrix": self.camera_matrix.tolist(),
            "dist_coeffs": self.dist_coeffs.tolist(),
        }


# One D435 unit's colour intrinsics at 640x480 (units differ: calibrate or read them from the device).
D435_640X480 = Intrinsics.pinhole(640, 480, fx=612.4, fy=610.7, cx=314.3, cy=237.8)


def load_calibration(path: str | os.PathLike) -> Intrinsics:
    """Read a calibration JSON file (see :meth:`Intrinsics.to_dict`); ConfigError on a bad file."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"calibration file {path} does not exist (`racer calibrate` makes one)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read calibration file {path}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"calibration file {path} is not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"calibration file {path} must hold a JSON object")
    missing = [key for key in ("width", "height", "camera_matrix", "dist_coeffs") if key not in data]
    if missing:
        raise ConfigError(f"calibration file {path} lacks {', '.join(missing)}")
    try:
        width, height = data["width"], data["height"]
        if not (isinstance(width, int) and isinstance(height, int)):
            raise ConfigError("width and height must be integers")
        k = np.array(data["camera_matrix"], dtype=np.float64)
        if k.shape != (3, 3):
            raise ConfigError(f"camera_matrix must be 3x3, got shape {k.shape}")
        return Intrinsics(width, height, k, np.array(data["dist_coeffs"], dtype=np.float64))
    except ConfigError as exc:
        raise ConfigError(f"calibration file {path}: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"calibration file {path}: not numbers where numbers belong ({exc})") from None


def save_calibration(intrinsics: Intrinsics, path: str | os.PathLike) -> None:
    """Write intrinsics as a calibration JSON file."""
    Path(path).write_text(json.dumps(intrinsics.to_dict(), indent=2) + "\n")
