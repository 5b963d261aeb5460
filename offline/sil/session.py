"""Software in the loop: the unchanged onboard daemon races the simulated track.

The robot's own classes run as on the robot: the Daemon with its safety machine and field log, the
MarkerDetector, the policy runtime and the KobukiDriver on a real serial device. What they talk to:

- the Kobuki emulator (kobuki/emulator/) in stepped mode on a pseudo-terminal, whose integrated wheel
  motion is the robot's TRUE pose (metres; track units = metres / UNIT_LENGTH_M), kept by the
  :class:`~offline.sil.world.World` (offline/sil/world.py);
- :class:`~offline.sil.camera.SimCamera`, a FrameSource whose ``latest()`` is the frame of the newest
  30 fps tick at or before the virtual now, rendered lazily from the true pose at that tick;
- :class:`~onboard.clocks.VirtualClock`, the daemon's clock: ``sleep_until(t)`` advances the world to
  ``t`` instead of waiting (or, with ``realtime``, also waits for the wall clock), so a lap runs many
  times faster than real time and, cycle for cycle, the same every time;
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

from offline.sil.camera import CAMERA_INTRINSICS, SimCamera
from offline.sil.world import SAME_INSTANT_S, Crash, World
from offline.world.conditions import conditions as named_conditions
from onboard.clocks import VirtualClock
from onboard.config import from_dict
from onboard.daemon.speeds import episode_cycles
from onboard.errors import ConfigError

OPEN_PUMP_STEP_S = 0.02  # virtual seconds per emulator step while the driver opens the port
OPEN_PUMP_WAIT_S = 0.001  # wall seconds between those steps
SHIPPED_POLICY = Path("models") / "td3.onnx"  # the policy `racer demo` drives by default
SHIPPED_RACE_POLICY = Path("models") / "td3_race.onnx"  # and `racer demo --race`
# The worlds a run can race in: the fast renderer and the emulator's exact arcs, or MuJoCo's physics
# and offscreen camera (offline/mujoco/).
WORLDS = ("fast", "mujoco")


def shipped_policy(name: Path = SHIPPED_POLICY) -> Path | None:
    """models/td3.onnx (or ``name``) of the checkout this package runs from, or of the working directory."""
    for root in (Path(__file__).resolve().parents[2], Path.cwd()):
        if (root / name).is_file():
            return root / name
    return None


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
    lap_time_s: float | None = None  # true: first cycle to the true pose crossing the finish line
    lap_distance_m: float | None = None  # true path length to that crossing
    lap_time_estimate_s: float | None = None  # the field log's (onboard/daemon/laps.py, racer report)
    avg_speed_estimate_m_s: float | None = None  # the field log's: odometry to the crossing / its time

    @property
    def avg_speed_m_s(self) -> float | None:
        """True average speed over the lap: true path length / true lap time."""
        if self.lap_time_s is None or self.lap_distance_m is None or self.lap_time_s <= 0:
            return None
        return self.lap_distance_m / self.lap_time_s

    @property
    def lap_time_error_s(self) -> float | None:
        """The field log's lap time minus the true one."""
        if self.lap_time_s is None or self.lap_time_estimate_s is None:
            return None
        return self.lap_time_estimate_s - self.lap_time_s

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
            "lap_time_s": _rounded(self.lap_time_s, 3), "avg_speed_m_s": _rounded(self.avg_speed_m_s, 4),
            "lap_time_estimate_s": _rounded(self.lap_time_estimate_s, 3),
            "avg_speed_estimate_m_s": _rounded(self.avg_speed_estimate_m_s, 4),
            "lap_time_error_s": _rounded(self.lap_time_error_s, 3),
        }


def _rounded(value: float | None, digits: int) -> float | None:
    return None if value is None else round(value, digits)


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
        world_kind: str = "fast",
        conditions: str = "ideal",
        conditions_seed: int = 0,
        finish: str = "seen",
    ):
        from offline.world.track import build_track

        if camera not in CAMERA_INTRINSICS:
            raise ConfigError(f"unknown sim camera {camera!r}: use one of {', '.join(CAMERA_INTRINSICS)}")
        if world_kind not in WORLDS:
            raise ConfigError(f"unknown world {world_kind!r}: use one of {', '.join(WORLDS)}")
        self.world_kind = world_kind
        self.finish = finish  # the daemon's run.finish and the world's crash rule: "seen" or "line"
        self.policy_source = str(policy)
        self.spec, self.start = spec, start.upper()
        self.label = label or spec
        self.log_dir = Path(log_dir)
        self.realtime = realtime
        self.intrinsics = CAMERA_INTRINSICS[camera]
        self.max_cycles = max_cycles or episode_cycles(speed_scale)  # the simulator's truncation
        self.effects = effects or {}
        self.track = build_track(spec, noise=noise, seed=seed)
        # The run's world conditions (offline/world/conditions.py): one draw, seeded. The driver always
        # limits acceleration, as on the robot, whatever the conditions.
        self.conditions = named_conditions(conditions).draw(np.random.default_rng(conditions_seed))
        self.conditions_seed = conditions_seed
        self.config = from_dict({
            "policy": {"path": self.policy_source},
            "camera": {"uri": "sim"},
            "drive": {"speed_scale": speed_scale},
            "run": {"track": self.label, "start": self.start, "track_spec": spec,
                    "pairs": self.track.num_pairs, "finish": finish, "autostart": True, "once": True,
                    "max_cycles": self.max_cycles},
            "log": {"dir": str(self.log_dir)},
        }, source="sil")
        self.t_start = 0.0  # virtual time of the daemon's first cycle
        self.emulator = self.driver = self.daemon = self.renderer = None

    def __enter__(self) -> SilSession:
        from kobuki.driver import KobukiDriver
        from kobuki.emulator import KobukiEmulator
        from onboard.control.policy import load_policy
        from onboard.daemon.loop import Daemon
        from onboard.perception.detect import build_detector

        policy = load_policy(self.policy_source)
        unit = policy.contract.unit_length_m
        self.clock = VirtualClock(realtime=self.realtime)
        # A stable link to the pty, as udev's /dev/kobuki: it survives the cable being pulled.
        self._link_dir = tempfile.TemporaryDirectory(prefix="racer-sil-")
        motion = None
        if self.world_kind == "mujoco":  # the physics moves the emulator's base; the camera is MuJoCo's
            from offline.mujoco import mujoco_world

            motion, self.renderer = mujoco_world(self.track, self.intrinsics, unit)
        link = os.path.join(self._link_dir.name, "kobuki")
        self.emulator = KobukiEmulator(stepped=True, link=link, motion=motion).start()
        try:
            self.world = World(self.track, self.emulator, self.clock, start=self.start, unit_length_m=unit,
                               latency_s=self.conditions.latency_s, finish=self.finish)
            self.camera = SimCamera(self.world, self.intrinsics, renderer=self.renderer,
                                    conditions=self.conditions, seed=self.conditions_seed, **self.effects)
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
        log_path = result.log_paths[-1] if result.log_paths else None
        return SilResult(
            label=self.label, spec=self.spec, start=self.start, log_path=log_path, stop_reason=reason,
            crash=self.world.crash, progress=1.0 if finished else self.world.progress(),
            cycles=result.cycles, virtual_s=self.clock.now() - self.t_start, wall_s=wall_s,
            path=path, track=self.track, handover_timeouts=self.world.handover_timeouts,
            **self._lap(log_path),
        )

    def _lap(self, log_path: Path | None) -> dict:
        """The true lap (the world's finish-line crossing) and the field log's estimate of it."""
        from offline.tools.report import summarise
        from onboard.daemon.fieldlog import read_log

        world = self.world
        lap: dict = {}
        if world.finish_t is not None:
            lap["lap_time_s"] = float(world.finish_t - self.t_start)
            lap["lap_distance_m"] = float(world.distance_units * world.unit_length_m)
        if log_path is not None:
            estimate = summarise(read_log(log_path))
            lap["lap_time_estimate_s"] = estimate.lap_time_s
            lap["avg_speed_estimate_m_s"] = estimate.avg_speed_m_s
        return lap

    def close(self) -> None:
        if self.driver is not None:
            self.driver.close()
        if self.emulator is not None:
            self.emulator.close()
            self._link_dir.cleanup()
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None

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
    line = (f"{result.label} from {result.start}: {outcome}, {100 * result.progress:.0f} % of the pairs, "
            f"{result.cycles} cycles, {result.virtual_s:.1f} s in {result.wall_s:.1f} s wall "
            f"({result.speedup:.0f}x)")
    if result.lap_time_s is not None:
        line += f"; lap {result.lap_time_s:.2f} s at {result.avg_speed_m_s:.3f} m/s"
    if result.lap_time_estimate_s is not None:
        line += f" (field log: {result.lap_time_estimate_s:.2f} s at {result.avg_speed_estimate_m_s:.3f} m/s)"
    return line
