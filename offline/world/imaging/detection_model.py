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

Glare has its own table by distance, signal and g (the highlight's peak as a fraction of a white
pad's light, offline/world/imaging/formation.py pad_glare: the rule the image formation draws by).
For a robot whose episode has glare, each candidate's g comes from its id, normal and bearing to the
camera. The glare table gives the fraction of pads glare leaves, P_glare(g) / P_glare(0) (at most 1,
not rising with g), and adds rms(g)^2 - rms(0)^2 (at least 0) to each error's variance. The detector finds a
glared pad in nearly every frame or in nearly none (the highlight's place on a pad is fixed, and so is
the light that makes it: docs/detection_model.md, by id), so the loss is not drawn per frame: each
robot's episode ranks its pads at random (a rank in [0, 1) per id, :func:`pad_rank`), and a pad is
lost while its rank is not below that fraction. Which pads a room's lamps blank is chance; that the
same ones stay blank for the whole episode is what makes glare lose a pair.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from offline.world.imaging.formation import REFERENCE_EXPOSURE_MS, blur_length_px, pad_glare
from onboard.errors import ConfigError

TABLE_PATH = Path(__file__).resolve().parents[3] / "docs" / "detection_model.json"
AXES = ("distance_units", "viewing_angle_deg", "blur_px", "signal", "gain")
GLARE_AXES = ("distance_units", "signal", "glare")
LOG_AXES = ("signal", "gain")
MEASURED_FOCAL_PX = 612.4  # the D435_640X480 calibration the table was measured with
MISSING_ERROR_UNITS = 0.5  # the error std of a cell with no detection (it is rarely drawn)
GOLDEN_RATIO_FRACTION = 0.6180339887498949


class DetectionModel:
    """The measured tables: ``lookup`` gives P(detect) and the x and z error std (units), ``lookup_glare``
    the fraction of pads glare leaves and its extra x and z error std."""

    def __init__(self, table: dict):
        try:
            self.axes = [np.asarray(table["axes"][name], dtype=np.float64) for name in AXES]
            values = [np.asarray(table[key], dtype=np.float64) for key in ("p_detect", "x_rms_units",
                                                                           "z_rms_units")]
            glare = table["glare"]
            self.glare_axes = [np.asarray(glare["axes"][name], dtype=np.float64) for name in GLARE_AXES]
            glare_values = [np.asarray(glare[key], dtype=np.float64) for key in ("p_detect", "x_rms_units",
                                                                                 "z_rms_units")]
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"detection model table: missing or bad {exc}") from None
        for axes, table_values in ((self.axes, values), (self.glare_axes, glare_values)):
            shape = tuple(len(a) for a in axes)
            if any(v.shape != shape for v in table_values):
                raise ConfigError(f"detection model table: values are not on its {shape} grid")
        if self.glare_axes[2][0] != 0.0:
            raise ConfigError("detection model table: the glare table's g axis must start at 0")
        self._grid = _log_grid(AXES, self.axes)
        self.values = np.stack([values[0]] + [_fill_missing(v) for v in values[1:]], axis=-1)
        self._glare_grid = _log_grid(GLARE_AXES, self.glare_axes)
        self.glare_values = _glare_effect(*glare_values)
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
        return _interpolate(AXES, self._grid, self.values,
                            (distance_units, viewing_angle_deg, blur_px, signal, gain))

    def lookup_glare(self, distance_units, signal, glare):
        """(fraction of pads glare leaves, extra x std, extra z std) for glare g at the given points."""
        return _interpolate(GLARE_AXES, self._glare_grid, self.glare_values, (distance_units, signal, glare))


def pad_rank(ids, shift) -> np.ndarray:
    """Each pad's rank under glare in [0, 1) for an episode's ``shift`` (uniform in [0, 1), drawn per
    episode): the fractional part of id x the golden ratio plus the shift, so that over episodes every
    pad's rank is uniform and the pads of one stretch of track are spread over the ranks."""
    return np.modf(np.asarray(ids, dtype=np.float64) * GOLDEN_RATIO_FRACTION + shift)[0]


def _log_grid(names, axes) -> list[np.ndarray]:
    return [np.log(a) if name in LOG_AXES else a for name, a in zip(names, axes, strict=True)]


def _interpolate(names, grid, values, coords):
    """Multilinear interpolation of values (*grid shape, 3) at coords (broadcast together), held at
    the grid's edges beyond it: three arrays."""
    coords = np.broadcast_arrays(*(np.asarray(c, dtype=np.float64) for c in coords))
    lows, fracs = [], []
    for name, axis, c in zip(names, grid, coords, strict=True):
        c = np.log(np.maximum(c, 1e-9)) if name in LOG_AXES else c
        c = np.clip(c, axis[0], axis[-1])
        low = np.clip(np.searchsorted(axis, c, side="right") - 1, 0, len(axis) - 2)
        lows.append(low)
        fracs.append((c - axis[low]) / (axis[low + 1] - axis[low]))
    out = np.zeros((*coords[0].shape, 3))
    for corner in itertools.product((0, 1), repeat=len(names)):
        weight = np.ones(coords[0].shape)
        for bit, frac in zip(corner, fracs, strict=True):
            weight = weight * (frac if bit else 1.0 - frac)
        index = tuple(low + bit for low, bit in zip(lows, corner, strict=True))
        out += weight[..., None] * values[index]
    return out[..., 0], out[..., 1], out[..., 2]


def _glare_effect(p, x_rms, z_rms) -> np.ndarray:
    """The glare table's (distance, signal, g) counts as (fraction of pads glare leaves, extra x std,
    extra z std): P(g) / P(0), 1 where P(0) is 0, and never more than at a lower g (a brighter highlight
    brings no pad back: the measurement's ups are its sampling noise); the extra std sqrt(rms(g)^2 -
    rms(0)^2), at least 0. A cell without detections takes the error at g = 0 from the nearest nearer
    distance (as the base table) and at g > 0 that of the next lower g."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(p[..., :1] > 0, p / p[..., :1], 1.0)
    left = np.minimum.accumulate(np.minimum(ratio, 1.0), axis=-1)
    extra = []
    for rms in (x_rms, z_rms):
        rms = rms.copy()
        rms[..., 0] = _fill_missing(rms[..., 0])
        for i in range(1, rms.shape[-1]):
            rms[..., i] = np.where(np.isnan(rms[..., i]), rms[..., i - 1], rms[..., i])
        extra.append(np.sqrt(np.maximum(rms**2 - rms[..., :1] ** 2, 0.0)))
    return np.stack([left, *extra], axis=-1)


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
    its episode's exposure and signal (light x gain x exposure / REFERENCE_EXPOSURE_MS), gain, glare
    (None when no robot's episode has any: the glare table is not consulted) and the shift of its
    pads' ranks under glare (:func:`pad_rank`)."""

    model: DetectionModel
    v_units_s: np.ndarray
    w_rad_s: np.ndarray
    exposure_s: np.ndarray
    signal: np.ndarray
    gain: np.ndarray
    glare: np.ndarray | None = None
    glare_shift: np.ndarray | float = 0.0

    @classmethod
    def of(cls, samples, v_units_s, w_rad_s, model: DetectionModel | None = None,
           glare_shift=0.0) -> Sight:
        """From each robot's ConditionSample (offline/world/conditions.py) and its (v, w) this step."""
        exposure_ms, gain, light, glare = (np.array([getattr(s, name) for s in samples], dtype=np.float64)
                                           for name in ("exposure_ms", "gain", "light", "glare"))
        return cls.of_arrays(exposure_ms, gain, light, v_units_s, w_rad_s, model, glare, glare_shift)

    @classmethod
    def of_arrays(cls, exposure_ms, gain, light, v_units_s, w_rad_s,
                  model: DetectionModel | None = None, glare=None, glare_shift=0.0) -> Sight:
        """From per-robot (R,) arrays of the samples' exposure (ms), gain, light and glare, (v, w), and
        the episodes' shifts of the pads' ranks under glare."""
        exposure_ms = np.asarray(exposure_ms, dtype=np.float64)
        glare = None if glare is None or not np.any(np.asarray(glare) > 0) else np.asarray(glare, np.float64)
        return cls(model or DetectionModel.load(), np.asarray(v_units_s, dtype=np.float64),
                   np.asarray(w_rad_s, dtype=np.float64), exposure_ms / 1000.0,
                   light * gain * exposure_ms / REFERENCE_EXPOSURE_MS, np.asarray(gain, dtype=np.float64),
                   glare, np.asarray(glare_shift, dtype=np.float64))

    def detect(self, focal_px: float, x, z, distance2, cos_view, rng: np.random.Generator, pads=None):
        """Which of the (K, R) candidates the detector finds, and their noisy x, z (units).

        x, z: camera axes; distance2: squared distance; cos_view: cosine between the marker's normal
        and the line of sight. The step's blur is the closed form at each marker's place. pads: the
        candidates' (ids, normal yaw rad, bearing rad from the marker to the camera), (K, R) each, for
        the glare rule; needed when :attr:`glare` is set.
        """
        distance = np.sqrt(distance2) * (MEASURED_FOCAL_PX / focal_px)
        angle = np.degrees(np.arccos(np.clip(cos_view, -1.0, 1.0)))
        with np.errstate(divide="ignore", invalid="ignore"):
            blur = np.abs(blur_length_px(self.v_units_s, self.w_rad_s, self.exposure_s, focal_px, x,
                                         np.maximum(z, 1e-3)))
        p, x_std, z_std = self.model.lookup(distance, angle, blur, self.signal, self.gain)
        found = rng.random(p.shape) < p
        if self.glare is not None:  # glare blanks the same pads frame after frame: by rank, not by a draw
            ids, normal_yaw, bearing = pads
            g = pad_glare(self.glare, ids, normal_yaw, bearing, np.nan_to_num(cos_view))
            left, x_extra, z_extra = self.model.lookup_glare(distance, self.signal, g)
            found &= pad_rank(ids, self.glare_shift) < left
            x_std, z_std = np.hypot(x_std, x_extra), np.hypot(z_std, z_extra)
        x = x + x_std * rng.standard_normal(p.shape)
        z = z + z_std * rng.standard_normal(p.shape)
        return found, x.astype(np.float32), z.astype(np.float32)
