"""The measured detection model: the committed table reproduced from the detector, its interpolation,
and the simulator's camera drawing from it."""

from __future__ import annotations

import importlib.util
import itertools
from pathlib import Path

import numpy as np
import pytest

from offline.world.camera import CAMERA_PRESETS, see
from offline.world.conditions import IDEAL_SAMPLE, LAB
from offline.world.imaging.detection_model import AXES, DetectionModel, Sight
from onboard import contract as C
from onboard.camera.intrinsics import D435_640X480

BENCH = Path(__file__).resolve().parents[3] / "benches" / "bench_detection_model.py"


def load_bench():
    spec = importlib.util.spec_from_file_location("bench_detection_model", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def model():
    return DetectionModel.load()


def test_a_fresh_measurement_agrees_with_the_table_within_sampling_error(model):
    # Other seeds, a coarse sub-grid: P(detect) within 0.15 on average and 0.45 in every cell (binomial
    # sampling with 6-9 markers a cell, each side).
    bench = load_bench()
    axes = {"distance_units": [2.0, 5.0, 8.0], "viewing_angle_deg": [0.0, 65.0], "blur_px": [0.0, 10.0],
            "signal": [0.25, 1.0], "gain": [1.0]}
    fresh = np.array(bench.measure(axes, frames=2, seed=99)["p_detect"])
    points = np.array(list(itertools.product(*axes.values())))
    table, _, _ = model.lookup(*points.T)
    difference = np.abs(fresh.reshape(-1) - table)
    assert difference.mean() < 0.15
    assert difference.max() < 0.45


def test_lookup_is_the_table_on_its_grid_linear_between_and_held_beyond(model):
    index = (3, 1, 2, 2, 0)
    point = [a[i] for a, i in zip(model.axes, index, strict=True)]
    p, x_std, z_std = model.lookup(*point)
    assert (p, x_std, z_std) == pytest.approx(tuple(model.values[index]))
    d0, d1 = model.axes[0][3], model.axes[0][4]
    halfway = model.lookup(0.5 * (d0 + d1), *point[1:])[0]
    assert halfway == pytest.approx(0.5 * (model.values[index][0] + model.values[(4, *index[1:])][0]))
    far = model.lookup(100.0, *point[1:])[0]
    assert far == pytest.approx(model.lookup(model.axes[0][-1], *point[1:])[0])
    assert len(model.axes) == len(AXES)


def test_the_detector_loses_markers_far_away_and_when_turning(model):
    p_still = model.lookup(np.arange(1.0, 12.0), 0.0, 0.0, 1.0, 1.0)[0]
    assert p_still[1:5].min() > 0.9  # 2 to 5 units
    assert p_still[-2:].mean() < p_still[1:5].mean() - 0.2  # 10 and 11 units
    # Turning at 1 rad/s in a 25 ms exposure smears by about 15 px: markers beyond 2 units are lost.
    blur = 1.0 * 0.025 * D435_640X480.fx
    assert model.lookup(3.0, 0.0, blur, 1.0, 1.0)[0] < 0.5 * model.lookup(3.0, 0.0, 0.0, 1.0, 1.0)[0]


def camera_scene(distance: float, count: int):
    """count robots at the origin facing +x, each with one marker straight ahead at distance."""
    shape = (1, count)
    x, y, normal_x, normal_y, bottom = distance, 0.0, -1.0, 0.0, -0.1  # facing the robot, at eye height
    markers = tuple(np.full(shape, v, np.float32) for v in (x, y, normal_x, normal_y, bottom))
    return markers, np.zeros((count, 3), np.float32)


def test_the_simulators_camera_draws_the_measured_probability(model):
    count = 4000
    lab = LAB.draw(np.random.default_rng(0))
    cam = CAMERA_PRESETS["d435"]
    for distance, w in ((3.0, 0.0), (7.0, 0.0), (3.0, 0.6)):
        markers, pose = camera_scene(distance, count)
        sight = Sight.of([lab] * count, np.full(count, C.LINEAR_SPEED_UNITS_S), np.full(count, w), model)
        _, z, visible, _ = see(cam, markers, pose, (), np.random.default_rng(1), sight=sight)
        focal_scale = 612.4 / cam.focal_px
        blur = abs(w) * lab.exposure_s * cam.focal_px
        signal = lab.light * lab.gain * lab.exposure_ms / 25.0
        expected, _, z_std = model.lookup(distance * focal_scale, 0.0, blur, signal, lab.gain)
        assert visible.mean() == pytest.approx(float(expected), abs=0.03)
        assert np.std(z - distance) == pytest.approx(float(z_std), rel=0.1, abs=1e-3)


def test_without_sight_the_camera_keeps_its_hard_limits():
    markers, pose = camera_scene(8.5, 3)
    cam = CAMERA_PRESETS["d435"]
    _, _, visible, _ = see(cam, markers, pose, (), np.random.default_rng(1))
    assert not visible.any()  # beyond max_range (8 units)
    assert IDEAL_SAMPLE.is_ideal
