"""The camera's image formation: motion blur and rolling shutter against the closed form, exposure
and clipping, seeded sensor noise, lens distortion against OpenCV, glare."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest

from offline.world.conditions import IDEAL_SAMPLE
from offline.world.imaging.formation import (
    GLARE_LOBE_DEG,
    GLARE_SPREAD_DEG,
    INK_REFLECTANCE,
    SHOT_NOISE_VARIANCE,
    ImageFormation,
    blur_length_px,
    pad_glare,
)
from offline.world.imaging.kernels import smear_kernel
from offline.world.render import MarkerRenderer, Markers, Motion
from onboard.camera.intrinsics import D435_640X480, Intrinsics
from onboard.perception.detect import MarkerDetector

FX = D435_640X480.fx


def one_marker(x=2.0, y=0.0, marker_id=5, height=0.3):
    """A marker straight ahead of a robot at the origin looking along +x, facing it."""
    return Markers(np.array([marker_id]), np.array([[x, y]]), np.array([math.pi]), np.array([height]))


def corners_in(image) -> np.ndarray:
    """The one marker's corners (4, 2) px, TL TR BR BL, as the project's detector finds them."""
    found, _ = MarkerDetector(D435_640X480).detect_corners(image)
    assert len(found) == 1
    return found[0]


def sample(**values):
    return dataclasses.replace(IDEAL_SAMPLE, name="test", **values)


def fitted_smear_px(renderer, motion, pose=(0.0, 0.0, 0.0)) -> float:
    """The horizontal box-blur length that best turns the still frame into the moving one."""
    still = renderer.render_grey(pose).astype(np.float32)
    moving = renderer.render_grey(pose, motion=motion).astype(np.float32)
    lengths = np.arange(1.0, 30.0, 0.25)
    errors = [np.abs(cv2.filter2D(still, -1, smear_kernel(length, 0.0)) - moving).sum() for length in lengths]
    return float(lengths[int(np.argmin(errors))])


def test_rotation_blur_is_w_t_fx():
    renderer = MarkerRenderer(one_marker(), D435_640X480)
    for w, exposure in ((1.0, 0.020), (0.5, 0.033), (2.0, 0.008)):
        expected = blur_length_px(0.0, w, exposure, FX, 0.0, 2.0)
        assert expected == pytest.approx(w * exposure * FX)
        assert fitted_smear_px(renderer, Motion(w_rad_s=w, exposure_s=exposure)) == pytest.approx(
            expected, rel=0.08, abs=0.3)


def test_translation_blur_is_v_t_fx_x_over_z_squared():
    # A marker 0.6 units to the left at 1.5 units ahead, driving at 1.5 units/s for 30 ms.
    renderer = MarkerRenderer(one_marker(x=1.5, y=0.6), D435_640X480)
    x, z = renderer.marker_centres_camera((0.0, 0.0, 0.0))[0, [0, 2]]
    expected = blur_length_px(1.5, 0.0, 0.030, FX, x, z)
    assert abs(expected) == pytest.approx(1.5 * 0.030 * FX * abs(x) / z**2)
    assert abs(expected) > 5
    assert fitted_smear_px(renderer, Motion(v_units_s=1.5, exposure_s=0.030)) == pytest.approx(
        abs(expected), rel=0.12, abs=0.5)


def test_rolling_shutter_skews_later_rows_the_way_the_scene_moves():
    # Turning left (w > 0) the scene moves right; lower rows are exposed later, so they sit further right.
    renderer = MarkerRenderer(one_marker(x=1.2), D435_640X480)
    w, readout = 1.5, 0.030
    still = corners_in(renderer.render_grey((0.0, 0.0, 0.0)))
    skewed = corners_in(renderer.render_grey((0.0, 0.0, 0.0), motion=Motion(w_rad_s=w, readout_s=readout)))
    shift = skewed[:, 0] - still[:, 0]  # TL TR BR BL
    rows = still[:, 1]
    expected = w * FX * readout * (rows - D435_640X480.height / 2) / D435_640X480.height
    assert shift == pytest.approx(expected, abs=0.4)
    assert shift[3] - shift[0] > 5  # bottom-left right of top-left: the skew's direction and size


def test_exposure_scales_the_light_and_clips_at_white():
    renderer = MarkerRenderer(one_marker(), D435_640X480)
    clean = renderer.render_grey((0.0, 0.0, 0.0))
    black, white = clean == 0, clean == 255
    for light in (0.5, 1.0, 3.0):
        formation = ImageFormation(sample(exposure_ms=25.0, light=light), D435_640X480)
        frame = formation.render(renderer, (0.0, 0.0, 0.0)).astype(np.float64)
        assert frame[black].mean() == pytest.approx(min(255 * INK_REFLECTANCE * light, 255), abs=1.0)
        assert frame[white].mean() == pytest.approx(min(255 * light, 255), abs=1.5)
        assert frame.max() <= 255
    bright = ImageFormation(sample(exposure_ms=25.0, light=3.0), D435_640X480).render(renderer, (0, 0, 0))
    assert (bright == 255).mean() > 0.9  # the wall and the floor saturate as well as the pad


def test_noise_is_seeded_and_has_the_shot_and_read_noise_std():
    renderer = MarkerRenderer(one_marker(), D435_640X480)
    conditions = sample(exposure_ms=25.0, gain=2.0, light=0.5, read_noise=2.0)
    formation = ImageFormation(conditions, D435_640X480, seed=4)
    first = formation.render(renderer, (0.0, 0.0, 0.0), frame_index=7)
    assert np.array_equal(first, ImageFormation(conditions, D435_640X480, seed=4).render(
        renderer, (0.0, 0.0, 0.0), frame_index=7))
    assert not np.array_equal(first, formation.render(renderer, (0.0, 0.0, 0.0), frame_index=8))
    assert not np.array_equal(first, ImageFormation(conditions, D435_640X480, seed=5).render(
        renderer, (0.0, 0.0, 0.0), frame_index=7))
    clean = ImageFormation(dataclasses.replace(conditions, read_noise=0.0), D435_640X480)
    clean.noisy = False
    expected_mean = clean.render(renderer, (0.0, 0.0, 0.0)).astype(np.float64)
    patch = (first.astype(np.float64) - expected_mean)[10:100, 10:600]  # the wall, one grey per row
    signal = expected_mean[10:100, 10:600].mean()
    std = math.sqrt(SHOT_NOISE_VARIANCE * 2.0 * signal + (2.0 * 2.0) ** 2)
    assert patch.std() == pytest.approx(std, rel=0.08)


def test_lens_distortion_moves_the_corners_where_opencv_distorts_them():
    dist = np.array([-0.12, 0.08, 0.001, -0.002, -0.02])
    lens = Intrinsics(640, 480, D435_640X480.camera_matrix, dist)
    renderer = MarkerRenderer(one_marker(x=1.5, y=0.45), D435_640X480)  # pinhole, off-centre
    formation = ImageFormation(sample(exposure_ms=25.0, lens_distortion=True), lens)
    formation.noisy = False
    assert formation.render_intrinsics.dist_coeffs.any() == False  # noqa: E712 (draws pinhole)
    pinhole = corners_in(renderer.render_grey((0.0, 0.0, 0.0)))
    distorted = corners_in(formation.render(renderer, (0.0, 0.0, 0.0)))
    k = lens.camera_matrix
    undone = cv2.undistortPoints(distorted.reshape(-1, 1, 2), k, dist, P=k).reshape(4, 2)
    assert undone == pytest.approx(pinhole, abs=0.25)  # the lens bends the sides a little
    assert np.abs(distorted - pinhole).max() > 2.5  # the lens really moved them


def test_glare_brightens_a_pad_seen_from_its_mirror_direction_only():
    markers = one_marker(marker_id=0)  # id 0: its mirror direction is the normal turned by -40 deg
    renderer = MarkerRenderer(markers, D435_640X480)
    formation = ImageFormation(sample(exposure_ms=12.0, glare=0.8), D435_640X480)
    formation.noisy = False
    dull = ImageFormation(sample(exposure_ms=12.0), D435_640X480)
    dull.noisy = False
    off_lobe = (0.0, 0.0, 0.0)  # straight in front: 40 deg from the mirror direction
    assert np.array_equal(formation.render(renderer, off_lobe), dull.render(renderer, off_lobe))
    # From 40 deg round the pad (seen from the mirror direction), looking at it.
    bearing = math.radians(180 - 40)
    pose = (2.0 + 1.5 * math.cos(bearing), 1.5 * math.sin(bearing), bearing - math.pi)
    assert (formation.render(renderer, pose).astype(int) - dull.render(renderer, pose)).max() > 50


def test_pad_glare_peaks_at_its_mirror_direction_near_the_normal_and_goes_with_facing_squared():
    bearings = np.radians(np.arange(-900, 901)) / 10.0  # -90..90 deg round a pad whose normal is 0
    mirrors = []
    for marker_id in (0, 7, 31, 150):
        g = pad_glare(0.6, marker_id, 0.0, bearings, 1.0)
        peak = int(np.argmax(g))
        mirrors.append(math.degrees(bearings[peak]))
        assert g[peak] == pytest.approx(0.6, rel=1e-4)  # seen from the mirror direction, face on
        assert abs(mirrors[-1]) <= GLARE_SPREAD_DEG
        off_lobe = np.abs(np.degrees(bearings) - mirrors[-1]) > 3 * GLARE_LOBE_DEG
        assert g[off_lobe].max() < 0.6 * 0.012  # exp(-4.5): nothing three lobe widths off
        at_peak = bearings[peak]
        assert pad_glare(0.6, marker_id, 0.0, at_peak, 0.5) == pytest.approx(0.6 * 0.25, rel=1e-4)
        assert pad_glare(0.6, marker_id, 0.0, at_peak, -0.5) == 0.0  # its back: no light off the face
        assert pad_glare(0.0, marker_id, 0.0, at_peak, 1.0) == 0.0
    assert len(set(np.round(mirrors))) == 4  # each marker mirrors the lights its own way


def test_a_pads_glare_peaks_at_g_of_a_white_pads_light():
    renderer = MarkerRenderer(one_marker(), D435_640X480)
    formation = ImageFormation(sample(exposure_ms=12.0), D435_640X480)  # white pad: 122 grey levels
    formation.noisy = False
    grey = renderer.render_grey((0.0, 0.0, 0.0))
    dull = formation.expose(grey, renderer, (0.0, 0.0, 0.0)).astype(int)
    white = 255.0 * formation.scale
    for g in (0.1, 0.5):
        glared = formation.expose(grey, renderer, (0.0, 0.0, 0.0), glare=np.array([g])).astype(int)
        assert (glared - dull).max() == pytest.approx(g * white, rel=0.05, abs=1.0)


def test_ideal_conditions_give_the_renderers_frame():
    renderer = MarkerRenderer(one_marker(), D435_640X480)
    formation = ImageFormation(IDEAL_SAMPLE, D435_640X480)
    assert formation.is_identity
    frame = formation.render(renderer, (0.0, 0.0, 0.0), 1.0, 1.0, 3)
    assert np.array_equal(frame, renderer.render_grey((0.0, 0.0, 0.0)))


def test_where_the_highlight_sits_on_a_pad_is_the_episodes_room():
    renderer = MarkerRenderer(one_marker(marker_id=0, x=1.5), D435_640X480)
    bearing = math.radians(180 - 40)  # id 0's mirror direction, as above
    pose = (1.5 + 1.2 * math.cos(bearing), 1.2 * math.sin(bearing), bearing - math.pi)

    def highlight(**room):
        formation = ImageFormation(sample(exposure_ms=12.0, glare=0.8), D435_640X480, **room)
        formation.noisy = False
        grey = renderer.render_grey(pose)
        lit = formation.expose(grey, renderer, pose).astype(int)
        formation.sample = dataclasses.replace(formation.sample, glare=0.0)
        spot = lit - formation.expose(grey, renderer, pose)
        return np.unravel_index(np.argmax(spot), spot.shape), formation.highlight_shift

    first, shift = highlight(seed=1)
    assert highlight(seed=1) == (first, shift)  # a run's seed is its room
    assert all(0.0 <= x < 1.0 for x in shift)
    others = {highlight(seed=s)[0] for s in range(2, 8)}
    assert len(others | {first}) >= 5  # other runs, other places on the pad
    assert highlight(seed=1, highlight_shift=(0.0, 0.0))[1] == (0.0, 0.0)
    one_room = (0.0, 0.0)
    assert highlight(seed=1, highlight_shift=one_room)[0] == highlight(seed=2, highlight_shift=one_room)[0]
