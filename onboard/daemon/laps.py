"""Lap time and pairs passed on the robot: the last sight of a marker plus the odometry driven since.

The robot has no ground truth. A marker's forward distance z at its last sight (track units, the
camera's axis, onboard/perception/detect.py) is how much farther the robot has to drive to draw level
with it, and the wheel odometry (path length, the chords between the cycles' odometry positions) says
how far it drove since. So a marker is **passed** once the path driven since its last sight reaches
z x the unit length (since the frame's capture: the path length there is interpolated between the
cycles' odometry, as the robot drove on during the camera's and the cycle's latency):

- pair k (ids 2k-1, 2k) is passed when the path since the last cycle either of its markers was in
  view reaches their mean z: the pairs that came up and went behind (a pair ahead that was never in
  view, or one still ahead, is not passed);
- the **finish line** (the line through the finish marker, id 0, across the track) is crossed when
  the path since the last sight of the finish marker reaches its z. The crossing time is interpolated
  between the two cycles whose odometry straddles it; the lap time is that time minus the run's first
  cycle. A run that stops before its odometry gets there (``run.finish = "seen"``: the finish stop at
  the first sight) has the rest extrapolated at the odometry's last speed (``extrapolated_m``).

The finish marker counts only under the daemon's finish rule (onboard/daemon/safety.py): once a pair
>= pairs - FINISH_MARGIN_PAIRS was in view (both markers; ``runs.highest_pair_in_view``), so on an oval
the finish marker seen from the start does not end the lap.

Error of the estimate (docs/onboard.md, "Lap time"): z is the distance along the camera's axis, not
along the path. With a heading error psi to the track and a lateral offset m from the marker, the path
to the line is d / cos(psi) for z = d cos(psi) + m sin(psi): about m psi - d psi^2 units, small because
the last sight is the nearest one; plus the pose estimate's error in z (under 1 % within 3 m) and the
odometry's (wheel slip; none in the emulator). The software in the loop measures it against the true
crossing (docs/sil.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from onboard import contract as C
from onboard.daemon.safety import FINISH_MARGIN_PAIRS

MIN_EXTRAPOLATION_SPEED_M_S = 0.01  # slower than this at the end, a lap's rest is not extrapolated


def highest_complete_pair(ids, pairs: int | None = None) -> int:
    """The highest pair k whose both markers (ids 2k-1, 2k) are among ``ids``, k <= ``pairs`` when
    known; else 0. The finish rule's input (``runs.highest_pair_in_view``)."""
    complete = (right // 2 for right in ids if right > C.FINISH_ID and right % 2 == 0 and right - 1 in ids)
    return max((k for k in complete if pairs is None or k <= pairs), default=0)


@dataclass
class LapTracker:
    """Fed one cycle at a time (:meth:`update`); knows the pairs passed and the finish-line crossing."""

    unit_length_m: float  # metres per track unit on this track
    pairs: int | None = None  # the track's marker pairs (the finish rule, and pairs beyond it are misreads)
    distance_m: float = 0.0  # path length driven since the first cycle, odometry
    passed: set[int] = field(default_factory=set)  # pair indices passed
    crossed_t: float | None = None  # when the finish line was crossed, clock s
    crossed_distance_m: float | None = None  # the path length there
    start_t: float | None = None  # the first cycle's time, clock s
    _targets: dict[int, float] = field(default_factory=dict)  # pair -> path length at which it is passed
    _finish_target_m: float | None = None
    _finish_counts: bool = False
    _last: tuple[float, float, float, float] | None = None  # t, odometry x, y, speed (m/s)

    def update(self, t: float, detections, odometry, captured_t: float | None = None) -> None:
        """One cycle at clock time ``t`` (s): its detections ((id, x, z) units, or objects with those
        attributes), the odometry [x m, y m, heading, v m/s, ...] (None: no feedback yet) and when its
        frame was captured (clock s; None: at ``t``)."""
        if self.start_t is None:
            self.start_t = t
        t0, d0 = (t if self._last is None else self._last[0]), self.distance_m
        if odometry is not None:
            x, y, speed = float(odometry[0]), float(odometry[1]), float(odometry[3])
            if self._last is not None:
                self.distance_m += math.hypot(x - self._last[1], y - self._last[2])
            self._last = (t, x, y, speed)
        self._pass(t0, d0, t)
        self._sight(detections, _between(d0, self.distance_m, t0, t, t if captured_t is None else captured_t))

    def _pass(self, t0: float, d0: float, t: float) -> None:
        """Pairs and the finish line the path reached between the previous cycle and this one."""
        for pair, target in list(self._targets.items()):
            if self.distance_m >= target:
                self.passed.add(pair)
                del self._targets[pair]
        target = self._finish_target_m
        if self.crossed_t is None and target is not None and self.distance_m >= target:
            share = 1.0 if self.distance_m <= d0 else (target - d0) / (self.distance_m - d0)
            self.crossed_t = t0 + min(1.0, max(0.0, share)) * (t - t0)
            self.crossed_distance_m = target

    def _sight(self, detections, seen_at_m: float) -> None:
        """Set the path lengths at which the markers in view will be passed; ``seen_at_m`` is the path
        length where the frame was captured (the robot drove on while the frame travelled)."""
        ahead: dict[int, list[float]] = {}
        finish_z = None
        for marker_id, z in ((int(_get(d, 0, "id")), float(_get(d, 2, "z"))) for d in detections):
            if marker_id == C.FINISH_ID:
                finish_z = z
            elif self.pairs is None or marker_id <= 2 * self.pairs:
                ahead.setdefault((marker_id + 1) // 2, []).append(z)
        for pair, zs in ahead.items():
            self._targets[pair] = seen_at_m + max(0.0, sum(zs) / len(zs)) * self.unit_length_m
        finish_from = 0 if self.pairs is None else max(0, self.pairs - FINISH_MARGIN_PAIRS)
        ids = {int(_get(d, 0, "id")) for d in detections}
        if highest_complete_pair(ids, self.pairs) >= finish_from:
            self._finish_counts = True
        if finish_z is not None and self._finish_counts and self.crossed_t is None:
            self._finish_target_m = seen_at_m + max(0.0, finish_z) * self.unit_length_m

    @property
    def pairs_passed(self) -> int:
        return len(self.passed)

    @property
    def line_crossed(self) -> bool:
        return self.crossed_t is not None

    @property
    def line_ahead(self) -> bool:
        """The finish marker counted and the odometry has not yet reached its line."""
        return self._finish_target_m is not None and self.crossed_t is None

    def lap(self) -> Lap | None:
        """The lap's estimate: crossed by the odometry, or extrapolated from the last cycle at its
        odometry speed; None when the finish marker never counted or the robot stood still short of it."""
        if self.start_t is None or self._finish_target_m is None:
            return None
        if self.crossed_t is not None:
            return Lap(self.crossed_t - self.start_t, self.crossed_distance_m, 0.0)
        if self._last is None or self._last[3] < MIN_EXTRAPOLATION_SPEED_M_S:
            return None
        rest_m = max(0.0, self._finish_target_m - self.distance_m)
        return Lap(self._last[0] + rest_m / self._last[3] - self.start_t, self._finish_target_m, rest_m)


@dataclass(frozen=True)
class Lap:
    """A lap as the robot estimates it."""

    time_s: float  # from the run's first cycle to the finish-line crossing
    distance_m: float  # odometry path length to the crossing
    extrapolated_m: float  # of that, the part after the run's last cycle (at its speed)

    @property
    def avg_speed_m_s(self) -> float | None:
        return self.distance_m / self.time_s if self.time_s > 0 else None


def _between(d0: float, d1: float, t0: float, t1: float, t: float) -> float:
    """The path length at time t, linear between (t0, d0) and (t1, d1) and held within them."""
    if t1 <= t0:
        return d1
    return d0 + (d1 - d0) * min(1.0, max(0.0, (t - t0) / (t1 - t0)))


def _get(detection, index: int, name: str):
    return detection[index] if isinstance(detection, tuple | list) else getattr(detection, name)
