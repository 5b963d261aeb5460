"""The world's rules, shared by the simulator (offline/world/sim.py) and the software in the loop
(offline/sil/world.py): the world window, the crash rule, the finish line and the ends of an episode.

World window (:func:`world_window`): the markers that exist for a robot. Two kinds -
  - the window: from WORLD_BEHIND units behind the robot to the camera's max range + WORLD_AHEAD
    units ahead of it along the centre line (like the paper's Gazebo runs, which loaded only the
    current and the next segment), measured from the start of its centre-line piece;
  - fold-back markers: those on another part of the track, more than REACH_ALONG (max range +
    WORLD_AHEAD + WORLD_BEHIND) units of arc length away from every point of the robot's piece in
    both directions (cyclically on a closed track, where arc length wraps at the lap's length), and
    within max range + WORLD_AHEAD units of the piece in the plane: where a hairpin or an S-bend
    comes back into the camera's range, they are seen (and hide, and are hidden) as a real camera
    would see them.
Only the stretch just outside the window stays hidden: on a closed track (the ovals) the lap's last
pairs and the finish marker, which lie over the start, appear only at the end. A robot more than
WORLD_AHEAD units off the centre line may miss markers a real camera would see; it is lost long
before that matters. The camera model (offline/world/camera.py) then decides what is seen.

Crash: the true distance from the robot to a marker that exists for it is <= CRASH_DISTANCE_UNITS.
Episode ends (the paper): finished when the finish marker is detected; crashed (above, unless
finished); lost after PAIR_WATCHDOG_STEPS consecutive steps without a marker pair.

The finish rule (FINISH_RULES): "seen" is the paper's, above. "line" (racing) finishes a run when the
robot crosses the finish line (:class:`FinishLine`, :func:`finish_crossing`): the segment through the
finish marker square to the centre line's last direction, crossed forward once the robot has passed the
last pair. The finish marker stands on the centre line, so under "line" it is the line's sign and no
obstacle (:func:`crash_rule`'s ids), and the pair watchdog also takes the finish marker in view as
a sight to steer by: the home stretch has no pairs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from offline.world.track import CENTERLINE_STEP, Track
from onboard import contract as C
from onboard.errors import ConfigError

FINISH_RULES = ("seen", "line")
STEP_S = 1.0 / C.CONTROL_RATE_HZ
STEP_UNITS = C.LINEAR_SPEED_UNITS_S * STEP_S  # 0.1 units per step
WORLD_BEHIND = 1.0  # units of track behind the robot that exist for it (none behind it is seen or hit)
WORLD_AHEAD = 1.5  # units of track beyond the camera's max range that exist for it
CLOSED_TOLERANCE = 1e-6  # units, rad: a centre line that comes back this close to its start closes a lap


@dataclass(frozen=True)
class WorldWindow:
    """The markers that exist for a robot on each centre-line piece (indices into the track's
    marker arrays): the window lo <= i < hi (lo, hi (K - 1,)) and the fold-back markers fold
    (K - 1, F), in track order, -1 where a piece has fewer than F (F = 0: the track has none)."""

    lo: np.ndarray
    hi: np.ndarray
    fold: np.ndarray

    def markers(self, piece: int) -> np.ndarray:
        """The markers that exist for a robot on piece `piece`: the window's, then the fold-back ones."""
        fold = self.fold[piece]
        return np.concatenate([np.arange(self.lo[piece], self.hi[piece]), fold[fold >= 0]])


def world_window(track: Track, camera_range: float) -> WorldWindow:
    """The world window of every centre-line piece of `track` (module docstring). camera_range: the
    camera's max range, units. The window is measured from the piece's start with one piece length
    added ahead: the robot may be anywhere on it."""
    piece_s = track.centerline_s[:-1]
    lo = np.searchsorted(track.marker_s, piece_s - WORLD_BEHIND, side="left")
    hi = np.searchsorted(track.marker_s, piece_s + CENTERLINE_STEP + camera_range + WORLD_AHEAD, side="right")
    return WorldWindow(lo, hi, _fold_back(track, camera_range))


def _fold_back(track: Track, camera_range: float) -> np.ndarray:
    """fold (K - 1, F) of :class:`WorldWindow`: per piece, the markers of other parts of the track
    within camera_range + WORLD_AHEAD of it in the plane."""
    reach_along = camera_range + WORLD_AHEAD + WORLD_BEHIND
    start_s, piece_length = track.centerline_s[:-1, None], np.diff(track.centerline_s)[:, None]
    after_start = track.marker_s[None] - start_s  # (K - 1, M) units
    lap = lap_length(track)
    if lap is None:
        elsewhere = (after_start - piece_length > reach_along) | (-after_start > reach_along)
    else:  # after_start in [0, lap): ahead of the piece by after_start - its length, behind by the rest
        after_start = np.mod(after_start, lap)
        elsewhere = (after_start - piece_length > reach_along) & (lap - after_start > reach_along)
    near = _distance_to_pieces(track.pieces, track.marker_xy) <= camera_range + WORLD_AHEAD
    found = elsewhere & near
    fold = np.full((len(found), int(found.sum(axis=1).max(initial=0))), -1, dtype=np.int64)
    for piece in np.flatnonzero(found.any(axis=1)):
        markers = np.flatnonzero(found[piece])
        fold[piece, : len(markers)] = markers
    return fold


def _distance_to_pieces(pieces: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """(K - 1, M) distances from each centre-line piece (a pieces table) to each point xy (M, 2), units."""
    ax, ay, abx, aby, length2 = (row[:, None] for row in pieces[:5])
    rx, ry = xy[None, :, 0] - ax, xy[None, :, 1] - ay
    t = np.clip((rx * abx + ry * aby) / length2, 0.0, 1.0)
    return np.hypot(rx - t * abx, ry - t * aby)


def lap_length(track: Track) -> float | None:
    """The arc length after which a closed track's centre line passes its start again along the start
    heading (units; the ovals: pair 90's midpoint), or None for an open track."""
    line, heading = track.centerline, np.arctan2(track.pieces[3], track.pieces[2])
    back = np.hypot(*(line[1:-1] - line[0]).T) < CLOSED_TOLERANCE
    same_heading = np.abs(np.angle(np.exp(1j * (heading[1:] - heading[0])))) < CLOSED_TOLERANCE
    closes = np.flatnonzero(back & same_heading) + 1
    return float(track.centerline_s[closes[0]]) if closes.size else None


def crash_rule(distance2: np.ndarray, ids: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """The crash rule over squared true distances (K, R) from each robot to the markers that exist for
    it (units^2): (nearest marker's row (R,), its squared distance (R,), crashed (R,) bool). ids (K, R):
    the markers' ids under the finish rule "line", whose finish marker is no obstacle (the line's sign);
    None: every marker is one."""
    if ids is not None:
        distance2 = np.where(ids == C.FINISH_ID, np.float32(np.inf), distance2)
    nearest = np.argmin(distance2, axis=0)
    nearest2 = np.take_along_axis(distance2, nearest[None], axis=0)[0]
    return nearest, nearest2, nearest2 <= C.CRASH_DISTANCE_UNITS**2


def episode_ends(finished: np.ndarray, crashed: np.ndarray, steps_without_pair: np.ndarray):
    """(finished, crashed, lost, terminated) per robot: a finish outranks a crash, both a loss."""
    crashed = crashed & ~finished
    lost = (steps_without_pair >= C.PAIR_WATCHDOG_STEPS) & ~finished & ~crashed
    return finished, crashed, lost, finished | crashed | lost


def check_finish_rule(finish: str) -> str:
    """The finish rule's name; ConfigError unless one of FINISH_RULES."""
    if finish not in FINISH_RULES:
        raise ConfigError(f"unknown finish rule {finish!r}: use one of {', '.join(FINISH_RULES)}")
    return finish


@dataclass(frozen=True)
class FinishLine:
    """A track's finish line (units): the segment through the finish marker's designed position, square
    to the centre line's last direction, reaching half_length either side of it (a track width: never
    to another part of the track). A crossing counts going `forward` from arc length armed_s on."""

    point: np.ndarray  # (2,) the finish marker's designed position
    forward: np.ndarray  # (2,) unit vector: the centre line's direction at the finish
    half_length: float
    armed_s: float  # the last pair's midpoint along the centre line


def finish_line(track: Track) -> FinishLine:
    """The finish line of `track` (on the ovals over the lap's start: armed only on the lap's last pair):
    through the finish marker as placed, across the centre line's direction at its end (the designed
    track's, so that a marker moved by track noise moves the line, not its direction)."""
    end = track.centerline[-1]
    ends = track.centerline[np.hypot(*(track.centerline - end).T) > CLOSED_TOLERANCE]
    direction = end - ends[-1]
    return FinishLine(np.asarray(track.finish_xy, dtype=np.float64), direction / np.hypot(*direction),
                      float(track.width), float(track.pair_s[-1]))


def finish_crossing(prev_xy, xy, s, point, forward, half_length, armed_s) -> np.ndarray:
    """The fraction (0, 1] of the straight path prev_xy -> xy (N, 2) at which each robot crosses the
    finish line forward, NaN where it does not; s (N,) the robot's arc length along the centre line at xy.
    The line's point, forward (N, 2), half_length and armed_s (N,) per robot (FinishLine's fields)."""
    before = np.einsum("nj,nj->n", prev_xy - point, forward)  # signed distance past the line, units
    after = np.einsum("nj,nj->n", xy - point, forward)
    crosses = (before < 0.0) & (after >= 0.0) & (s >= armed_s)
    fraction = np.where(crosses, before / np.where(crosses, before - after, -1.0), np.nan)
    at = prev_xy + np.where(crosses, fraction, 0.0)[:, None] * (xy - prev_xy) - point
    along_line = np.abs(at[:, 0] * forward[:, 1] - at[:, 1] * forward[:, 0])
    return np.where(along_line <= half_length, fraction, np.nan)


class LapClock:
    """Per robot: the path length driven this episode (units, up to the finish line once crossed) and
    the lap time (s, from the episode's start to the crossing, interpolated within the step; NaN
    before it)."""

    def __init__(self, num_envs: int):
        self.distance_units = np.zeros(num_envs)
        self.lap_time_s = np.full(num_envs, np.nan)

    def start(self, rows) -> None:
        self.distance_units[rows] = 0.0
        self.lap_time_s[rows] = np.nan

    def advance(self, prev_xy, xy, steps, fraction) -> np.ndarray:
        """One step from prev_xy to xy (N, 2), `steps` (N,) the episode's steps including this one,
        `fraction` finish_crossing's. Returns crossed (N,) bool: the line crossed for the first time."""
        running = np.isnan(self.lap_time_s)
        crossed = running & ~np.isnan(fraction)
        self.distance_units += np.where(crossed, fraction, running) * np.hypot(*(xy - prev_xy).T)
        self.lap_time_s = np.where(crossed, (steps - 1 + fraction) * STEP_S, self.lap_time_s)
        return crossed
