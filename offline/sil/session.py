"""Software in the loop: the unchanged onboard daemon races the simulated track.

The robot's own classes run as on the robot: the Daemon with its safety machine and field log, the
MarkerDetector, the policy runtime and the KobukiDriver on a real serial device. What they talk to is
the world of this module:

- the Kobuki emulator (kobuki/emulator.py) in stepped mode on a pseudo-terminal, whose integrated wheel
  motion is the robot's TRUE pose (metres; track units = metres / UNIT_LENGTH_M);
- :class:`SimCamera`, a FrameSource whose ``latest()`` is the frame of the newest 30 fps tick at or
  before the virtual now, rendered lazily by offline/world/render.py from the true pose at that tick;
- :class:`VirtualClock`, the daemon's clock: ``sleep_until(t)`` advances the world to ``t`` instead of
  waiting (or, with ``realtime``, also waits for the wall clock), so a lap runs many times faster than
  real time and, cycle for cycle, the same every time;
- the simulator's world window and crash rule: the robot meets only the stretch of track the
  simulator would show it, and when the true distance from the robot to one of those markers is <=
  CRASH_DISTANCE_UNITS, the world presses the emulator's bumper, the daemon stops on its own bumper
  logic, and the run counts as crashed.

Determinism across the serial line. The driver has real-time threads (a reader, a keepalive); the
world hands over at two points so that nothing depends on thread timing:

1. before integrating, the emulator must have read the command the daemon just sent: the world lets
   the emulator read the pty (a zero-length step) until its commanded (speed, radius) is the driver's
   last command;
2. after the emulator wrote the feedback due in a step, the driver must have parsed it before the
   daemon's next cycle reads it: the world waits until the driver's newest basic sensor record is
   the emulator's newest packet.

Both waits are bounded (a corrupted packet simply times out; a pulled link skips them), and the driver
runs on the virtual clock, so its link and command timeouts count virtual seconds.

:class:`SilSession` wires one run together (``racer sil`` and ``racer demo`` use :func:`run_once`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kobuki.emulator import FEEDBACK_PERIOD_S as EMULATOR_FEEDBACK_PERIOD_S
from onboard import contract as C
from onboard.camera import D435_640X480, Frame, FrameSource, Intrinsics
from onboard.config import from_dict
from onboard.errors import ConfigError

CAMERA_FPS = 30.0  # the D435 colour stream
# Wall-clock bound of the two hand-overs with the driver's threads (see the module docstring). It is
# only reached when a fault keeps bytes from arriving (a corrupted last packet); normally a hand-over
# takes microseconds, but on a loaded machine the driver's thread may wait long for a core, and giving
# up early would make the driver see a stale link.
HANDOVER_TIMEOUT_S = 1.0
HANDOVER_POLL_S = 0.0002
# Virtual times closer than this are the same instant: cycle times add up periods in floating point.
SAME_INSTANT_S = 1e-9


# --- the clock --------------------------------------------------------------------------------------
class VirtualClock:
    """Virtual seconds; ``sleep_until(t)`` advances ``world`` to ``t``.

    ``realtime`` paces virtual time to the wall clock (a lap then takes as long as on the robot).
    ``now()`` is safe to call from other threads (the driver's): it reads one float.
    """

    def __init__(self, world: World | None = None, *, start_s: float = 0.0, realtime: bool = False):
        self.world = world
        self.realtime = realtime
        self._now = float(start_s)
        self._wall_origin: tuple[float, float] | None = None  # (virtual, wall) when pacing began

    def now(self) -> float:
        return self._now

    def sleep_until(self, t: float) -> None:
        if float(t) <= self._now:
            return
        if self.world is None:
            self.advance(t)
        else:
            self.world.advance_to(t)  # steps the world and calls advance() along the way

    def sleep(self, seconds: float) -> None:
        self.sleep_until(self._now + seconds)

    def advance(self, t: float) -> None:
        """Move the reading forward to ``t`` (with ``realtime``, not before the wall clock is there)."""
        t = float(t)
        if t <= self._now:
            return
        if self.realtime:
            if self._wall_origin is None:
                self._wall_origin = (self._now, time.monotonic())
            virtual0, wall0 = self._wall_origin
            delay = wall0 + (t - virtual0) - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        self._now = t


# --- the world --------------------------------------------------------------------------------------
BUMPER_CENTRE = 0x02  # Kobuki basic sensor data bumper bits: 0x01 right, 0x02 centre, 0x04 left
_FOLLOW_WINDOW = np.arange(-2, 6)  # centre-line pieces searched around the robot's last one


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

    Like the simulator (offline/world/sim.py), the robot only meets the stretch of track from WORLD_BEHIND
    units behind to the camera's range + WORLD_AHEAD ahead of its arc length: on a closed track (the
    ovals) the lap's last pairs and the finish marker lie over the start and must not be seen, or
    touched, before the end of the lap.
    """

    def __init__(self, track, emulator, clock: VirtualClock, *, start: str = "C",
                 unit_length_m: float = C.UNIT_LENGTH_M, camera_range_units: float | None = None):
        from offline.world.sim import WORLD_AHEAD, WORLD_BEHIND, CameraModel
        from offline.world.track import CENTERLINE_STEP

        if camera_range_units is None:  # the simulated camera's depth range (the paper's Gazebo clip)
            camera_range_units = CameraModel().max_range

        self.track = track
        self.emulator = emulator
        self.clock = clock
        clock.world = self
        self.unit_length_m = unit_length_m
        self.driver = None
        self.crash: Crash | None = None
        self.on_advance: Callable[[World], None] | None = None  # called at the end of every advance
        self._events: list[tuple[float, int, Callable[[], None]]] = []
        self.handover_timeouts = 0  # hand-overs that waited in vain (faults on the line)
        # Arc length of every marker along the centre line (finish: the track's end), for the window.
        self._marker_s = np.append(np.repeat(track.pair_s, 2), track.length)
        # The simulator's reach, measured from the robot's centre-line vertex (hence one vertex step).
        self._behind, self._ahead = WORLD_BEHIND, CENTERLINE_STEP + camera_range_units + WORLD_AHEAD
        self._line_a = track.centerline[:-1]
        self._line_ab = np.diff(track.centerline, axis=0)
        self._line_len2 = np.maximum(np.einsum("ij,ij->i", self._line_ab, self._line_ab), 1e-18)
        self._vertex = 0
        self.s = 0.0  # the robot's arc length along the centre line, units
        x, y, yaw = track.start_pose(start)
        emulator.set_pose(x * unit_length_m, y * unit_length_m, yaw)
        self.camera_tick = math.floor((clock.now() + SAME_INSTANT_S) * CAMERA_FPS)  # newest tick
        self.tick_pose = self.pose_units()  # the true pose at that tick
        self.path: list[tuple[float, float, float, float]] = []  # (t, x, y, yaw) per advance, units
        self._observe()

    # ground truth
    def pose_units(self) -> tuple[float, float, float]:
        """The robot's true pose (x, y, yaw) now: world track units and rad."""
        x_m, y_m, yaw = self.emulator.pose
        return x_m / self.unit_length_m, y_m / self.unit_length_m, yaw

    def progress(self) -> float:
        """Fraction of the track's pair midpoints passed (0..1), from the arc length as the simulator."""
        return float(self.track.progress_at(self.s))

    def window(self) -> slice:
        """The markers that exist for the robot now (indices into the track's marker arrays)."""
        vertex_s = float(self.track.centerline_s[self._vertex])
        lo = np.searchsorted(self._marker_s, vertex_s - self._behind, side="left")
        hi = np.searchsorted(self._marker_s, vertex_s + self._ahead, side="right")
        return slice(int(lo), int(hi))

    def schedule(self, t: float, action: Callable[[], None]) -> None:
        """Run ``action`` when virtual time reaches ``t`` (s), e.g. a fault of a drill."""
        self._events.append((float(t), len(self._events), action))
        self._events.sort(key=lambda e: e[:2])

    # stepping
    def advance_to(self, t: float) -> None:
        self._deliver_commands()
        # The newest camera tick at or before t; a cycle time a rounding error short of a tick is that
        # tick (the daemon adds up periods).
        tick = math.floor((t + SAME_INSTANT_S) * CAMERA_FPS)
        tick_t = tick / CAMERA_FPS
        while self.clock.now() < t:
            stop = t
            if self._events and self._events[0][0] < t - SAME_INSTANT_S:
                stop = self._events[0][0]
            if tick > self.camera_tick and self.clock.now() < tick_t < stop - SAME_INSTANT_S:
                stop = tick_t
            if self.clock.realtime:  # paced: feedback streams packet by packet, as from the base
                stop = min(stop, self.clock.now() + EMULATOR_FEEDBACK_PERIOD_S)
            # The clock first: feedback emitted in this step is received at its end, so the newest
            # packet's receive time (the driver's link check) is the same in every run.
            dt = max(0.0, stop - self.clock.now())
            self.clock.advance(stop)
            self.emulator.step(dt)
            if tick > self.camera_tick and stop >= tick_t - SAME_INSTANT_S:
                self.camera_tick, self.tick_pose = tick, self.pose_units()
            while self._events and self._events[0][0] <= stop + SAME_INSTANT_S:
                self._events.pop(0)[2]()
                self._deliver_commands()
        self._observe()
        self._await_feedback()

    def _observe(self) -> None:
        """At the end of an advance: the path, the arc length, the crash rule, the progress callback."""
        pose = self.pose_units()
        self.path.append((self.clock.now(), *pose))
        self._follow_centerline(pose)
        if self.crash is None:
            self._check_crash(pose)
        if self.on_advance is not None:
            self.on_advance(self)

    def _follow_centerline(self, pose) -> None:
        """The nearest centre-line piece, searched near the last one (as offline/world/sim.py does)."""
        pieces = np.clip(self._vertex + _FOLLOW_WINDOW, 0, len(self._line_a) - 1)
        a, ab, len2 = self._line_a[pieces], self._line_ab[pieces], self._line_len2[pieces]
        rel = np.asarray(pose[:2]) - a
        t = np.clip(np.einsum("ij,ij->i", rel, ab) / len2, 0.0, 1.0)
        d2 = np.sum((rel - t[:, None] * ab) ** 2, axis=1)
        best = int(np.argmin(d2))
        self._vertex = int(pieces[best])
        self.s = float(self.track.centerline_s[self._vertex] + t[best] * math.sqrt(len2[best]))

    def _check_crash(self, pose) -> None:
        """The simulator's rule: true distance <= CRASH_DISTANCE_UNITS to any existing marker."""
        window = self.window()
        distance = np.hypot(*(self.track.marker_xy[window] - np.asarray(pose[:2])).T)
        if distance.size == 0:
            return
        nearest = int(np.argmin(distance))
        if distance[nearest] <= C.CRASH_DISTANCE_UNITS:
            marker = int(self.track.marker_ids[window][nearest])
            self.crash = Crash(self.clock.now(), marker, float(distance[nearest]))
            self.emulator.set_bumper(BUMPER_CENTRE)

    # hand-overs with the driver's threads
    def _linked(self) -> bool:
        """Both ends hold the line (no hand-over while the cable is pulled or the driver reconnects)."""
        return self.driver is not None and self.driver.connected and self.emulator.connected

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


# --- the camera -------------------------------------------------------------------------------------
class SimCamera(FrameSource):
    """The ``sim`` camera: the frame of the newest 30 fps tick at or before the virtual now.

    Frames are rendered lazily, only when read, by offline/world/render.py from the true pose the world
    recorded at that tick, with the markers that exist for the robot then (World.window); their
    timestamps are the tick times on the virtual clock. Faults for the drills: ``covered`` (a hand over
    the lens: a dark frame without markers) and ``frozen`` (the source keeps handing out the last
    frame it had, with its old timestamp, as a hung camera driver does). A frame's BGR image is its grey
    render seen as three channels of one plane (a read-only view, no copy), which the detector reads
    without a colour conversion.
    """

    def __init__(self, world: World, intrinsics: Intrinsics, **effects):
        from offline.world.render import MarkerRenderer, Markers

        self.world = world
        self.intrinsics = intrinsics
        self.effects = effects  # keyword arguments of MarkerRenderer.render (blur, noise, ...)
        self._all = Markers.of_track(world.track)
        self._renderer = MarkerRenderer(self._all, intrinsics)
        self._window: slice | None = None
        self.covered = False
        self.frozen = False
        self._frame: Frame | None = None
        self.rendered = 0  # frames rendered so far (the daemon reads one per cycle)

    def latest(self) -> Frame | None:
        tick = self.world.camera_tick
        if self.frozen or (self._frame is not None and self._frame.seq == tick):
            return self._frame
        if self.covered:
            grey = np.full((self.intrinsics.height, self.intrinsics.width), 20, dtype=np.uint8)
        else:
            self._use_window(self.world.window())
            grey = self._renderer.render_grey(self.world.tick_pose, **self.effects)
        self.rendered += 1
        self._frame = Frame(np.broadcast_to(grey[:, :, None], (*grey.shape, 3)), tick / CAMERA_FPS, tick)
        return self._frame

    def _use_window(self, window: slice) -> None:
        if window != self._window:
            from offline.world.render import Markers

            m = self._all
            subset = Markers(m.ids[window], m.xy[window], m.normal_yaw[window], m.height[window])
            self._renderer.markers = subset
            self._window = window

    @property
    def lost(self) -> bool:
        return False
# --- one run ----------------------------------------------------------------------------------------
# The sim camera's intrinsics: the robot's D435 colour stream, or the simulator's "paper" camera (the
# stock 60 degree Gazebo camera the paper trained with), to compare SIL with `racer evaluate --camera`.
_PAPER_FOCAL_PX = 320 / math.tan(math.radians(30))  # 60 degrees over 640 px
CAMERAS = {
    "d435": D435_640X480,
    "paper": Intrinsics.pinhole(640, 480, fx=_PAPER_FOCAL_PX, fy=_PAPER_FOCAL_PX, cx=320, cy=240),
}
OPEN_PUMP_STEP_S = 0.02  # virtual seconds per emulator step while the driver opens the port
OPEN_PUMP_WAIT_S = 0.001  # wall seconds between those steps


@dataclass
class SilResult:
    """What one run did, from the world's side (the field log holds the daemon's side)."""

    label: str
    spec: str
    start: str
    log_path: Path | None
    stop_reason: str | None  # the daemon's
    crash: Crash | None  # the world's crash rule fired
    progress: float  # fraction of pair midpoints the true pose passed, 0..1 (1 on a finish)
    cycles: int
    virtual_s: float  # from the daemon's first cycle to the end of the run
    wall_s: float
    path: np.ndarray  # (T, 4) t, x, y, yaw at every control cycle from the first, track units
    track: object = None  # the offline.world.track.Track raced (with its noise)
    handover_timeouts: int = 0

    @property
    def finished(self) -> bool:
        return self.stop_reason == "finish"

    @property
    def speedup(self) -> float:
        return self.virtual_s / self.wall_s if self.wall_s > 0 else math.inf

    def summary(self) -> dict:
        return {
            "track": self.label, "spec": self.spec, "start": self.start,
            "log": str(self.log_path) if self.log_path else None, "stop_reason": self.stop_reason,
            "finished": self.finished, "crashed": self.crash is not None,
            "crash": None if self.crash is None else dataclasses.asdict(self.crash),
            "progress": round(self.progress, 4), "cycles": self.cycles,
            "virtual_s": round(self.virtual_s, 3), "wall_s": round(self.wall_s, 3),
            "speedup": round(self.speedup, 1), "handover_timeouts": self.handover_timeouts,
        }


class SilSession:
    """One run's world, wired up: emulator on a pty, the real driver, the sim camera, the daemon.

    A context manager: entering starts the emulator (stepped), opens the KobukiDriver on its pty and
    builds the Daemon (autostart, one run); :meth:`run` runs it until the run ends. In between, a drill
    may schedule faults with :meth:`at` or reach the parts (``world``, ``camera``, ``emulator``,
    ``driver``, ``daemon``).
    """

    def __init__(
        self,
        policy: str,
        spec: str,
        start: str = "C",
        *,
        log_dir: str | Path,
        label: str | None = None,
        noise: bool = False,
        seed: int | None = None,
        realtime: bool = False,
        camera: str = "d435",
        max_cycles: int | None = None,
        effects: dict | None = None,
        speed_scale: float = 1.0,
    ):
        from offline.world.track import build_track

        if camera not in CAMERAS:
            raise ConfigError(f"unknown sim camera {camera!r}: use one of {', '.join(CAMERAS)}")
        self.policy_source = str(policy)
        self.spec, self.start = spec, start.upper()
        self.label = label or spec
        self.log_dir = Path(log_dir)
        self.realtime = realtime
        self.intrinsics = CAMERAS[camera]
        self.max_cycles = max_cycles or C.MAX_EPISODE_STEPS
        self.effects = effects or {}
        self.track = build_track(spec, noise=noise, seed=seed)
        self.config = from_dict({
            "policy": {"path": self.policy_source},
            "camera": {"uri": "sim"},
            "drive": {"speed_scale": speed_scale},
            "run": {"track": self.label, "start": self.start, "track_spec": spec,
                    "pairs": self.track.num_pairs, "autostart": True, "once": True,
                    "max_cycles": self.max_cycles},
            "log": {"dir": str(self.log_dir)},
        }, source="sil")
        self.t_start = 0.0  # virtual time of the daemon's first cycle
        self.emulator = self.driver = self.daemon = None

    def __enter__(self) -> SilSession:
        from kobuki.driver import KobukiDriver
        from kobuki.emulator import KobukiEmulator
        from onboard.cli.onboard import build_detector
        from onboard.control.policy import load_policy
        from onboard.daemon.loop import Daemon

        policy = load_policy(self.policy_source)
        unit = policy.contract.unit_length_m
        self.clock = VirtualClock(realtime=self.realtime)
        # A stable link to the pty, as udev's /dev/kobuki: it survives the cable being pulled.
        self._link_dir = tempfile.TemporaryDirectory(prefix="racer-sil-")
        self.emulator = KobukiEmulator(stepped=True, link=os.path.join(self._link_dir.name, "kobuki")).start()
        try:
            self.world = World(self.track, self.emulator, self.clock, start=self.start, unit_length_m=unit)
            self.camera = SimCamera(self.world, self.intrinsics, **self.effects)
            self.driver = KobukiDriver(self.emulator.path, clock=self.clock.now)
            self._open_driver()
            self.world.driver = self.driver
            # Start on a whole second: the camera ticks (1/30 s), the feedback (1/50 s) and the control
            # cycles (1/5 s) then line up the same way in every run, however long opening took.
            self.clock.sleep_until(math.floor(self.clock.now()) + 1.0)
            self.t_start = self.clock.now()
            # Exactly as `racer onboard` builds it: the printed marker size follows the track unit, and
            # ids beyond the track's last (run.pairs above) are dropped as misreads.
            detector = build_detector(self.config, self.intrinsics, unit)
            self.daemon = Daemon(self.config, camera=self.camera, detector=detector, policy=policy,
                                 driver=self.driver, clock=self.clock, log_dir=self.log_dir)
        except BaseException:
            self.close()
            raise
        return self

    def _open_driver(self) -> None:
        """driver.open() waits for the base's answer, which a stepped emulator gives only when stepped:
        step it from another thread meanwhile (the robot stands still; the world is not handed over)."""
        opened = threading.Event()

        def pump():
            while not opened.is_set():
                self.world.advance_to(self.clock.now() + OPEN_PUMP_STEP_S)
                time.sleep(OPEN_PUMP_WAIT_S)

        thread = threading.Thread(target=pump, name="sil-open", daemon=True)
        thread.start()
        try:
            self.driver.open()
        finally:
            opened.set()
            thread.join()

    def at(self, seconds: float, action: Callable[[], None]) -> None:
        """Run ``action`` ``seconds`` of virtual time after the daemon's first cycle."""
        self.world.schedule(self.t_start + seconds, action)

    def cycle_time(self, n: int) -> float:
        """Seconds after the daemon's first cycle at which its cycle ``n`` (1, 2, ...) runs."""
        return (n - 1) / self.daemon.policy.contract.control_rate_hz

    def settle(self, until: Callable[[], bool], *, timeout_s: float = 5.0) -> bool:
        """After the daemon's run: keep the world going (feedback flowing, commands obeyed) until
        ``until()`` holds or ``timeout_s`` of wall time passed, giving the driver's threads, which
        wait on wall time (e.g. to reconnect), time to act. Returns ``until()``."""
        deadline = time.monotonic() + timeout_s
        while not until() and time.monotonic() < deadline:
            self.clock.sleep_until(self.clock.now() + OPEN_PUMP_STEP_S)
            time.sleep(OPEN_PUMP_WAIT_S)
        return until()

    def run(self) -> SilResult:
        wall0 = time.perf_counter()
        result = self.daemon.run()
        wall_s = time.perf_counter() - wall0
        reason = result.stop_reasons[-1] if result.stop_reasons else None
        finished = reason == "finish"
        path = np.array([p for p in self.world.path if p[0] >= self.t_start - SAME_INSTANT_S])
        return SilResult(
            label=self.label, spec=self.spec, start=self.start,
            log_path=result.log_paths[-1] if result.log_paths else None, stop_reason=reason,
            crash=self.world.crash, progress=1.0 if finished else self.world.progress(),
            cycles=result.cycles, virtual_s=self.clock.now() - self.t_start, wall_s=wall_s,
            path=path, track=self.track, handover_timeouts=self.world.handover_timeouts,
        )

    def close(self) -> None:
        if self.driver is not None:
            self.driver.close()
        if self.emulator is not None:
            self.emulator.close()
            self._link_dir.cleanup()

    def __exit__(self, *exc) -> None:
        self.close()


def run_once(policy: str, spec: str, start: str = "C", *, log_dir, progress: bool = False,
             **options) -> SilResult:
    """One SIL run (see :class:`SilSession` for the options), with a progress bar when asked."""
    with SilSession(policy, spec, start, log_dir=log_dir, **options) as session:
        if not progress:
            return session.run()
        from tqdm import tqdm

        track = session.track
        with tqdm(total=track.num_pairs, desc=f"{session.label} {session.start}", unit="pair",
                  file=sys.stderr, leave=False) as bar:
            def show(world: World) -> None:
                passed = round(world.progress() * track.num_pairs)
                if passed != bar.n:
                    bar.update(passed - bar.n)

            session.world.on_advance = show
            return session.run()


def describe(result: SilResult) -> str:
    """One line per run: outcome, progress, cycles, virtual and wall time."""
    outcome = "finished" if result.finished else f"stopped: {result.stop_reason}"
    if result.crash is not None:
        outcome += f" (crashed into marker {result.crash.marker_id})"
    return (f"{result.label} from {result.start}: {outcome}, {100 * result.progress:.0f} % of the pairs, "
            f"{result.cycles} cycles, {result.virtual_s:.1f} s in {result.wall_s:.1f} s wall "
            f"({result.speedup:.0f}x)")
