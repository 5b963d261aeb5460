"""The measured detection model: the committed tables (base and glare) reproduced from the detector,
their interpolation, and the simulator's camera drawing from them."""

from __future__ import annotations

import dataclasses
import importlib.util
import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from offline.world.camera import CAMERA_PRESETS, see
from offline.world.conditions import BRIGHT, IDEAL_SAMPLE, LAB
from offline.world.imaging.detection_model import AXES, TABLE_PATH, DetectionModel, Sight, pad_rank
from offline.world.imaging.formation import pad_glare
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
    lab = dataclasses.replace(LAB.draw(np.random.default_rng(0)), glare=0.0)  # glare: tested below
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


def test_a_fresh_glare_measurement_agrees_with_the_glare_table(model):
    # Other seeds, two signals either side of the edge where glare blanks the pads at 3 units: the
    # fraction of markers glare leaves within 0.3 of the table's factor (binomial, 18 markers a cell).
    bench = load_bench()
    axes = {"distance_units": [3.0], "signal": [1.0, 2.0], "glare": [0.0, 0.2, 0.4, 0.8]}
    fresh = np.array(bench.measure_glare(axes, frames=6, seed=99)["p_detect"])[0]  # (signal, g)
    assert fresh[:, 0].min() > 0.9  # near and face on, without glare every marker is found
    for i, signal in enumerate(axes["signal"]):
        factor, _, _ = model.lookup_glare(3.0, signal, np.array(axes["glare"]))
        assert np.abs(fresh[i] / fresh[i, 0] - factor).max() < 0.3
    assert fresh[1, 2] < 0.5 < fresh[0, 2]  # g 0.4 blanks the over-exposed pads, not the lab's


def test_a_fresh_measurement_ranks_ids_under_glare_as_the_table_does():
    # The three ids the table found most often under glare and the three it found least, measured again
    # with another seed: each of the first still found more often than each of the last.
    bench = load_bench()
    measured = np.array(json.loads(TABLE_PATH.read_text())["glare"]["detected_by_id"])
    order = np.argsort(measured, kind="stable")
    ids = [*order[-3:], *order[:3]]
    fresh = np.array(bench.measure_glare_by_id(frames=2, seed=99, ids=ids))
    assert fresh[:3].min() > fresh[3:].max()


def test_glare_only_takes_detections_away_and_more_in_brighter_light(model):
    distance = np.array([1.0, 3.0, 6.0])
    factor, x_extra, z_extra = model.lookup_glare(distance, 1.5, 0.0)
    assert np.all(factor == 1.0) and np.all(x_extra == 0.0) and np.all(z_extra == 0.0)
    g = np.linspace(0.0, 0.8, 9)
    for signal in (1.0, 2.0):
        factor = model.lookup_glare(3.0, signal, g)[0]
        assert factor.max() <= 1.0 and factor[-1] < 0.2  # g 0.8: a pad's black cells blanked
    assert model.lookup_glare(3.0, 2.0, 0.3)[0] < model.lookup_glare(3.0, 1.0, 0.3)[0] - 0.3


def glaring_id(normal_yaw: float, bearing: float) -> int:
    """The marker id whose mirror direction lies nearest the bearing (by the formation's own rule)."""
    ids = np.arange(1, 180)
    return int(ids[np.argmax(pad_glare(1.0, ids, normal_yaw, bearing, 1.0))])


def test_the_simulators_camera_under_glare_draws_the_measured_loss(model):
    count = 4000
    bright = dataclasses.replace(BRIGHT.draw(np.random.default_rng(0)), glare=0.6)
    cam = CAMERA_PRESETS["d435"]
    markers, pose = camera_scene(3.0, count)  # the pad looks along -x at the robot: normal yaw pi
    w = np.zeros(count)
    v = np.full(count, C.LINEAR_SPEED_UNITS_S)
    signal = bright.light * bright.gain * bright.exposure_ms / 25.0
    distance = 3.0 * 612.4 / cam.focal_px
    p_base = float(model.lookup(distance, 0.0, 0.0, signal, bright.gain)[0])
    glaring = glaring_id(np.pi, np.pi)  # the camera is at bearing pi from the pad, on its normal
    for marker_id in (glaring, 0):  # its mirror direction on the camera; 40 deg off
        ids = np.full((1, count), marker_id, np.int16)
        g = float(pad_glare(bright.glare, marker_id, np.pi, np.pi, 1.0))
        sight = Sight.of([bright] * count, v, w, model)
        _, _, visible, _ = see(cam, markers, pose, (), np.random.default_rng(1), sight=sight, ids=ids)
        left = float(model.lookup_glare(distance, signal, g)[0])
        kept = bool(pad_rank(marker_id, 0.0) < left)  # a pad glare takes, it takes every frame
        assert visible.mean() == pytest.approx(p_base * kept, abs=0.03)
    assert g < 0.01 and visible.mean() > 0.9  # id 0 mirrors the lights 40 deg off the normal: no glare
    g = float(pad_glare(bright.glare, glaring, np.pi, np.pi, 1.0))
    assert g > 0.55 and model.lookup_glare(distance, signal, g)[0] < 0.5  # most ids would be lost


def test_glare_takes_the_measured_fraction_of_pads_the_same_ones_every_frame_of_an_episode(model):
    # Every id seen face on from its mirror direction (g = the episode's glare) at 3 units, by 20 robots
    # whose episodes rank the pads differently (their shifts).
    ids = np.repeat(np.arange(181), 20)[None, :]
    bearings = np.radians(np.arange(-450, 451) / 10.0)[:, None]
    mirror = bearings[np.argmax(pad_glare(1.0, ids[:, ::20], 0.0, bearings, 1.0), axis=0)].reshape(-1)
    pads = (ids, np.zeros(ids.shape), np.repeat(mirror, 20)[None, :])
    count = ids.shape[1]
    shift = np.tile(np.random.default_rng(3).random(20), 181)
    bright = dataclasses.replace(BRIGHT.draw(np.random.default_rng(0)), glare=0.5)
    sight = Sight.of([bright] * count, np.zeros(count), np.zeros(count), model, glare_shift=shift)
    x, z, one = np.zeros((1, count)), np.full((1, count), 3.0), np.ones((1, count))
    cam = CAMERA_PRESETS["d435"]
    first, _, _ = sight.detect(cam.focal_px, x, z, 9.0 * one, one, np.random.default_rng(1), pads)
    again, _, _ = sight.detect(cam.focal_px, x, z, 9.0 * one, one, np.random.default_rng(2), pads)
    distance, signal = 3.0 * 612.4 / cam.focal_px, bright.light * bright.exposure_ms / 25.0
    p_base = float(model.lookup(distance, 0.0, 0.0, signal, 1.0)[0])
    left = float(model.lookup_glare(distance, signal, 0.5)[0])
    assert 0.1 < left < 0.9  # the edge: glare takes some pads, leaves others
    assert first.mean() == pytest.approx(p_base * left, abs=0.03)
    lost = pad_rank(ids, shift) >= left
    assert not (first & lost).any() and not (again & lost).any()  # the same pads, whatever the draw
    by_episode = lost.reshape(181, 20)
    assert by_episode.any(axis=1).mean() > 0.9  # over episodes glare takes nearly every pad some time
    assert not np.all(by_episode == by_episode[:, :1])  # another episode, other pads


def test_without_glare_the_simulators_camera_draws_the_base_table_alone(model):
    # Episodes without glare never consult the glare table: the draws are the base table's, from the
    # same rng calls in the same order, as before the glare table existed.
    count = 200
    lab = dataclasses.replace(LAB.draw(np.random.default_rng(0)), glare=0.0)
    cam = CAMERA_PRESETS["d435"]
    sight = Sight.of([lab] * count, np.full(count, 0.5), np.full(count, 0.3), model)
    assert sight.glare is None
    x, z = np.full((1, count), 0.4), np.full((1, count), 4.0)
    distance2, cos_view = x * x + z * z, np.full((1, count), 0.9)
    found, x_seen, z_seen = sight.detect(cam.focal_px, x, z, distance2, cos_view, np.random.default_rng(5))
    rng = np.random.default_rng(5)
    blur = abs(0.3 * (1 + 0.1**2) + 0.5 * 0.4 / 16.0) * lab.exposure_s * cam.focal_px
    p, x_std, z_std = model.lookup(np.sqrt(distance2) * 612.4 / cam.focal_px, np.degrees(np.arccos(0.9)),
                                   blur, lab.light * lab.gain * lab.exposure_ms / 25.0, lab.gain)
    assert np.array_equal(found, rng.random(p.shape) < p)
    assert np.allclose(x_seen, x + x_std * rng.standard_normal(p.shape), atol=1e-6)
    assert np.allclose(z_seen, z + z_std * rng.standard_normal(p.shape), atol=1e-6)


def test_without_sight_the_camera_keeps_its_hard_limits():
    markers, pose = camera_scene(8.5, 3)
    cam = CAMERA_PRESETS["d435"]
    _, _, visible, _ = see(cam, markers, pose, (), np.random.default_rng(1))
    assert not visible.any()  # beyond max_range (8 units)
    assert IDEAL_SAMPLE.is_ideal
