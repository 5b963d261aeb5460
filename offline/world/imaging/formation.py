"""The camera's image formation on top of the renderer: light, exposure, gain, glare, lens, sensor.

offline/world/render.py draws what a pinhole camera would see of the markers in one instant, smeared
and skewed by the robot's motion when given a :class:`~offline.world.render.Motion`. An
:class:`ImageFormation` turns that into the frame a D435 colour sensor gives under one episode's
conditions (offline/world/conditions.py ConditionSample), in this order:

0. lens distortion: the calibration's (k1, k2, p1, p2, k3) applied to the rendered frame with a
   remap (each output pixel reads the pinhole image where cv2.undistortPoints puts it), when the
   conditions ask for it;
1. scene light: the renderer's grey g (0..255) is the lab's light off paper; black ink reflects
   INK_REFLECTANCE of what the white pad does, so the light reaching the sensor is
   ``b + (1 - b) g / 255`` of a white pad's (b = INK_REFLECTANCE);
2. glare: a specular highlight on a pad seen from near the direction in which it mirrors the room's
   lights (a direction fixed per marker, within GLARE_SPREAD_DEG of its normal; a Gaussian lobe of
   GLARE_LOBE_DEG around it), a Gaussian spot whose peak is g = ``glare`` x facing^2 x lobe of a white
   pad's light, facing the cosine between the pad's normal and the line of sight (:func:`pad_glare`,
   the rule the simulator's camera applies too), at a place on the pad per id and episode (the room's);
3. exposure: the signal in grey levels is ``255 * light * gain * exposure_ms / REFERENCE_EXPOSURE_MS``
   times that (a white pad in the lab's light at the reference exposure and gain 1 is full white, as
   the renderer draws it);
4. sensor noise: shot noise (variance SHOT_NOISE_VARIANCE * gain * signal, grey levels squared) plus
   read noise (``read_noise * gain``), then clipped to 0..255 and quantised to uint8 (a pixel
   saturated far beyond white reads 255). Noise is cut from a bank of
   normal draws made once per camera (seeded), at a per-frame offset mixed from (seed, frame index):
   the same seed and frame index give the same frame, and drawing 300 k normals per frame is avoided.

Motion blur and rolling shutter (drawn by the renderer): :meth:`ImageFormation.motion` is the
Motion for the robot's (v, w) during the frame, with the condition's exposure and readout. To first
order a marker at camera-axis (x, z) smears horizontally by :func:`blur_length_px` (rotation
``w t fx (1 + (x / z)^2)`` and translation ``v t fx x / z^2``, signed, added); the tests hold the
rendered smear to this closed form and the simulator's camera uses it.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from offline.world.render import Motion
from onboard.camera.intrinsics import Intrinsics

REFERENCE_EXPOSURE_MS = 25.0  # the exposure at which the lab's light at gain 1 fills a white pad
INK_REFLECTANCE = 0.05  # matte black toner against white paper (estimate: 4-8 %)
SHOT_NOISE_VARIANCE = 4.0 / 255.0  # grey levels^2 per grey level at gain 1: std 2 at white (estimate)
GLARE_SIGMA_PADS = 0.18  # the highlight's std as a fraction of the pad's side
GLARE_SPREAD_DEG = 40.0  # a pad's reflection of the lights comes from within +/- this of its normal
GLARE_LOBE_DEG = 12.0  # and is seen within about this (std) of that direction (estimate)
_BANK_MARGIN = 64  # the noise bank is this many pixels larger than a frame each way
_MASK64 = (1 << 64) - 1


def blur_length_px(v_units_s, w_rad_s, exposure_s, fx_px, x, z):
    """Signed horizontal smear (px) of a point at camera-axis x (right), z (forward), track units,
    while the robot moves at v (units/s forward) and w (rad/s, left positive) for exposure_s."""
    x, z = np.asarray(x, dtype=np.float64), np.asarray(z, dtype=np.float64)
    slope = x / z
    return fx_px * exposure_s * (w_rad_s * (1.0 + slope * slope) + v_units_s * x / (z * z))


def pad_glare(glare, ids, normal_yaw_rad, bearing_rad, facing):
    """g: the glare highlight's peak on each pad as a fraction of a white pad's light, for an episode's
    ``glare`` and pads of these ids and normal yaws seen at ``bearing_rad`` (world yaw of the line from
    the pad to the camera) with ``facing`` (cosine between the normal and that line); 0 for a pad facing
    away. Arrays broadcast: the formation's (M,) markers, the simulator's (K, R) candidates."""
    # A lamp's reflection reaches the camera only from around one direction per pad: the pad's normal
    # turned by a fixed angle per marker id (within GLARE_SPREAD_DEG), the lobe GLARE_LOBE_DEG about it.
    mirror = normal_yaw_rad + np.radians(GLARE_SPREAD_DEG) * (np.modf(ids * 0.7548777)[0] - 0.5) * 2
    off = np.angle(np.exp(1j * (bearing_rad - mirror)))
    lobe = np.exp(-0.5 * (off / np.radians(GLARE_LOBE_DEG)) ** 2)
    return glare * np.where(facing > 0, facing**2 * lobe, 0.0)


def pinhole_of(intrinsics: Intrinsics) -> Intrinsics:
    """The same camera without lens distortion (what the renderer draws before the lens is applied)."""
    k = intrinsics.camera_matrix
    return Intrinsics.pinhole(intrinsics.width, intrinsics.height, k[0, 0], k[1, 1], k[0, 2], k[1, 2])


def distortion_maps(intrinsics: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """cv2.remap maps that distort a pinhole image: output pixel (u, v) reads the pinhole image at
    cv2.undistortPoints((u, v)), in fixed point (cv2.convertMaps) for a fast remap."""
    w, h = intrinsics.width, intrinsics.height
    grid = np.stack(np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64)), axis=-1)
    k = intrinsics.camera_matrix
    source = cv2.undistortPoints(grid.reshape(-1, 1, 2), k, intrinsics.dist_coeffs, P=k).reshape(h, w, 2)
    return cv2.convertMaps(source.astype(np.float32), None, cv2.CV_16SC2)


def bank_offset(seed: int, frame_index: int) -> tuple[int, int]:
    """The noise bank's (row, column) offset for a frame: a 64-bit mix (splitmix64's finaliser) of
    the seed and the frame index, a thousand times cheaper than a seeded numpy generator."""
    x = (int(seed) * 0x9E3779B97F4A7C15 + int(frame_index) * 0xBF58476D1CE4E5B9 + 1) & _MASK64
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK64
    x ^= x >> 31
    return x % _BANK_MARGIN, (x >> 16) % _BANK_MARGIN


class ImageFormation:
    """One episode's camera: the conditions' light, exposure, gain, glare, lens and noise.

    ``sample`` is a ConditionSample (offline/world/conditions.py); ``intrinsics`` the calibration the
    detector uses (its distortion is applied when sample.lens_distortion); ``seed`` seeds the noise and
    the glare highlights' places (``highlight_shift``, two fractions in [0, 1) that shift every id's
    place on its pad; given, they fix the room). Render frames with a renderer built on
    :attr:`render_intrinsics` and :meth:`render`.
    """

    def __init__(self, sample, intrinsics: Intrinsics, *, seed: int = 0, highlight_shift=None):
        self.sample = sample
        self.intrinsics = intrinsics
        self.seed = int(seed)
        distorted = bool(sample.lens_distortion) and bool(np.any(intrinsics.dist_coeffs))
        self.render_intrinsics = pinhole_of(intrinsics) if distorted else intrinsics
        self._maps = distortion_maps(intrinsics) if distorted else None
        self.scale = sample.light * sample.gain * sample.exposure_ms / REFERENCE_EXPOSURE_MS
        self.read_std = sample.read_noise * sample.gain
        self.noisy = self.read_std > 0 or sample.exposure_ms > 0
        # Steps 1 and 4 per grey level: the ink's and the pad's light, times the exposure.
        reflected = INK_REFLECTANCE + (1.0 - INK_REFLECTANCE) * np.arange(256) / 255.0
        signal = 255.0 * self.scale * reflected
        self._signal_of_grey = signal.astype(np.float32).reshape(1, 256)
        shot = SHOT_NOISE_VARIANCE * sample.gain * np.minimum(signal, 255.0)
        self._noise_std_of_grey = np.sqrt(shot + self.read_std**2).astype(np.float32).reshape(1, 256)
        bank_shape = (intrinsics.height + _BANK_MARGIN, intrinsics.width + _BANK_MARGIN)
        self._bank = np.random.default_rng(self.seed).standard_normal(bank_shape, dtype=np.float32)
        # Where on each pad the glare highlight sits is the room's: drawn per episode (from the seed),
        # as the simulator ranks the pads glare takes per episode (detection_model.pad_rank).
        if highlight_shift is None:
            highlight_shift = np.random.default_rng([self.seed, 2]).random(2)
        self.highlight_shift = tuple(float(x) for x in highlight_shift)

    @property
    def is_identity(self) -> bool:
        """True for the ideal conditions: frames are the renderer's, untouched."""
        return bool(self.sample.is_ideal)

    def motion(self, v_units_s: float, w_rad_s: float) -> Motion:
        """The renderer's Motion for the robot's (v units/s, w rad/s) during a frame."""
        s = self.sample
        return Motion(float(v_units_s), float(w_rad_s), s.exposure_ms / 1000.0, s.rolling_shutter_ms / 1000.0)

    def render(self, renderer, pose, v_units_s: float = 0.0, w_rad_s: float = 0.0, frame_index: int = 0):
        """The frame (H, W) grey uint8 from pose (x, y, yaw) at the middle of the exposure."""
        if self.is_identity:
            return renderer.render_grey(pose)
        grey = renderer.render_grey(pose, motion=self.motion(v_units_s, w_rad_s))
        return self.expose(grey, renderer, pose, frame_index)

    def expose(self, grey: np.ndarray, renderer, pose, frame_index: int = 0, glare=None) -> np.ndarray:
        """Steps 0-4 of the module docstring on a rendered pinhole frame (H, W) uint8.

        ``glare``: each of the renderer's markers' g (M,) (fraction of a white pad's light), by default
        the sample's by :meth:`pad_glare`; the detection bench sets it directly.
        For speed the lens is applied to the rendered grey first (it is geometry, the rest per pixel),
        the light and exposure and the noise's std are lookup tables of that grey (so the shot noise
        follows the light before glare, which only brightens small spots), and glare is placed
        through the lens's projection.
        """
        if self._maps is not None:
            grey = cv2.remap(grey, *self._maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        signal = cv2.LUT(grey, self._signal_of_grey)  # steps 1 and 4: float32 grey levels, unclipped
        if glare is None and self.sample.glare > 0:
            glare = self.pad_glare(renderer, pose)
        if glare is not None:
            self._add_glare(signal, renderer, pose, np.asarray(glare, dtype=np.float64))
        if self.noisy:  # a saturated pixel (far over 255) reads 255 whatever its noise
            h, w = signal.shape
            dy, dx = bank_offset(self.seed, frame_index)
            noise = cv2.multiply(cv2.LUT(grey, self._noise_std_of_grey), self._bank[dy : dy + h, dx : dx + w])
            cv2.add(signal, noise, dst=signal)
        cv2.max(signal, 0.0, dst=signal)
        return cv2.convertScaleAbs(signal)  # rounded, saturated at 255

    def pad_glare(self, renderer, pose) -> np.ndarray:
        """g (M,) of the renderer's markers seen from pose under this episode's glare (:func:`pad_glare`)."""
        m = renderer.markers
        to_marker = m.xy - np.asarray(pose[:2], dtype=np.float64)
        facing = -(to_marker[:, 0] * np.cos(m.normal_yaw) + to_marker[:, 1] * np.sin(m.normal_yaw))
        facing /= np.maximum(np.hypot(to_marker[:, 0], to_marker[:, 1]), 1e-9)  # cos, line of sight
        bearing = np.arctan2(-to_marker[:, 1], -to_marker[:, 0])  # from the pad to the camera
        return pad_glare(self.sample.glare, m.ids, m.normal_yaw, bearing, facing)

    def _add_glare(self, signal: np.ndarray, renderer, pose, glare: np.ndarray) -> None:
        """A Gaussian highlight of peak ``glare`` (M,) of a white pad's light on every pad in front of
        the camera (in place)."""
        m = renderer.markers
        centres = renderer.marker_centres_camera(pose)  # (M, 3) camera axes, units
        strength = 255.0 * self.scale * glare  # peak, grey levels
        lit = np.flatnonzero((centres[:, 2] > 0.2) & (strength > 0.5))
        if not len(lit):
            return
        cam = self.intrinsics  # through the lens, where the frame shows each pad
        at, _ = cv2.projectPoints(centres[lit], np.zeros(3), np.zeros(3), cam.camera_matrix, cam.dist_coeffs)
        h, w = signal.shape
        for j, (px, py) in zip(lit, at.reshape(-1, 2), strict=True):
            pad_px = cam.fx * renderer.pad_size_units / centres[j, 2]
            # Where on the pad the highlight sits: per marker id and episode, within the middle of the pad.
            shift_u, shift_v = self.highlight_shift
            u = math.modf(m.ids[j] * 0.6180339 + shift_u)[0] - 0.5
            v = math.modf(m.ids[j] * 0.4142135 + shift_v)[0] - 0.5
            cx, cy = px + 0.5 * u * pad_px, py + 0.5 * v * pad_px
            sigma = max(GLARE_SIGMA_PADS * pad_px, 0.5)
            x0, x1 = max(int(cx - 3 * sigma), 0), min(int(cx + 3 * sigma) + 1, w)
            y0, y1 = max(int(cy - 3 * sigma), 0), min(int(cy + 3 * sigma) + 1, h)
            if x1 <= x0 or y1 <= y0:
                continue
            gx = np.exp(-0.5 * ((np.arange(x0, x1) - cx) / sigma) ** 2)
            gy = np.exp(-0.5 * ((np.arange(y0, y1) - cy) / sigma) ** 2)
            signal[y0:y1, x0:x1] += (strength[j] * np.outer(gy, gx)).astype(np.float32)
