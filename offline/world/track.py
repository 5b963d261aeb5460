"""Tracks: the paper's marker layout, built from a spec string.

A track is a chain of segments. Each segment holds PAIRS marker pairs (default 15): odd ids on the
left edge, even ids on the right, pair k = ids (2k-1, 2k) counted along the whole track, and the
finish marker (id 0) on the centre line 3 units past the last pair.

Segment geometry (the original implementation's layout, in its own segment frame: origin at the
segment's start, heading +x):

- Straight (angle 0): pairs 1 unit apart, the first 1 unit after the origin.
- Turn by ANGLE degrees (negative = left) about a circle of inner radius R (default 10): the arc
  starts 1 unit after the origin; the first n = min(PAIRS, floor(|ANGLE| / 90 * 8) + 2) pairs lie on
  the arc at angles k * ANGLE / n, k = 0..n-1; the remaining PAIRS - n pairs continue 1 unit apart on
  a straight that leaves the arc's end (the first of them exactly at the arc's end).
- Chaining: the next segment's origin is the centre of this segment's last pair, its heading turned
  by this segment's angle. When every pair of a turn is on its arc, the next origin is the point
  1 unit before the arc's end on the exit heading, so the next pair 1 sits at the arc's end.

The centre line runs at half the track width from each edge; a marker stands at +/- width/2 from it.
Its printed face looks back along the track toward the oncoming robot, turned 20 degrees toward the
centre line. Pair heights alternate low (0.1) / high (0.5) so that nearer pairs hide fewer markers.

World frame: x, y in track units, yaw counter-clockwise from +x; the track starts at the origin
heading +x; left of the robot is +y at yaw 0.

Spec strings (used everywhere a track is named): comma-separated parts, each a segment
``ANGLE[@RADIUS][xPAIRS]`` (degrees, negative = left; inner radius in units; pairs) or a name:
``left`` (-90), ``straight`` (0), ``right`` (90), ``oval-acw`` (-90,-90,0,-90,-90,0) and
``oval-cw`` (90,90,0,90,90,0). Example: ``0x5,-135@6x20,60@14``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from offline.world.centerline import centerline_pieces, pairs_passed, progress_table, project
from onboard import contract as C
from onboard.errors import RacerError

DEFAULT_INNER_RADIUS = 10.0  # units
DEFAULT_PAIRS = 15  # marker pairs per segment
DEFAULT_WIDTH = 2.0  # units between the left and the right markers of a pair
PAIR_SPACING = 1.0  # units between pairs along a straight, and from a segment's origin to its pair 1
FINISH_DISTANCE = 3.0  # units from the last pair to the finish marker, on the centre line
START_BACKOFF = 1.0  # the start pose is this far before pair 1's midpoint
START_OFFSETS = {"L": 0.5, "C": 0.0, "R": -0.5}  # lateral start offsets, units (+ = left)
INWARD_ROTATION = math.radians(20.0)  # markers turned toward the centre line
LOW_HEIGHT, HIGH_HEIGHT, FINISH_HEIGHT = 0.1, 0.5, 0.6  # marker centre heights above ground, units
NOISE_POSITION = 0.05  # track noise: uniform +/- units in x and y per marker
NOISE_ROTATION = math.radians(15.0)  # track noise: uniform +/- rad per marker
MAX_TURN_DEG = 180.0
MAX_MARKER_ID = 999  # the 4x4_1000 ArUco dictionary's last id
CENTERLINE_STEP = 0.25  # units between the centre line's polyline vertices (at most)

# The paper's training segments: -90..90 degrees in 15-degree steps; 13 x 13 = 169 two-segment tracks.
SEGMENT_ANGLES = tuple(range(-90, 91, 15))
TWO_SEGMENT_SPECS = tuple(f"{a},{b}" for a in SEGMENT_ANGLES for b in SEGMENT_ANGLES)
NAMED_SPECS = {
    "left": "-90",
    "straight": "0",
    "right": "90",
    "oval-acw": "-90,-90,0,-90,-90,0",
    "oval-cw": "90,90,0,90,90,0",
}


class TrackSpecError(RacerError, ValueError):
    """A track spec (or track option) that cannot be built; the message names the bad part."""


@dataclass(frozen=True)
class Segment:
    """One segment: turn angle in degrees (negative = left, 0 = straight), inner radius, pairs."""

    angle_deg: float
    inner_radius: float = DEFAULT_INNER_RADIUS
    pairs: int = DEFAULT_PAIRS

    @property
    def arc_pairs(self) -> int:
        """Pairs on the arc: min(pairs, floor(|angle| / 90 * 8) + 2); 0 for a straight."""
        if self.angle_deg == 0:
            return 0
        exact_angle = Fraction(abs(self.angle_deg)).limit_denominator(10**6)  # 45 / 90 * 8 is exactly 4
        return min(self.pairs, math.floor(exact_angle * 8 / 90) + 2)


_NUMBER = r"\d+(?:\.\d+)?"
_SEGMENT_RE = re.compile(rf"^(?P<angle>[+-]?{_NUMBER})(?:@(?P<radius>{_NUMBER}))?(?:x(?P<pairs>\d+))?$")


def parse_spec(spec: str) -> tuple[Segment, ...]:
    """Spec string -> segments. Raises TrackSpecError naming the bad part."""
    if not isinstance(spec, str) or not spec.strip():
        raise TrackSpecError("empty track spec: give segments like '-90,90' or a name " + _names())
    segments: list[Segment] = []
    for raw in spec.split(","):
        part = raw.strip().lower()
        if part in NAMED_SPECS:
            segments.extend(parse_spec(NAMED_SPECS[part]))
            continue
        match = _SEGMENT_RE.match(part)
        if not match:
            raise TrackSpecError(
                f"track spec {spec!r}: bad segment {raw.strip()!r} (expected ANGLE[@RADIUS][xPAIRS], "
                f"e.g. -90@10x15, or a name {_names()})"
            )
        angle = float(match["angle"])
        if abs(angle) > MAX_TURN_DEG:
            raise TrackSpecError(
                f"track spec {spec!r}: segment {raw.strip()!r}: turn angle beyond +/-{MAX_TURN_DEG:g} degrees"
            )
        radius = float(match["radius"]) if match["radius"] else DEFAULT_INNER_RADIUS
        if radius <= 0:
            raise TrackSpecError(f"track spec {spec!r}: segment {raw.strip()!r}: inner radius must be > 0")
        pairs = int(match["pairs"]) if match["pairs"] else DEFAULT_PAIRS
        if pairs < 1:
            raise TrackSpecError(f"track spec {spec!r}: segment {raw.strip()!r}: needs at least 1 pair")
        segments.append(Segment(angle, radius, pairs))
    total = sum(s.pairs for s in segments)
    if 2 * total > MAX_MARKER_ID:
        raise TrackSpecError(
            f"track spec {spec!r}: {total} pairs need ids up to {2 * total}, "
            f"beyond the marker dictionary's {MAX_MARKER_ID}"
        )
    return tuple(segments)


def _names() -> str:
    return "(" + ", ".join(NAMED_SPECS) + ")"


def random_two_segment_spec(rng: np.random.Generator) -> str:
    """Two segments drawn uniformly from the paper's 13 types, as in its training."""
    a, b = rng.integers(0, len(SEGMENT_ANGLES), size=2)
    return f"{SEGMENT_ANGLES[a]},{SEGMENT_ANGLES[b]}"


@dataclass(frozen=True)
class Track:
    """A built track. Arrays are read-only numpy arrays; world track units and radians.

    Markers are ordered by pair along the track (ids 1, 2, 3, 4, ...), the finish marker (id 0) last.
    """

    spec: str
    width: float
    segments: tuple[Segment, ...]
    marker_ids: np.ndarray  # (M,) int64
    marker_xy: np.ndarray  # (M, 2) world position of each marker's centre
    marker_normal_yaw: np.ndarray  # (M,) world direction the printed face looks toward, rad
    marker_height: np.ndarray  # (M,) centre height above ground, units
    marker_segment: np.ndarray  # (M,) index of the segment the marker belongs to (finish: the last)
    pair_midpoints: np.ndarray  # (P, 2) midpoint of each pair's designed (noise-free) positions
    num_pairs: int
    centerline: np.ndarray  # (K, 2) polyline from the start to the finish marker
    centerline_s: np.ndarray = field(repr=False)  # (K,) arc length of each vertex from the start
    pair_s: np.ndarray = field(repr=False)  # (P,) arc length of each pair midpoint along the centre line
    segment_end_s: np.ndarray = field(repr=False)  # (S,) arc length where each segment ends (next origin)
    # The centre line's pieces table and progress tables (offline/world/centerline.py).
    pieces: np.ndarray = field(repr=False)  # (6, K - 1)
    passed_at_piece: np.ndarray = field(repr=False)  # (K - 1,) pairs passed at each piece's start
    next_pair_s: np.ndarray = field(repr=False)  # (R, K - 1) arc lengths of the next pairs after it
    heading0: float = 0.0  # the track's first direction, rad

    @property
    def length(self) -> float:
        """Centre-line length from the start to the finish marker, units."""
        return float(self.centerline_s[-1])

    @property
    def finish_xy(self) -> np.ndarray:
        return self.marker_xy[-1]

    def start_offset(self, start: str = "C") -> float:
        """Lateral offset of a start from the centre line, units (+ = left).

        START_OFFSETS' 0.5 units (the paper's 0.425 m) - on a track narrower than 2 units at most half
        the width less the crash distance: there a 0.5-unit offset would put pair 1's marker within the
        crash distance of a robot driving straight, and the start would be lost before the first step.
        """
        key = str(start).upper()
        if key not in START_OFFSETS:
            raise TrackSpecError(f"unknown start {start!r}: use L, C or R")
        limit = max(self.width / 2.0 - C.CRASH_DISTANCE_UNITS, 0.0)
        return math.copysign(min(abs(START_OFFSETS[key]), limit), START_OFFSETS[key])

    def start_pose(self, start: str = "C") -> tuple[float, float, float]:
        """(x, y, yaw): START_BACKOFF before pair 1's midpoint, start_offset(start) to its left."""
        offset = self.start_offset(start)
        heading = self.heading0
        forward = np.array([math.cos(heading), math.sin(heading)])
        left = np.array([-forward[1], forward[0]])
        xy = self.pair_midpoints[0] - START_BACKOFF * forward + offset * left
        return float(xy[0]), float(xy[1]), float(heading)

    @property
    def marker_s(self) -> np.ndarray:
        """(M,) arc length of each marker along the centre line: its pair's midpoint (finish: the end)."""
        return np.append(np.repeat(self.pair_s, 2), self.length)

    def project(self, xy) -> tuple[np.ndarray, np.ndarray]:
        """Nearest point on the centre line: (arc length s (...), distance (...)), units.

        On a closed track (the ovals) the stretch from the last pair to the finish marker runs over the
        start; a tie goes to the smaller arc length. The simulator and the software in the loop follow
        each robot's arc length along its path instead, which stays right there.
        """
        _, s, distance = self._project(xy)
        return s, distance

    def progress(self, xy) -> np.ndarray:
        """Fraction of pair midpoints passed (the paper's completion, 0..1) at positions xy (..., 2)."""
        piece, s, _ = self._project(xy)
        return pairs_passed(self.passed_at_piece, self.next_pair_s, piece, s) / self.num_pairs

    def deviation(self, xy) -> np.ndarray:
        """Lateral distance from positions xy (..., 2) to the continuous centre line, units."""
        return self.project(xy)[1]

    def _project(self, xy):
        """(piece, s, distance), each of xy's leading shape, searching every piece of the centre line."""
        xy = np.asarray(xy, dtype=np.float64)
        flat = xy.reshape(-1, 2)
        every = np.broadcast_to(np.arange(self.pieces.shape[1])[:, None], (self.pieces.shape[1], len(flat)))
        return tuple(a.reshape(xy.shape[:-1]) for a in project(self.pieces, every, flat[:, 0], flat[:, 1]))


def build_track(
    spec: str, *, width: float = DEFAULT_WIDTH, noise: bool = False, seed: int | None = None
) -> Track:
    """Build a track from its spec. noise: displace (+/-0.05 units) and rotate (+/-15 deg) each marker."""
    segments = parse_spec(spec)
    if not (isinstance(width, int | float) and math.isfinite(width) and width > 0):
        raise TrackSpecError(f"track width must be a positive number of units, got {width!r}")
    plan = _lay_out(segments, width / 2.0)
    mid, tangent = np.array(plan.mids), np.array(plan.tangents)
    ids, xy, yaw, height = _markers(mid, tangent, plan.finish, plan.heading, width / 2.0)
    marker_segment = np.append(np.repeat(np.array(plan.pair_segment, dtype=np.int64), 2), len(segments) - 1)
    if noise:
        xy, yaw = apply_track_noise(xy, yaw, np.random.default_rng(seed))
    yaw = wrap_angle(yaw)
    centerline, s, segment_end_s = _centerline(np.array(plan.line), plan.segment_end_vertex)
    pieces = centerline_pieces(centerline, s)
    pair_s = _pair_arc_lengths(centerline, s, mid)
    passed, next_pair_s = progress_table(s, pair_s)
    for a in (ids, xy, yaw, height, marker_segment, mid, centerline, s, pair_s, segment_end_s, pieces, passed,
              next_pair_s):
        a.setflags(write=False)
    return Track(
        spec=spec, width=float(width), segments=segments, marker_ids=ids, marker_xy=xy,
        marker_normal_yaw=yaw, marker_height=height, marker_segment=marker_segment,
        pair_midpoints=mid, num_pairs=len(mid), centerline=centerline, centerline_s=s, pair_s=pair_s,
        segment_end_s=segment_end_s, pieces=pieces, passed_at_piece=passed, next_pair_s=next_pair_s,
    )


@dataclass
class _Plan:
    """A track as it is laid out segment by segment: designed pair midpoints, the track direction at
    each pair (rad), each pair's segment, the centre-line vertices and each segment's last vertex."""

    mids: list[np.ndarray] = field(default_factory=list)
    tangents: list[float] = field(default_factory=list)
    pair_segment: list[int] = field(default_factory=list)
    line: list[np.ndarray] = field(default_factory=lambda: [np.zeros(2)])
    segment_end_vertex: list[int] = field(default_factory=list)
    heading: float = 0.0  # the direction of the segment being laid, rad
    finish: np.ndarray | None = None  # the finish marker's position

    def add_pair(self, midpoint: np.ndarray, tangent: float, segment: int) -> None:
        self.mids.append(midpoint)
        self.tangents.append(tangent)
        self.pair_segment.append(segment)

    def straight_to(self, point: np.ndarray) -> None:
        """Centre-line vertices on the straight from the last one to point, CENTERLINE_STEP apart at most."""
        start = self.line[-1]
        n = max(1, math.ceil(np.linalg.norm(point - start) / CENTERLINE_STEP - 1e-9))
        self.line.extend(start + (point - start) * (i / n) for i in range(1, n + 1))


def _unit(a: float) -> np.ndarray:
    return np.array([math.cos(a), math.sin(a)])


def _lay_out(segments: tuple[Segment, ...], half: float) -> _Plan:
    """Every segment's pairs and centre line, chained (module docstring), then the finish's straight."""
    plan, origin = _Plan(), np.zeros(2)
    for index, seg in enumerate(segments):
        arc_start = origin + PAIR_SPACING * _unit(plan.heading)
        plan.straight_to(arc_start)
        arc_end = _lay_arc(plan, seg, index, arc_start, half) if seg.arc_pairs else arc_start
        plan.heading += -math.radians(seg.angle_deg)
        origin = _lay_straight_pairs(plan, seg.pairs - seg.arc_pairs, index, arc_end)
        plan.segment_end_vertex.append(len(plan.line) - 1)
    plan.finish = origin + FINISH_DISTANCE * _unit(plan.heading)
    plan.straight_to(plan.finish)
    return plan


def _lay_arc(plan: _Plan, seg: Segment, index: int, arc_start: np.ndarray, half: float) -> np.ndarray:
    """A turn's arc pairs and centre line from arc_start on the plan's heading; returns the arc's end."""
    heading, n_arc = plan.heading, seg.arc_pairs
    turn = -math.radians(seg.angle_deg)  # counter-clockwise positive: a left turn (negative angle) is +
    side = 1.0 if turn > 0 else -1.0  # the circle's centre lies to the left for a left turn
    radius = seg.inner_radius + half  # the centre line's radius
    centre = arc_start + side * radius * _unit(heading + math.pi / 2)

    def on_arc(phi: float) -> np.ndarray:
        return centre + radius * _unit(heading - side * math.pi / 2 + side * phi)

    for k in range(n_arc):
        phi = k * abs(turn) / n_arc
        plan.add_pair(arc_start if k == 0 else on_arc(phi), heading + side * phi, index)
    steps = max(1, math.ceil(radius * abs(turn) / CENTERLINE_STEP))
    plan.line.extend(on_arc(abs(turn) * i / steps) for i in range(1, steps + 1))
    return on_arc(abs(turn))


def _lay_straight_pairs(plan: _Plan, n_straight: int, index: int, start: np.ndarray) -> np.ndarray:
    """A segment's pairs after its arc, PAIR_SPACING apart on the plan's heading from start; returns the
    next segment's origin (the last of them)."""
    for j in range(n_straight):
        plan.add_pair(start + j * PAIR_SPACING * _unit(plan.heading), plan.heading, index)
    origin = start + (n_straight - 1) * PAIR_SPACING * _unit(plan.heading)
    if n_straight > 1:
        plan.straight_to(origin)
    return origin


def _markers(mid: np.ndarray, tangent: np.ndarray, finish: np.ndarray, heading: float, half: float):
    """(ids, xy, normal yaw, height) of the pairs at midpoints mid (P, 2) and of the finish marker."""
    num_pairs = len(mid)
    normal_left = np.stack([-np.sin(tangent), np.cos(tangent)], axis=1)
    xy = np.empty((2 * num_pairs + 1, 2))
    xy[0:-1:2] = mid + half * normal_left  # odd ids: left edge
    xy[1:-1:2] = mid - half * normal_left  # even ids: right edge
    xy[-1] = finish
    # The face looks back along the track (tangent + pi), turned 20 deg toward the centre line.
    yaw = np.empty(2 * num_pairs + 1)
    yaw[0:-1:2] = tangent + math.pi + INWARD_ROTATION
    yaw[1:-1:2] = tangent + math.pi - INWARD_ROTATION
    yaw[-1] = heading + math.pi
    ids = np.empty(2 * num_pairs + 1, dtype=np.int64)
    ids[0:-1:2] = np.arange(1, 2 * num_pairs, 2)
    ids[1:-1:2] = np.arange(2, 2 * num_pairs + 1, 2)
    ids[-1] = C.FINISH_ID
    pair_height = np.where(np.arange(num_pairs) % 2 == 0, LOW_HEIGHT, HIGH_HEIGHT)  # pair 1 low, 2 high...
    height = np.append(np.repeat(pair_height, 2), FINISH_HEIGHT)
    return ids, xy, yaw, height


def _centerline(raw_line: np.ndarray, segment_end_vertex: list[int]):
    """(vertices, their arc lengths, each segment's end arc length), without zero-length pieces."""
    raw_s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(raw_line, axis=0), axis=1))])
    keep = np.ones(len(raw_line), dtype=bool)
    keep[1:] = np.diff(raw_s) > 1e-9
    return raw_line[keep], raw_s[keep], raw_s[segment_end_vertex]


def _pair_arc_lengths(line: np.ndarray, line_s: np.ndarray, mid: np.ndarray) -> np.ndarray:
    """Arc length of each pair midpoint, walking forward so a closed track's overlap cannot confuse them:
    the polyline point nearest the midpoint; among ties (1e-6 units), the one nearest the last pair's."""
    a, ab = line[:-1], np.diff(line, axis=0)
    seg_len = np.linalg.norm(ab, axis=1)
    pair_s, guess = np.empty(len(mid)), 0.0
    for i, point in enumerate(mid):
        t = np.clip(np.einsum("ij,ij->i", point - a, ab) / seg_len**2, 0.0, 1.0)
        d = np.linalg.norm(point - a - t[:, None] * ab, axis=1)
        s = line_s[:-1] + t * seg_len
        candidates = np.flatnonzero(d <= d.min() + 1e-6)
        pair_s[i] = guess = float(s[candidates[np.argmin(np.abs(s[candidates] - guess))]])
    return pair_s


def apply_track_noise(xy: np.ndarray, yaw: np.ndarray, rng: np.random.Generator):
    """Track noise: each marker displaced uniformly by +/-0.05 units in x and y, rotated by +/-15 deg.

    Works on any leading shape (..., M, 2) / (..., M), so the simulator noises a batch of tracks at once.
    """
    xy = xy + rng.uniform(-NOISE_POSITION, NOISE_POSITION, size=np.shape(xy))
    yaw = yaw + rng.uniform(-NOISE_ROTATION, NOISE_ROTATION, size=np.shape(yaw))
    return xy, yaw


def wrap_angle(a):
    """Angle(s) wrapped to [-pi, pi), rad."""
    return np.mod(np.asarray(a) + math.pi, 2 * math.pi) - math.pi
