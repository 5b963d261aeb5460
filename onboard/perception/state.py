"""Observation, marker pair and reward: one batched implementation for the simulator and the robot.

Detections arrive as fixed-width arrays per robot, shape (N, K): marker ``ids``, lateral ``x`` and
forward ``z`` (track units, camera axes, see onboard/contract.py) and a ``valid`` mask for slots that
hold a detection. The simulator passes its whole batch; the robot passes one row built from its
detector's list with :func:`detections_to_arrays`.
"""

from __future__ import annotations

from collections.abc import Iterable
from functools import cache

import numpy as np

from onboard import contract as C


def detections_to_arrays(detections: Iterable, width: int | None = None):
    """One robot's detections (objects with ``id``, ``x``, ``z``) -> (ids, x, z, valid), shape (1, K)."""
    detections = list(detections)
    k = max(len(detections), width or 0, 1)
    ids = np.full((1, k), -1, dtype=np.int64)
    x = np.zeros((1, k), dtype=np.float64)
    z = np.zeros((1, k), dtype=np.float64)
    valid = np.zeros((1, k), dtype=bool)
    for j, d in enumerate(detections):
        ids[0, j], x[0, j], z[0, j], valid[0, j] = int(d.id), float(d.x), float(d.z), True
    return ids, x, z, valid


def build_state(ids: np.ndarray, x: np.ndarray, z: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """The policy's observation, (N, 12) float32.

    The MARKER_COUNT valid detections nearest in z, ascending z, as (x, z) pairs; the finish marker is
    excluded; missing slots are (PAD_X, PAD_Z); values clipped to the observation bounds. Sorting and
    gathering use one index array, so each (x, z) stays the pose of one and the same marker.
    """
    ids, x, z, valid = np.asarray(ids), np.asarray(x), np.asarray(z), np.asarray(valid)
    n, k = ids.shape
    if k < C.MARKER_COUNT:  # too few slots at all: widen with empty ones
        extra = C.MARKER_COUNT - k
        ids = np.pad(ids, ((0, 0), (0, extra)), constant_values=-1)
        x, z = (np.pad(a, ((0, 0), (0, extra))) for a in (x, z))
        valid = np.pad(valid, ((0, 0), (0, extra)), constant_values=False)
    usable = valid & (ids != C.FINISH_ID) & np.isfinite(x) & np.isfinite(z)
    # Sort key: z where usable, else inf; after gathering, a finite key is a usable marker's z.
    near = np.where(usable, z, np.inf)
    # A contiguous copy of the kept columns: gathering with it is twice as fast as with the slice.
    order = np.argsort(near, axis=1, kind="stable")[:, : C.MARKER_COUNT].copy()
    rows = np.arange(n)[:, None]
    take_z, take_x = near[rows, order], x[rows, order]
    take_ok = take_z != np.inf
    state = np.empty((n, C.MARKER_COUNT, 2), dtype=np.float32)
    # Clipping as min(max(.)): the same as np.clip on the finite values kept, without its overhead.
    state[:, :, 0] = np.where(take_ok, np.minimum(np.maximum(take_x, -C.OBS_X_LIMIT), C.OBS_X_LIMIT), C.PAD_X)
    state[:, :, 1] = np.where(take_ok, np.minimum(np.maximum(take_z, 0.0), C.OBS_Z_LIMIT), C.PAD_Z)
    return state.reshape(n, C.OBS_SIZE)


def _row_min(key: np.ndarray):
    """Each row's minimum of key (N, K) and the first slot holding it, as a negative index (slot - K).

    (key == minimum) * [-K .. -1] has the first matching slot's code as its row minimum. Plain
    reductions, unlike argmin, stay fast along the rows of column-major arrays (the simulator's).
    """
    low = key.min(axis=1)
    return low, ((key == low[:, None]) * _negative_slots(key.shape[1])).min(axis=1)


@cache
def _negative_slots(k: int) -> np.ndarray:
    return np.arange(-k, 0, dtype=np.int16)


@cache
def _no_id(dtype: np.dtype):
    """The largest id of the ids' own integer type (np.where would wrap a wider one silently)."""
    return np.iinfo(dtype).max


def find_pair(ids: np.ndarray, x: np.ndarray, z: np.ndarray, valid: np.ndarray):
    """The marker pair: lowest visible odd id and lowest visible even id (id 0 is not even here).

    Returns (has_pair (N,) bool, mid_x (N,), mid_z (N,), theta (N,) rad, left_id (N,), right_id (N,)).
    theta = atan2(mid_x, mid_z) is the heading error to the pair's midpoint: positive when the
    midpoint lies to the right. Ids are -1 and the rest 0 where a side is missing. On a repeated id
    the earlier slot's marker counts.
    """
    ids, x, z, valid = np.asarray(ids), np.asarray(x), np.asarray(z), np.asarray(valid)
    usable = valid & (ids > C.FINISH_ID) & np.isfinite(x) & np.isfinite(z)
    odd = (ids & 1) != 0
    no_id = _no_id(ids.dtype)  # the key of a slot that holds no usable marker of a side
    left_key, li = _row_min(np.where(usable & odd, ids, no_id))
    right_key, ri = _row_min(np.where(usable & ~odd, ids, no_id))
    rows = np.arange(ids.shape[0])
    has_left, has_right = left_key != no_id, right_key != no_id
    has_pair = has_left & has_right
    mid_x = np.where(has_pair, 0.5 * (x[rows, li] + x[rows, ri]), 0.0)
    mid_z = np.where(has_pair, 0.5 * (z[rows, li] + z[rows, ri]), 0.0)
    theta = np.where(has_pair, np.arctan2(mid_x, mid_z), 0.0)
    left_id = np.where(has_left, left_key, -1)
    right_id = np.where(has_right, right_key, -1)
    return has_pair, mid_x, mid_z, theta, left_id, right_id


def reward(theta: np.ndarray, has_pair: np.ndarray) -> np.ndarray:
    """10 cos(6 theta) clipped at 0 (zero from 15 degrees of heading error on); 0 without a pair."""
    r = C.REWARD_SCALE * np.cos(C.REWARD_FREQUENCY * np.asarray(theta, dtype=np.float64))
    return np.where(np.asarray(has_pair), np.maximum(r, 0.0), 0.0)


def finish_seen(ids: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(N,) bool: the finish marker is among the detections."""
    return np.any(np.asarray(valid) & (np.asarray(ids) == C.FINISH_ID), axis=1)


def nearest_distance(x: np.ndarray, z: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(N,) distance to the nearest detected marker in the camera plane, units (inf when none)."""
    d = np.hypot(np.asarray(x, dtype=np.float64), np.asarray(z, dtype=np.float64))
    return np.min(np.where(np.asarray(valid), d, np.inf), axis=1)
