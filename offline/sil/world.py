"""The world of software in the loop: the robot's true pose from the Kobuki emulator, the virtual
clock that advances it, and the simulator's centre-line following, world window and crash rule
(offline/world/centerline.py, offline/world/rules.py) applied to it.

How the world keeps the serial line deterministic is told in offline/sil/session.py's docstring.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from kobuki.emulator import FEEDBACK_PERIOD_S as EMULATOR_FEEDBACK_PERIOD_S
from offline.world.camera import CameraModel
from offline.world.centerline import near_pieces, pairs_passed, project
from offline.world.rules import check_finish_rule, crash_rule, finish_crossing, finish_line, world_window
from onboard import contract as C
from onboard.clocks import VirtualClock

CAMERA_FPS = 30.0  # the D435 colour stream
# Wall-clock bound of the two hand-overs with the driver's threads (see the module docstring). It is
# only reached when a fault keeps bytes from arriving (a corrupted last packet); normally a hand-over
# takes microseconds, but on a loaded machine the driver's thread may wait long for a core, and giving
# up early would make the driver see a stale link.
HANDOVER_TIMEOUT_S = 1.0
HANDOVER_POLL_S = 0.0002
# Virtual times closer than this are the same instant: cycle times add up periods in floating point.
SAME_INSTANT_S = 1e-9


# --- the world --------------------------------------------------------------------------------------
BUMPER_CENTRE = 0x02  # Kobuki basic sensor data bumper bits: 0x01 right, 0x02 centre, 0x04 left
# Centre-line pieces searched around the robot's last one: wider than the simulator's, as a control
# cycle covers more than one simulator step at a speed scale above 1.
PIECE_SEARCH = np.arange(-2, 6)


@dataclass(frozen=True)
class Crash:
    """The robot touched a marker: when (virtual s), which marker, how close (units)."""

    t: float
    marker_id: int
    distance_units: float


class World:
    """The simulated track and the emulated base, stepped together on the virtual clock.

    ``advance_to(t)`` integrates the emulator up to ``t``, stopping on the way only where something
    happens: at the newest camera tick at or before ``t`` (the true pose there is what
    :class:`SimCamera` renders; the daemon reads at cycle times, which are ticks) and at the events
    scheduled for a drill. At ``t`` it records the true pose (the path), follows the robot's arc length
    along the centre line and applies the crash rule, once per control cycle as the simulator does
    once per step. At both ends it hands over with the driver (module docstring); ``driver`` is None
    until the driver is open.

    As in the simulator, the robot only meets the markers that exist for it (offline/world/rules.py
    world_window): on a closed track (the ovals) the lap's last pairs and the finish marker lie over
    the start and must not be seen, or touched, before the end of the lap; where the track folds back
    into view, the markers of the other part are there.
    """

    def __init__(self, track, emulator, clock: VirtualClock, *, start: str = "C",
                 unit_length_m: float = C.UNIT_LENGTH_M, camera_range_units: float | None = None,
                 latency_s: float = 0.0, finish: str = "seen"):
        if camera_range_units is None:  # the simulated camera's depth range (the paper's Gazebo clip)
            camera_range_units = CameraModel().max_range

        self.track = track
        self.emulator = emulator
        self.clock = clock
        clock.world = self
        self.unit_length_m = unit_length_m
        # Capture (mid-exposure) to command landing: a tick's frame shows the pose latency_s before it.
        self.latency_s = float(latency_s)
        self.driver = None
        self.crash: Crash | None = None
        self.on_advance: Callable[[World], None] | None = None  # called at the end of every advance
        self._events: list[tuple[float, int, Callable[[], None]]] = []
        self._drill = False  # events were scheduled: every packet is handed over (its faults may need it)
        self.handover_timeouts = 0  # hand-overs that waited in vain (faults on the line)
        self._window = world_window(track, camera_range_units)
        self._vertex = 0  # the robot's centre-line piece
        self.s = 0.0  # the robot's arc length along the centre line, units
        x, y, yaw = track.start_pose(start)
        emulator.set_pose(x * unit_length_m, y * unit_length_m, yaw)
        self.camera_tick = math.floor((clock.now() + SAME_INSTANT_S) * CAMERA_FPS)  # newest tick
        self.tick_pose = self.pose_units()  # the true pose at that tick's capture (latency_s before it)
        self.tick_velocity = emulator.velocity  # the base's (v m/s, w rad/s) then
        self.path: list[tuple[float, float, float, float]] = []  # (t, x, y, yaw) per advance, units
        # The finish line (offline/world/rules.py, the simulator's): under "line" the finish marker is no
        # obstacle. Its true crossing is timed under either rule (none when the run stops before it).
        self.finish = check_finish_rule(finish)
        self._line = finish_line(track)
        self.finish_t: float | None = None  # virtual time the true pose crossed the finish line
        self.distance_units = 0.0  # true path length driven, up to the crossing once crossed
        self._observe()

    # ground truth
    def pose_units(self) -> tuple[float, float, float]:
        """The robot's true pose (x, y, yaw) now: world track units and rad."""
        x_m, y_m, yaw = self.emulator.pose
        return x_m / self.unit_length_m, y_m / self.unit_length_m, yaw

    def progress(self) -> float:
        """Fraction of the track's pair midpoints passed (0..1), from the arc length as the simulator."""
        track = self.track
        passed = pairs_passed(track.passed_at_piece, track.next_pair_s, self._vertex, self.s)
        return float(passed / track.num_pairs)

    def window(self) -> np.ndarray:
        """The markers that exist for the robot now (indices into the track's marker arrays)."""
        return self._window.markers(self._vertex)

    def schedule(self, t: float, action: Callable[[], None]) -> None:
        """Run ``action`` when virtual time reaches ``t`` (s), e.g. a fault of a drill."""
        self._events.append((float(t), len(self._events), action))
        self._drill = True
        self._events.sort(key=lambda e: e[:2])

    # stepping
    def advance_to(self, t: float) -> None:
        self._deliver_commands()
        # The newest camera tick at or before t; a cycle time a rounding error short of a tick is that
        # tick (the daemon adds up periods).
        tick = math.floor((t + SAME_INSTANT_S) * CAMERA_FPS)
        tick_t = tick / CAMERA_FPS - self.latency_s  # when that tick's frame was captured
        if self.latency_s and tick > self.camera_tick and tick_t <= self.clock.now() + SAME_INSTANT_S:
            self._capture(tick)  # captured before this advance began: the oldest pose at hand
        while self.clock.now() < t:
            stop = t
            if self._events and self._events[0][0] < t - SAME_INSTANT_S:
                stop = self._events[0][0]
            if tick > self.camera_tick and self.clock.now() < tick_t < stop - SAME_INSTANT_S:
                stop = tick_t
            # Packet by packet, as from the base: the driver answers each packet with its acceleration
            # limiter's next command (kobuki_core's way), which the base then holds for 20 ms.
            stop = min(stop, self._next_packet_t())
            # The clock first: feedback emitted in this step is received at its end, so the newest
            # packet's receive time (the driver's link check) is the same in every run.
            dt = max(0.0, stop - self.clock.now())
            hold = stop < t - SAME_INSTANT_S and self._answers_steady(t)
            self.clock.advance(stop)
            self.emulator.step(dt, hold=hold)
            if not hold:
                # The driver answers every packet with its acceleration limiter's next command (as
                # kobuki_core): the emulator takes that answer before the next step integrates.
                self._await_feedback()
                self._deliver_commands()
            if tick > self.camera_tick and stop >= tick_t - SAME_INSTANT_S:
                self._capture(tick)
            while self._events and self._events[0][0] <= stop + SAME_INSTANT_S:
                self._events.pop(0)[2]()
                self._deliver_commands()
        self._observe()
        self._await_feedback()

    def _capture(self, tick: int) -> None:
        """The newest camera tick is ``tick``: its frame shows the robot as it is now."""
        self.camera_tick, self.tick_pose, self.tick_velocity = tick, self.pose_units(), self.emulator.velocity

    def _next_packet_t(self) -> float:
        """The virtual time of the emulator's next feedback packet."""
        packets = math.floor((self.emulator.time_s + SAME_INSTANT_S) / EMULATOR_FEEDBACK_PERIOD_S)
        return self.clock.now() + (packets + 1) * EMULATOR_FEEDBACK_PERIOD_S - self.emulator.time_s

    def _observe(self) -> None:
        """At the end of an advance: the path, the arc length, the crash rule, the progress callback."""
        pose = self.pose_units()
        previous = self.path[-1] if self.path else None
        self.path.append((self.clock.now(), *pose))
        self._follow_centerline(pose)
        if previous is not None and self.finish_t is None:
            self._time_the_line(previous, self.path[-1])
        if self.crash is None:
            self._check_crash(pose)
        if self.on_advance is not None:
            self.on_advance(self)

    def _follow_centerline(self, pose) -> None:
        """The nearest centre-line piece, searched near the last one, and the arc length there."""
        last = self.track.pieces.shape[1] - 1
        candidates = near_pieces(PIECE_SEARCH, np.array([self._vertex]), 0, last)
        piece, s, _ = project(self.track.pieces, candidates, np.array([pose[0]]), np.array([pose[1]]))
        self._vertex, self.s = int(piece[0]), float(s[0])

    def _time_the_line(self, previous, now) -> None:
        """The path length of the step from ``previous`` to ``now`` ((t, x, y, yaw)), and the finish
        line's crossing within it (rules.finish_crossing on the straight between the two poses)."""
        before, after = np.array([previous[1:3]]), np.array([now[1:3]])
        line = self._line
        fraction = finish_crossing(before, after, np.array([self.s]), line.point[None], line.forward[None],
                                   np.array([line.half_length]), np.array([line.armed_s]))[0]
        step = math.hypot(now[1] - previous[1], now[2] - previous[2])
        if math.isnan(fraction):
            self.distance_units += step
            return
        self.distance_units += fraction * step
        self.finish_t = previous[0] + fraction * (now[0] - previous[0])

    def _check_crash(self, pose) -> None:
        """The simulator's crash rule over the markers that exist for the robot."""
        window = self.window()
        offset = self.track.marker_xy[window] - np.asarray(pose[:2])
        if len(offset) == 0:
            return
        distance2 = offset[:, 0] * offset[:, 0] + offset[:, 1] * offset[:, 1]
        ids = self.track.marker_ids[window][:, None] if self.finish == "line" else None
        nearest, nearest2, crashed = crash_rule(distance2[:, None], ids)
        if crashed[0]:
            marker = int(self.track.marker_ids[window][nearest[0]])
            self.crash = Crash(self.clock.now(), marker, math.sqrt(nearest2[0]))
            self.emulator.set_bumper(BUMPER_CENTRE)

    # hand-overs with the driver's threads
    def _linked(self) -> bool:
        """Both ends hold the line (no hand-over while the cable is pulled or the driver reconnects)."""
        return self.driver is not None and self.driver.connected and self.emulator.connected

    def _answers_steady(self, t: float) -> bool:
        """Whether the driver answers every packet up to ``t`` with the command the base holds (its
        limiter at the target, no command timeout before ``t``): the packets of the steps before ``t``
        can then be held and handed over together at ``t``, parsed as before, the base's command the same."""
        return not self._drill and self._linked() and t <= self.driver.steady_until()

    def _deliver_commands(self) -> None:
        """Let the emulator read the pty until it holds the driver's last command (bounded wait)."""
        if not self._linked():
            return
        deadline = time.monotonic() + HANDOVER_TIMEOUT_S
        while True:
            self.emulator.step(0.0)
            if tuple(self.emulator.commanded) == tuple(self.driver.last_command):
                return
            if time.monotonic() > deadline:
                self.handover_timeouts += 1
                return
            time.sleep(HANDOVER_POLL_S)

    def _await_feedback(self) -> None:
        """Wait until the driver has parsed the newest feedback packet the emulator wrote (bounded)."""
        if not self._linked():
            return
        # The emulator stamps each packet with its emulated time in ms (16 bits, wrapping).
        packets = math.floor((self.emulator.time_s + SAME_INSTANT_S) / EMULATOR_FEEDBACK_PERIOD_S)
        expected_ms = round(packets * EMULATOR_FEEDBACK_PERIOD_S * 1000) & 0xFFFF
        deadline = time.monotonic() + HANDOVER_TIMEOUT_S
        while True:
            newest = self.driver.latest("basic_sensor_data")
            if newest is not None and newest[0].timestamp_ms == expected_ms:
                return
            if time.monotonic() > deadline:
                self.handover_timeouts += 1
                return
            time.sleep(HANDOVER_POLL_S)
