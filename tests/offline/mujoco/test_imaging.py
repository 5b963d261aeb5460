"""offline/mujoco/camera.py's frames under the conditions: the smear of a turn against the closed form
(offline/world/imaging/formation.py blur_length_px), the rolling shutter's skew, and the image
formation (light, glare, noise) on top of MuJoCo's render."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from offline.mujoco.camera import SceneRenderer
from offline.mujoco.scene import TrackScene
from offline.world.conditions import conditions
from offline.world.imaging.formation import ImageFormation, blur_length_px
from offline.world.render import Motion
from offline.world.track import build_track
from onboard.camera.intrinsics import D435_640X480
from onboard.perception.detect import MarkerDetector, policy_marker_size_m


@pytest.fixture(scope="module")
def renderer():
    track = build_track("0x4")
    renderer = SceneRenderer(TrackScene(track, D435_640X480))
    yield renderer
    renderer.close()


@pytest.fixture(scope="module")
def pose(renderer):
    return renderer.scene.track.start_pose("C")


def near_marker_box(renderer, pose, row):
    """Pixel box (x0, y0, x1, y1) around marker ``row``'s pad, with room for the smear."""
    centre = renderer.marker_centres_camera(pose)[row]
    k = renderer.intrinsics
    u, v = k.fx * centre[0] / centre[2] + k.cx, k.fy * centre[1] / centre[2] + k.cy
    half = k.fx * renderer.pad_size_units / centre[2]
    assert k.width > u + 2 * half and u - 2 * half > 0  # all of it in view
    return int(u - 2 * half), int(v - half), int(u + 2 * half), int(v + half), centre


def test_a_turns_smear_is_the_closed_forms(renderer, pose):
    turn, exposure_s = 1.0, 0.02
    static = renderer.render_grey(pose).astype(np.float32)
    smeared = renderer.render_grey(pose, motion=Motion(0.0, turn, exposure_s, 0.0)).astype(np.float32)
    x0, y0, x1, y1, centre = near_marker_box(renderer, pose, 4)  # pair 3's left marker
    length = float(blur_length_px(0.0, turn, exposure_s, D435_640X480.fx, centre[0], centre[2]))
    expected = cv2.blur(static, (round(length), 1))
    region = np.s_[y0:y1, x0:x1]
    # The smeared frame is the still one smeared by the closed form's length, far closer than to the
    # still frame itself or to half or twice that smear.
    error = np.abs(smeared[region] - expected[region]).mean()
    assert error < 0.3 * np.abs(static[region] - expected[region]).mean()
    for wrong in (0.5 * length, 2.0 * length):
        assert error < 0.5 * np.abs(smeared[region] - cv2.blur(static, (round(wrong), 1))[region]).mean()


def test_the_rolling_shutter_shifts_later_rows_along_the_turn(renderer, pose):
    turn, readout_s = 1.0, 0.03
    detector = MarkerDetector(D435_640X480, marker_size_m=policy_marker_size_m(0.85))
    still = dict(zip(*reversed(detector.detect_corners(renderer.render_grey(pose))), strict=True))
    skewed_frame = renderer.render_grey(pose, motion=Motion(0.0, turn, 0.0, readout_s))
    skewed = dict(zip(*reversed(detector.detect_corners(skewed_frame)), strict=True))
    assert len(set(still) & set(skewed)) >= 4
    for marker_id in set(still) & set(skewed):
        rows = still[marker_id][:, 1]
        expected = D435_640X480.fx * turn * readout_s * (rows / D435_640X480.height - 0.5)
        assert skewed[marker_id][:, 0] - still[marker_id][:, 0] == pytest.approx(expected, abs=0.6)


@pytest.mark.parametrize("name", ["lab", "dim", "bright"])
def test_the_conditions_form_mujocos_frames(renderer, pose, name):
    detector = MarkerDetector(D435_640X480, marker_size_m=policy_marker_size_m(0.85))
    ideal = renderer.render_grey(pose)
    formation = ImageFormation(conditions(name).draw(np.random.default_rng(1)), D435_640X480, seed=1)
    formed = formation.render(renderer, pose)  # standing still: light, glare, lens and noise only
    assert formed.shape == ideal.shape and np.abs(formed.astype(int) - ideal).mean() > 1.0
    assert {d.id for d in detector.detect(formed)} & {d.id for d in detector.detect(ideal)}
