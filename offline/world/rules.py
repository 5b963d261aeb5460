"""The world's rules, shared by the simulator (offline/world/sim.py) and the software in the loop
(offline/sil/world.py): the world window, the crash rule and the ends of an episode.

World window: the markers that exist for a robot are those from WORLD_BEHIND units behind it to
the camera's max range + WORLD_AHEAD units ahead of it along the centre line (like the paper's Gazebo
runs, which loaded only the current and the next segment), measured from the start of its
centre-line piece. It keeps the visibility test cheap, and on a closed track (the ovals) the lap's
last pairs and the finish marker, which lie over the start, appear only at the end. A robot more than
WORLD_AHEAD units off the centre line may miss markers a real camera would see; it is lost long
before that matters.

Crash: the true distance from the robot to a marker of its window is <= CRASH_DISTANCE_UNITS.
Episode ends (the paper): finished when the finish marker is detected; crashed (above, unless
finished); lost after PAIR_WATCHDOG_STEPS consecutive steps without a marker pair.
"""

from __future__ import annotations

import numpy as np

from offline.world.track import CENTERLINE_STEP, Track
from onboard import contract as C

STEP_S = 1.0 / C.CONTROL_RATE_HZ
STEP_UNITS = C.LINEAR_SPEED_UNITS_S * STEP_S  # 0.1 units per step
WORLD_BEHIND = 1.0  # units of track behind the robot that exist for it (none behind it is seen or hit)
WORLD_AHEAD = 1.5  # units of track beyond the camera's max range that exist for it


def world_window(track: Track, camera_range: float) -> tuple[np.ndarray, np.ndarray]:
    """For a robot on each centre-line piece: the markers that exist for it, indices lo <= i < hi into
    the track's marker arrays (lo (K - 1,), hi (K - 1,)). camera_range: the camera's max range, units.

    Measured from the piece's start, one piece length is added ahead: the robot may be anywhere on it.
    """
    piece_s = track.centerline_s[:-1]
    lo = np.searchsorted(track.marker_s, piece_s - WORLD_BEHIND, side="left")
    hi = np.searchsorted(track.marker_s, piece_s + CENTERLINE_STEP + camera_range + WORLD_AHEAD, side="right")
    return lo, hi


def crash_rule(distance2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The crash rule over squared true distances (K, R) from each robot to the markers of its window
    (units^2): (nearest marker's row (R,), its squared distance (R,), crashed (R,) bool)."""
    nearest = np.argmin(distance2, axis=0)
    nearest2 = np.take_along_axis(distance2, nearest[None], axis=0)[0]
    return nearest, nearest2, nearest2 <= C.CRASH_DISTANCE_UNITS**2


def episode_ends(finished: np.ndarray, crashed: np.ndarray, steps_without_pair: np.ndarray):
    """(finished, crashed, lost, terminated) per robot: a finish outranks a crash, both a loss."""
    crashed = crashed & ~finished
    lost = (steps_without_pair >= C.PAIR_WATCHDOG_STEPS) & ~finished & ~crashed
    return finished, crashed, lost, finished | crashed | lost
