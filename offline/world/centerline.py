"""The centre line as tables of pieces: projection onto it, arc length and progress.

A track's centre line is a polyline from the start to the finish marker (offline/world/track.py). Its
pieces (vertex k to vertex k + 1) are stored as one table, PIECE_FIELDS by piece, so that a single
``take`` reads everything the projection needs. The simulator stacks the tables of all its tracks into
one (pieces numbered flat over the bank, offline/world/bank.py); the software in the loop uses its
track's own; Track.project searches all pieces of its track. All three call :func:`project`.

A robot's progress is the fraction of the track's pair midpoints it has passed along the centre line,
read from its piece and arc length (:func:`pairs_passed`).
"""

from __future__ import annotations

import numpy as np

# Rows of a pieces table: start x, start y, vector x, vector y (units), squared length (units^2) and
# arc length of the start from the track's start (units).
PIECE_FIELDS = ("x", "y", "dx", "dy", "length2", "s")
PASSED_SLACK = 1e-9  # units: a pair midpoint counts as passed from this much before it
MIN_LENGTH2 = 1e-18  # units^2: the squared length of a padding piece (no division by zero)


def centerline_pieces(line: np.ndarray, line_s: np.ndarray) -> np.ndarray:
    """The pieces table (6, K - 1) of a polyline line (K, 2) with vertex arc lengths line_s (K,)."""
    ab = np.diff(line, axis=0)
    length2 = np.maximum(np.einsum("kj,kj->k", ab, ab), MIN_LENGTH2)
    return np.stack([line[:-1, 0], line[:-1, 1], ab[:, 0], ab[:, 1], length2, line_s[:-1]])


def project(pieces: np.ndarray, candidates: np.ndarray, x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest point on the centre line among the candidate pieces of each robot.

    candidates (W, R): piece numbers (columns of `pieces`) searched for robot r; x, y (R,) positions.
    Returns (piece (R,), arc length s (R,), distance (R,)), units. A tie goes to the first candidate,
    so candidates in track order break it toward the smaller arc length.
    The search runs on (W, R) arrays, robots along the rows: numpy runs long inner loops so.
    """
    ax, ay, abx, aby, length2, start_s = pieces.take(candidates, axis=1)
    rx, ry = x - ax, y - ay
    t = np.minimum(np.maximum((rx * abx + ry * aby) / length2, 0.0), 1.0)  # np.clip, without its overhead
    d2 = (rx - t * abx) ** 2 + (ry - t * aby) ** 2
    pick = (np.argmin(d2, axis=0), np.arange(candidates.shape[1]))
    return candidates[pick], start_s[pick] + t[pick] * np.sqrt(length2[pick]), np.sqrt(d2[pick])


def near_pieces(offsets: np.ndarray, piece: np.ndarray, first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """Candidates (W, R) for :func:`project`: piece + offsets (W,), kept within [first, last] (R,)."""
    window = offsets[:, None] + piece
    return np.minimum(np.maximum(window, first), last)  # np.clip, cheaper


def progress_table(line_s: np.ndarray, pair_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per piece of a centre line: (pairs passed at its start (K - 1,), arc lengths of the next pairs
    after its start (R, K - 1), inf where there are none), R at least 2 and enough for every piece."""
    start_s = line_s[:-1]
    passed = np.searchsorted(pair_s, start_s + PASSED_SLACK, side="right")
    within = np.searchsorted(pair_s, line_s[1:] + 2 * PASSED_SLACK, side="right") - passed
    rows = max(2, int(within.max(initial=0)))
    padded = np.append(pair_s, np.full(rows, np.inf))
    return passed, np.stack([padded[passed + r] for r in range(rows)])


def pairs_passed(passed: np.ndarray, next_pair_s: np.ndarray, piece, s) -> np.ndarray:
    """Pair midpoints passed by robots at arc length s on centre-line piece `piece` (tables of
    :func:`progress_table`)."""
    s = s + PASSED_SLACK
    count = passed.take(piece) + (s >= next_pair_s[0].take(piece))
    for row in next_pair_s[1:]:
        count += s >= row.take(piece)
    return count
