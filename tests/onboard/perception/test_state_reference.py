"""build_state and find_pair against a straightforward per-robot reference, on random batches."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard import contract as C
from onboard.perception.state import build_state, find_pair

# Few distinct values, so ties in z and repeated ids are common; non-finite poses included.
VALUES = st.sampled_from([-7.0, -1.5, -0.25, 0.0, 0.5, 1.0, 2.5, 9.0, 20.0, math.inf, -math.inf, math.nan])


@st.composite
def batches(draw, min_slots=0):
    n = draw(st.integers(1, 4))
    k = draw(st.integers(min_slots, 10))
    ids = np.array(draw(st.lists(st.integers(-1, 12), min_size=n * k, max_size=n * k)), dtype=np.int64)
    x = np.array(draw(st.lists(VALUES, min_size=n * k, max_size=n * k)), dtype=np.float64)
    z = np.array(draw(st.lists(VALUES, min_size=n * k, max_size=n * k)), dtype=np.float64)
    valid = np.array(draw(st.lists(st.booleans(), min_size=n * k, max_size=n * k)), dtype=bool)
    return tuple(a.reshape(n, k) for a in (ids, x, z, valid))


def usable_slots(ids, x, z, valid, row, allowed):
    return [
        j for j in range(ids.shape[1])
        if valid[row, j] and allowed(ids[row, j]) and math.isfinite(x[row, j]) and math.isfinite(z[row, j])
    ]


def reference_state(ids, x, z, valid):
    rows = []
    for r in range(ids.shape[0]):
        slots = usable_slots(ids, x, z, valid, r, lambda i: i != C.FINISH_ID)
        nearest = sorted(slots, key=lambda j: z[r, j])[: C.MARKER_COUNT]  # stable: earlier slot first
        pairs = [(min(max(x[r, j], -C.OBS_X_LIMIT), C.OBS_X_LIMIT), min(max(z[r, j], 0.0), C.OBS_Z_LIMIT))
                 for j in nearest]
        pairs += [(C.PAD_X, C.PAD_Z)] * (C.MARKER_COUNT - len(pairs))
        rows.append([v for p in pairs for v in p])
    return np.array(rows, dtype=np.float32)


def reference_pair(ids, x, z, valid, row):
    slots = usable_slots(ids, x, z, valid, row, lambda i: i > C.FINISH_ID)
    odd = [j for j in slots if ids[row, j] % 2 == 1]
    even = [j for j in slots if ids[row, j] % 2 == 0]
    left = min(odd, key=lambda j: ids[row, j]) if odd else None  # lowest id, earlier slot on a tie
    right = min(even, key=lambda j: ids[row, j]) if even else None
    return left, right


@settings(max_examples=300, deadline=None)
@given(batches())
def test_build_state_matches_the_reference(batch):
    np.testing.assert_array_equal(build_state(*batch), reference_state(*batch))


@settings(max_examples=300, deadline=None)
@given(batches(min_slots=1))
def test_find_pair_matches_the_reference(batch):
    ids, x, z, valid = batch
    has_pair, mid_x, mid_z, theta, left_id, right_id = find_pair(*batch)
    for r in range(ids.shape[0]):
        left, right = reference_pair(ids, x, z, valid, r)
        assert left_id[r] == (-1 if left is None else ids[r, left])
        assert right_id[r] == (-1 if right is None else ids[r, right])
        assert has_pair[r] == (left is not None and right is not None)
        if has_pair[r]:
            mx, mz = 0.5 * (x[r, left] + x[r, right]), 0.5 * (z[r, left] + z[r, right])
            assert (mid_x[r], mid_z[r]) == (mx, mz)
            assert math.isclose(theta[r], math.atan2(mx, mz), rel_tol=1e-12, abs_tol=1e-15)
        else:
            assert (mid_x[r], mid_z[r], theta[r]) == (0.0, 0.0, 0.0)
