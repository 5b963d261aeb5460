"""The shared observation / pair / reward functions (onboard/perception/state.py)."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from onboard import contract as C
from onboard.perception.state import build_state, detections_to_arrays, find_pair, reward


class Det:
    def __init__(self, id, x, z):
        self.id, self.x, self.z = id, x, z


def test_state_is_nearest_six_in_ascending_z_with_finish_excluded_and_padding():
    dets = [Det(7, 0.3, 4.0), Det(0, 0.0, 0.5), Det(1, -1.0, 1.0), Det(2, 1.0, 1.2), Det(3, -0.9, 2.5)]
    state = build_state(*detections_to_arrays(dets))
    assert state.shape == (1, C.OBS_SIZE) and state.dtype == np.float32
    expected = [-1.0, 1.0, 1.0, 1.2, -0.9, 2.5, 0.3, 4.0, C.PAD_X, C.PAD_Z, C.PAD_X, C.PAD_Z]
    np.testing.assert_allclose(state[0], expected, rtol=1e-6)


def test_state_keeps_each_pose_with_its_own_marker_when_ids_and_z_disagree():
    # ids ascending but z descending: the original code mixed id order and z order here.
    dets = [Det(i, float(i), 10.0 - i) for i in range(1, 9)]
    state = build_state(*detections_to_arrays(dets))[0].reshape(-1, 2)
    for x, z in state:
        assert x + z == 10.0  # x = id and z = 10 - id belong together


def test_empty_detections_give_all_padding():
    state = build_state(*detections_to_arrays([]))
    np.testing.assert_array_equal(state[0].reshape(-1, 2), [[C.PAD_X, C.PAD_Z]] * C.MARKER_COUNT)


def test_pair_is_lowest_odd_and_lowest_even_and_ignores_finish():
    dets = [Det(0, 5.0, 1.0), Det(5, -1.0, 3.0), Det(3, -1.0, 2.0), Det(6, 1.0, 3.0), Det(8, 1.0, 4.0)]
    has, mx, mz, theta, left, right = find_pair(*detections_to_arrays(dets))
    assert has[0] and left[0] == 3 and right[0] == 6
    assert mx[0] == 0.0 and mz[0] == 2.5 and theta[0] == 0.0


def test_pair_is_the_same_for_narrow_id_dtypes():
    # The simulator passes int16 ids; a side without a usable marker must still read as missing.
    dets = [Det(0, 5.0, 1.0), Det(5, -1.0, 3.0), Det(3, -1.0, 2.0), Det(9, 1.0, 3.0)]
    ids, x, z, valid = detections_to_arrays(dets)
    wide = find_pair(ids, x, z, valid)
    for dtype in (np.int16, np.int32):
        narrow = find_pair(ids.astype(dtype), x, z, valid)
        assert not narrow[0][0] and narrow[4][0] == 3 and narrow[5][0] == -1
        for a, b in zip(wide, narrow, strict=True):
            np.testing.assert_array_equal(a, b)


def test_no_pair_without_both_sides():
    has, *_ = find_pair(*detections_to_arrays([Det(1, -1, 1), Det(3, -1, 2), Det(0, 0, 3)]))
    assert not has[0]


def test_theta_sign_follows_camera_axes():
    # A pair whose midpoint lies to the right (positive x) has positive heading error.
    has, _, _, theta, _, _ = find_pair(*detections_to_arrays([Det(1, 0.0, 2.0), Det(2, 2.0, 2.0)]))
    assert has[0] and np.isclose(theta[0], np.arctan2(1.0, 2.0))


def test_reward_shape():
    theta = np.radians([0.0, 10.0, -10.0, 15.0, 40.0])
    r = reward(theta, np.ones(5, bool))
    np.testing.assert_allclose(r, [10.0, 10 * np.cos(np.radians(60)), 10 * np.cos(np.radians(60)), 0, 0],
                               atol=1e-9)
    assert reward(np.zeros(1), np.zeros(1, bool))[0] == 0.0


@given(st.lists(st.tuples(st.integers(0, 180), st.floats(-20, 20), st.floats(0.01, 30)), max_size=20))
def test_state_properties(markers):
    state = build_state(*detections_to_arrays([Det(*m) for m in markers]))[0].reshape(-1, 2)
    z = state[:, 1]
    assert np.all(np.diff(z) >= 0)
    assert np.all(np.abs(state[:, 0]) <= C.OBS_X_LIMIT) and np.all((z >= 0) & (z <= C.OBS_Z_LIMIT))
    real = sum(1 for m in markers if m[0] != C.FINISH_ID)
    assert np.count_nonzero((state[:, 0] != C.PAD_X) | (state[:, 1] != C.PAD_Z)) <= min(real, 6)
