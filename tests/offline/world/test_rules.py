"""The simulator's camera, observation, reward and episode rules."""

import math

import numpy as np
import pytest

from offline.world.camera import CameraModel
from offline.world.rules import STEP_UNITS
from offline.world.sim import BatchSim
from offline.world.track import build_track
from onboard import contract as C
from onboard.perception.state import reward


def run(sim, w, steps):
    """Step with constant angular velocity; returns the list of (obs, r, term, trunc, info)."""
    out = []
    for _ in range(steps):
        out.append(sim.step(np.full(sim.num_envs, w)))
    return out


def test_detections_are_in_camera_axes_left_negative_and_the_state_pads_missing_markers():
    # With a 2.5-unit range only pair 2 (ids 3, 4; 2 units ahead, 1 unit each side) is in view.
    sim = BatchSim(1, tracks=["straight"], starts="C", camera=CameraModel(max_range=2.5), seed=0)
    obs = sim.reset()
    ids, x, z, valid = sim.detect()
    seen = {int(i): (float(a), float(b)) for i, a, b in zip(ids[valid], x[valid], z[valid], strict=True)}
    assert seen.keys() == {3, 4}
    assert seen[3] == pytest.approx((-1.0, 2.0)) and seen[4] == pytest.approx((1.0, 2.0))
    pad = [C.PAD_X, C.PAD_Z] * 4
    np.testing.assert_allclose(obs[0], [-1.0, 2.0, 1.0, 2.0, *pad], atol=1e-6)
    assert obs.dtype == np.float32 and obs.shape == (1, C.OBS_SIZE)


def test_state_lists_the_six_nearest_in_ascending_z_without_the_finish():
    sim = BatchSim(1, tracks=["straight"], starts="L", seed=0, autoreset=False)
    sim.reset()
    sim.set_poses([[12.5, 0.0, 0.0]])  # pairs 13..15 and the finish (x = 18) ahead
    ids, x, z, valid = sim.detect()
    assert 0 in ids[valid]
    obs, *_ = sim.step(np.zeros(1))
    pairs = obs[0].reshape(-1, 2)
    assert np.all(np.diff(pairs[:, 1]) >= 0)
    ids, x, z, valid = sim.detect()
    expected_z = np.sort(z[valid & (ids != 0)])[: C.MARKER_COUNT]
    np.testing.assert_allclose(pairs[: len(expected_z), 1], expected_z, rtol=1e-5)
    assert not np.any(np.isclose(pairs[:, 1], z[valid & (ids == 0)]))


def test_camera_limits_field_of_view_range_and_facing():
    track = build_track("straight")
    # Straight ahead: a marker 1 unit to the side is visible from z = 1 / tan(30 deg) = 1.73 on.
    sim = BatchSim(1, tracks=["straight"], starts="C", seed=0)
    sim.reset()
    ids, x, z, valid = sim.detect()
    vis = set(ids[valid].tolist())
    assert {1, 2}.isdisjoint(vis) and {3, 4, 15, 16}.issubset(vis)
    assert all(zz <= 8.0 for zz in z[valid])
    assert not {17, 18}.intersection(vis)  # pair 9 is 9 units ahead, beyond the 8-unit range
    # A narrower camera sees fewer of the near markers.
    narrow = BatchSim(1, tracks=["straight"], starts="C", camera=CameraModel(hfov_deg=30.0), seed=0)
    narrow.reset()
    ids_n, _, z_n, valid_n = narrow.detect()
    assert min(z_n[valid_n]) > 1.0 / math.tan(math.radians(15)) - 0.2
    # Facing: looking back along the track, the printed faces turn away - nothing is seen.
    sim.set_poses([[20.0, 0.0, math.pi]])
    assert not sim.detect()[3].any()
    assert track.num_pairs == 15


def test_a_nearer_marker_hides_one_behind_it():
    sim = BatchSim(1, tracks=["straight"], starts="C", seed=0)
    sim.reset()
    # A quarter unit from the left edge, markers 5 (pair 3) and 9 (pair 5), both low, line up: their
    # directions differ by less than their half widths add up to.
    pose = np.array([0.0, 0.75, 0.0])
    marker5, marker9 = build_track("straight").marker_xy[[4, 8]]
    slope5, slope9 = [(pose[1] - m[1]) / (m[0] - pose[0]) for m in (marker5, marker9)]
    half = C.MARKER_SIZE_UNITS / 2
    assert abs(slope5 - slope9) < 0.9 * (half / marker5[0] + half / marker9[0])
    sim.set_poses([pose])
    ids, _, _, valid = sim.detect()
    assert 5 in ids[valid] and 9 not in ids[valid]
    sim.set_poses([[0.0, 0.0, 0.0]])
    ids, _, _, valid = sim.detect()
    assert 9 in ids[valid]


def test_reward_follows_the_pair_midpoint_heading_error():
    sim = BatchSim(3, tracks=["left"], starts=["L", "C", "R"], seed=0)
    sim.reset()
    sim.step(np.zeros(3))
    _, r, _, _, info = sim.step(np.full(3, 0.1))
    ids, _, _, valid = sim.detect()
    world = sim.track(0).marker_xy
    for i in range(3):
        seen = ids[i][valid[i]]
        left, right = seen[seen % 2 == 1].min(), seen[(seen % 2 == 0) & (seen > 0)].min()
        mid = 0.5 * (world[left - 1] + world[right - 1])  # marker id k sits at index k - 1
        x, y, yaw = sim.poses[i]
        # theta > 0 when the midpoint lies to the right, i.e. clockwise from the heading.
        theta = -np.angle(np.exp(1j * (math.atan2(mid[1] - y, mid[0] - x) - yaw)))
        assert info["theta"][i] == pytest.approx(theta, abs=1e-5)
        assert r[i] == pytest.approx(10 * max(math.cos(6 * theta), 0.0), abs=1e-4)
    np.testing.assert_allclose(r, reward(info["theta"], info["has_pair"]))
    assert info["theta"][0] > 0 > info["theta"][2]  # the left start sees the midpoint to its right


def test_finish_marker_ends_the_episode_with_success():
    sim = BatchSim(1, tracks=["straight"], starts="C", seed=0, autoreset=False)
    sim.reset()
    # The finish marker is 18 units out; it comes into the 8-unit range after 10 units = 100 steps.
    steps = run(sim, 0.0, 101)
    ends = [i for i, s in enumerate(steps) if s[2][0]]
    assert ends and ends[0] in (98, 99, 100)  # float rounding at the range limit
    _, _, term, trunc, info = steps[ends[0]]
    assert info["finished"][0] and not info["crashed"][0] and not info["lost"][0] and not trunc[0]
    assert info["progress"][0] == 1.0


def test_crash_when_the_true_distance_to_a_marker_reaches_half_a_unit():
    sim = BatchSim(1, tracks=["straight"], starts="L", seed=0, autoreset=False)
    sim.reset()
    track = sim.track(0)
    distances = []
    for _ in range(200):
        _, _, term, _, info = sim.step(np.full(1, C.TD3_MAX_ANGULAR_VELOCITY))
        distances.append(np.min(np.linalg.norm(track.marker_xy - sim.poses[0, :2], axis=1)))
        if term[0]:
            break
    assert info["crashed"][0] and not info["finished"][0]
    assert distances[-1] <= C.CRASH_DISTANCE_UNITS < min(distances[:-1])


def test_lost_after_ten_steps_without_a_pair():
    blind = CameraModel(max_range=0.3)  # sees nothing on a straight from the centre
    sim = BatchSim(1, tracks=["straight"], starts="C", camera=blind, seed=0, autoreset=False)
    sim.reset()
    steps = run(sim, 0.0, C.PAIR_WATCHDOG_STEPS)
    terms = [s[2][0] for s in steps]
    assert terms == [False] * (C.PAIR_WATCHDOG_STEPS - 1) + [True]
    info = steps[-1][4]
    assert info["lost"][0] and not info["crashed"][0] and not info["has_pair"][0]
    assert sum(s[1][0] for s in steps) == 0.0


def test_truncation_at_max_steps_and_frozen_robots_without_autoreset():
    sim = BatchSim(2, tracks=["straight"], starts="C", max_steps=5, seed=0, autoreset=False)
    sim.reset()
    steps = run(sim, 0.0, 8)
    truncs = [bool(s[3][0]) for s in steps]
    assert truncs == [False] * 4 + [True] * 4  # stays reported while it stands still
    assert not any(s[2][0] for s in steps)
    np.testing.assert_allclose(sim.poses[:, 0], 5 * STEP_UNITS)
    assert [s[1][0] for s in steps[5:]] == [0.0] * 3
    np.testing.assert_array_equal(steps[4][0], steps[7][0])
    assert steps[7][4]["episode_steps"][0] == 5


def test_unicycle_moves_a_tenth_of_a_unit_per_step_and_turns_counter_clockwise():
    sim = BatchSim(2, tracks=["straight"], starts="C", seed=0)
    sim.reset()
    sim.step(np.array([0.0, 0.2]))
    poses = sim.poses
    np.testing.assert_allclose(poses[0], [0.1, 0.0, 0.0], atol=1e-12)
    assert poses[1, 2] == pytest.approx(0.2 / C.CONTROL_RATE_HZ)
    assert poses[1, 1] > 0 and np.hypot(*poses[1, :2]) == pytest.approx(0.1, abs=1e-4)


def test_progress_and_deviation_in_info():
    sim = BatchSim(1, tracks=["left"], starts="L", seed=0, autoreset=False)
    sim.reset()
    _, _, _, _, info = sim.step(np.zeros(1))
    assert info["deviation"][0] == pytest.approx(0.5, abs=1e-6)
    assert info["progress"][0] == 0.0
    track = sim.track(0)
    for _ in range(30):
        _, _, _, _, info = sim.step(np.zeros(1))
    assert info["progress"][0] == pytest.approx(track.progress(sim.poses[0, :2]))
    assert info["deviation"][0] == pytest.approx(track.deviation(sim.poses[0, :2]), abs=1e-9)


def test_detection_noise_dropout_and_latency():
    clean = BatchSim(1, tracks=["straight"], starts="C", seed=0)
    clean.reset()
    noisy = BatchSim(1, tracks=["straight"], starts="C", camera=CameraModel(noise_per_unit=0.02), seed=0)
    noisy.reset()
    ids_c, x_c, z_c, v_c = clean.detect()
    ids_n, x_n, z_n, v_n = noisy.detect()
    np.testing.assert_array_equal(v_c, v_n)
    err = np.abs(z_n - z_c)[v_c]
    assert 0 < err.max() < 5 * 0.02 * 8.1  # sigma = 0.02 per unit of distance, at most 8.1 units
    dropout = BatchSim(64, tracks=["straight"], starts="C", camera=CameraModel(dropout=0.5), seed=0)
    dropout.reset()
    share = dropout.detect()[3].sum() / (64 * v_c.sum())
    assert 0.35 < share < 0.65
    late = BatchSim(1, tracks=["straight"], starts="C", camera=CameraModel(latency_steps=3), seed=0)
    obs0 = late.reset()
    seen = [late.step(np.zeros(1))[0] for _ in range(5)]
    np.testing.assert_array_equal(seen[0], obs0)  # still the detections from the start pose
    clean_obs = [clean.step(np.zeros(1))[0] for _ in range(5)]
    np.testing.assert_allclose(seen[4], clean_obs[1], atol=1e-6)  # 3 steps late


def test_camera_presets_and_validation():
    from offline.world.camera import CAMERA_PRESETS
    from onboard.errors import ConfigError

    assert CAMERA_PRESETS["paper"].hfov_deg == 60.0 and CAMERA_PRESETS["d435"].hfov_deg == 55.0
    seen = {}
    for name in ("paper", "d435"):
        sim = BatchSim(1, tracks=["straight"], starts="C", camera=name, seed=0)
        sim.reset()
        ids, _, _, valid = sim.detect()
        seen[name] = set(ids[valid].tolist())
    assert seen["d435"] < seen["paper"] and {3, 4} <= seen["paper"] - seen["d435"]  # pair 2 at 26.6 deg
    for bad in (dict(hfov_deg=200.0), dict(min_range=9.0), dict(dropout=1.0), dict(latency_steps=-1)):
        with pytest.raises(ConfigError):
            BatchSim(1, camera=CameraModel(**bad))
