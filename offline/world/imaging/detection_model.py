"""The detector's measured behaviour: P(detect) and the error of x and z for a marker seen at a given
distance, viewing angle, blur and signal, from the committed table docs/detection_model.json.

benches/bench_detection_model.py measured the daemon's detector on rendered frames through the image
formation over a grid (docs/detection_model.md); :class:`DetectionModel` interpolates that grid
multilinearly (signal and gain on a log scale) and holds values at the grid's edges beyond it. The
simulator's camera (offline/world/camera.py) draws detections and their errors from it under every
condition but ``ideal``, given the step's :class:`Sight`: each robot's motion (the blur comes from
offline/world/imaging/formation.py's closed form, the same the image tests check) and its episode's
exposure, light and gain. The table was measured with the D435 calibration; another focal length
is looked up at the distance where a marker has the same size in pixels.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from offline.world.imaging.formation import REFERENCE_EXPOSURE_MS, blur_length_px
from onboard.errors import ConfigError

TABLE_PATH = Path(__file__).resolve().parents[3] / "docs" / "detection_model.json"
AXES = ("distance_units", "viewing_angle_deg", "blur_px", "signal", "gain")
LOG_AXES = ("signal", "gain")
MEASURED_FOCAL_PX = 612.4  # the D435_640X480 calibration the table was measured with
MISSING_ERROR_UNITS = 0.5  # the error std of a cell with no detection (it is rarely drawn)


class DetectionModel:
    """The measured table: ``lookup`` gives P(detect) and the x and z error std (units)."""

    def __init__(self, table: dict):
        try:
            self.axes = [np.asarray(table["axes"][name], dtype=np.float64) for name in AXES]
            values = [np.asarray(table[key], dtype=np.float64) for key in ("p_detect", "x_rms_units",
                                                                           "z_rms_units")]
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"detection model table: missing or bad {exc}") from None
        shape = tuple(len(a) for a in self.axes)
        if any(v.shape != shape for v in values):
            raise ConfigError(f"detection model table: values are not on its {shape} grid")
        self._grid = [np.log(a) if name in LOG_AXES else a for name, a in zip(AXES, self.axes, strict=True)]
        self.values = np.stack([values[0]] + [_fill_missing(v) for v in values[1:]], axis=-1)
        self.max_distance_units = float(self.axes[0][-1])

    @staticmethod
    @lru_cache(maxsize=2)
    def load(path: str | Path = TABLE_PATH) -> DetectionModel:
        """The committed table (no download: a missing file is a ConfigError naming the bench)."""
        try:
            return DetectionModel(json.loads(Path(path).read_text()))
        except FileNotFoundError:
            raise ConfigError(f"{path} is missing (python benches/bench_detection_model.py)") from None

    def lookup(self, distance_units, viewing_angle_deg, blur_px, signal, gain):
        """(P(detect), x std, z std) interpolated at the given points (arrays broadcast together)."""
        coords = np.broadcast_arrays(*(np.asarray(c, dtype=np.float64) for c in
                                       (distance_units, viewing_angle_deg, blur_px, signal, gain)))
        lows, fracs = [], []
        for name, grid, c in zip(AXES, self._grid, coords, strict=True):
            c = np.log(np.maximum(c, 1e-9)) if name in LOG_AXES else c
            c = np.clip(c, grid[0], grid[-1])
            low = np.clip(np.searchsorted(grid, c, side="right") - 1, 0, len(grid) - 2)
            lows.append(low)
            fracs.append((c - grid[low]) / (grid[low + 1] - grid[low]))
        out = np.zeros((*coords[0].shape, 3))
        for corner in itertools.product((0, 1), repeat=len(AXES)):
            weight = np.ones(coords[0].shape)
            for bit, frac in zip(corner, fracs, strict=True):
                weight = weight * (frac if bit else 1.0 - frac)
            index = tuple(low + bit for low, bit in zip(lows, corner, strict=True))
            out += weight[..., None] * self.values[index]
        return out[..., 0], out[..., 1], out[..., 2]


def _fill_missing(values: np.ndarray) -> np.ndarray:
    """Cells without a detection take the error of the nearest nearer distance that had one (errors
    grow with distance), else MISSING_ERROR_UNITS."""
    out = values.copy()
    for i in range(1, len(out)):
        out[i] = np.where(np.isnan(out[i]), out[i - 1], out[i])
    return np.where(np.isnan(out), MISSING_ERROR_UNITS, out)


@dataclass(frozen=True)
class Sight:
    """What the simulator's camera needs besides geometry, per robot (R,) this step: its motion and
    its episode's exposure and signal (light x gain x exposure / REFERENCE_EXPOSURE_MS) and gain."""

    model: DetectionModel
    v_units_s: np.ndarray
    w_rad_s: np.ndarray
    exposure_s: np.ndarray
    signal: np.ndarray
    gain: np.ndarray

    @classmethod
    def of(cls, samples, v_units_s, w_rad_s, model: DetectionModel | None = None) -> Sight:
        """From each robot's ConditionSample (offline/world/conditions.py) and its (v, w) this step."""
        exposure_ms, gain, light = (np.array([getattr(s, name) for s in samples], dtype=np.float64)
                                    for name in ("exposure_ms", "gain", "light"))
        return cls.of_arrays(exposure_ms, gain, light, v_units_s, w_rad_s, model)

    @classmethod
    def of_arrays(cls, exposure_ms, gain, light, v_units_s, w_rad_s,
                  model: DetectionModel | None = None) -> Sight:
        """From per-robot (R,) arrays of the samples' exposure (ms), gain and light, and (v, w)."""
        exposure_ms = np.asarray(exposure_ms, dtype=np.float64)
        return cls(model or DetectionModel.load(), np.asarray(v_units_s, dtype=np.float64),
                   np.asarray(w_rad_s, dtype=np.float64), exposure_ms / 1000.0,
                   light * gain * exposure_ms / REFERENCE_EXPOSURE_MS, np.asarray(gain, dtype=np.float64))

    def detect(self, focal_px: float, x, z, distance2, cos_view, rng: np.random.Generator):
        """Which of the (K, R) candidates the detector finds, and their noisy x, z (units).

        x, z: camera axes; distance2: squared distance; cos_view: cosine between the marker's normal
        and the line of sight. The step's blur is the closed form at each marker's place.
        """
        distance = np.sqrt(distance2) * (MEASURED_FOCAL_PX / focal_px)
        angle = np.degrees(np.arccos(np.clip(cos_view, -1.0, 1.0)))
        with np.errstate(divide="ignore", invalid="ignore"):
            blur = np.abs(blur_length_px(self.v_units_s, self.w_rad_s, self.exposure_s, focal_px, x,
                                         np.maximum(z, 1e-3)))
        p, x_std, z_std = self.model.lookup(distance, angle, blur, self.signal, self.gain)
        found = rng.random(p.shape) < p
        x = x + x_std * rng.standard_normal(p.shape)
        z = z + z_std * rng.standard_normal(p.shape)
        return found, x.astype(np.float32), z.astype(np.float32)

