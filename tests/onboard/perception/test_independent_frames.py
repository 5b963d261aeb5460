"""The detector on frames the project's renderer did not draw (benches/bench_detector_independent.py's
warpPerspective path): it finds every marker plain OpenCV finds, and its positions are no worse."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from onboard.camera.intrinsics import D435_640X480
from onboard.errors import ConfigError
from onboard.perception.detect import MarkerDetector

BENCH = Path(__file__).resolve().parents[3] / "benches" / "bench_detector_independent.py"


def load_bench():
    spec = importlib.util.spec_from_file_location("bench_detector_independent", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_independent_frames_are_right_about_the_geometry():
    bench = load_bench()
    rng = np.random.default_rng(1)
    frame, truth, side = bench.independent_frame(rng, 7, 0.6, 0.0, 0.0, 1.0)  # 0.6 m away, straight on
    assert side > 140  # 0.151 m at 0.6 m through fx 612 px: 154 px, turned a few degrees
    found = bench.PlainOpenCV().detect(frame)
    assert [i for i, _, _ in found] == [7]
    _, x, z = found[0]
    assert abs(z - truth[2]) < 0.004 and abs(x - truth[0]) < 0.002  # m: OpenCV's own corners agree


def test_the_detector_is_no_worse_than_plain_opencv_on_independent_frames():
    bench = load_bench()
    results = bench.compare(60, seed=3)
    ours, plain = results["project"], results["plain OpenCV"]
    # Markers under the detector's 10 px minimum side it leaves out by design (far misreads, and the
    # finish rule's range); of the others it finds at least as many as plain OpenCV.
    kept = ours["side_px"] >= MarkerDetector(D435_640X480).min_side_px
    assert ours["detected"][kept].sum() >= plain["detected"][kept].sum()
    assert ours["wrong"].sum() <= plain["wrong"].sum()
    both = (ours["detected"] > 0) & (plain["detected"] > 0)
    assert both.sum() >= 30
    assert np.median(ours["z_err_m"][both]) <= np.median(plain["z_err_m"][both])
    assert np.median(ours["x_err_m"][both]) <= np.median(plain["x_err_m"][both])
    assert np.percentile(ours["z_err_m"][both], 90) <= np.percentile(plain["z_err_m"][both], 90)


def test_the_detector_is_no_worse_than_plain_opencv_on_mujoco_frames():
    from offline.mujoco.scene import import_mujoco

    try:
        import_mujoco()  # headless (EGL) before the first import
    except ConfigError as exc:  # the mujoco extra not installed
        pytest.skip(f"no MuJoCo: {exc}")
    results = load_bench().mujoco_compare(6, seed=2)
    (found, wrong, z), (plain_found, plain_wrong, plain_z) = results["project"], results["plain OpenCV"]
    assert found >= plain_found >= 20
    assert wrong <= plain_wrong
    assert np.median(z) <= np.median(plain_z)
