"""The robot's control loop: camera -> ArUco -> state -> policy -> safety -> Kobuki, at the policy's rate.

One cycle, every period (200 ms at 5 Hz) on an absolute schedule:

1. the newest camera frame (its age counts: older than two periods is no observation);
2. ArUco detections with pose, in track units (onboard/perception/detect.py); a frame whose size differs from
   the calibration's is refused before the first run is armed and, later, is a ``frame_size`` stop;
3. the state, the marker pair, theta and the reward, with the simulator's own
   functions (onboard/perception/state.py);
4. the policy's angular velocity (onboard/control/policy.py);
5. the safety machine (onboard/daemon/safety.py) on all of the above plus the Kobuki's bumper, cliff, wheel
   drop and link, and the buttons pressed since the previous cycle (the driver latches every press);
6. the base command: ``driver.set_velocity(v, w)`` when armed and safe, else ``driver.stop()``;
7. a field-log line (onboard/daemon/fieldlog.py) while a run is on, and sd_notify status and watchdog pings.

Every stage is timed with ``time.perf_counter`` (real compute time, also under a virtual clock), and
the whole frame-to-command path also in process CPU time (what it costs without waiting for a core); the
schedule runs on the injected clock (``now()``, ``sleep_until(t)``), so the software-in-the-loop and
the tests run this very loop on virtual time. A cycle more than a period late skips the missed slots
and counts them as deadline misses instead of bursting to catch up.

Speeds. The policy was trained at ``linear_speed_units_s`` with angular velocities in rad/s. On a track
whose unit is ``unit_length_m`` metres that speed is ``linear_speed_units_s * unit_length_m`` m/s; a
deployment ``speed_scale`` (the paper had to slow the real robot for motion blur) multiplies both v and
w, so the curvature w / v and hence the driven path stay those of the policy.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import math
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from onboard import contract as C
from onboard.clocks import Clock, MonotonicClock
from onboard.config import DaemonConfig
from onboard.daemon import safety
from onboard.daemon.fieldlog import FieldLogWriter
from onboard.daemon.notify import Notifier
from onboard.errors import RacerError
from onboard.perception.detect import FrameSizeError
from onboard.perception.state import (
    build_state,
    detections_to_arrays,
    find_pair,
    finish_seen,
    nearest_distance,
    reward,
)

log = logging.getLogger("racer.daemon")

CAMERA_STARTUP_TIMEOUT_S = 5.0  # wait this long for the first frame before the loop starts
STATUS_EVERY_S = 1.0  # sd_notify STATUS rate


@dataclass(frozen=True)
class DeploymentSpeeds:
    """The speeds the robot drives at, from the policy's contract and the [drive] configuration."""

    unit_length_m: float  # one track unit on this track
    training_speed_m_s: float  # the training speed on this track: contract units/s x unit length
    scale: float  # deployment / training; w is scaled alike
    linear_speed_m_s: float  # what the base is sent

    @classmethod
    def from_contract(cls, contract, drive) -> DeploymentSpeeds:
        unit = drive.unit_length_m or contract.unit_length_m
        training = contract.linear_speed_units_s * unit
        scale = drive.linear_speed_m_s / training if drive.linear_speed_m_s else drive.speed_scale
        return cls(unit, training, scale, training * scale)

    def warnings(self, contract) -> list[str]:
        notes = []
        step_units = contract.linear_speed_units_s / contract.control_rate_hz
        if not math.isclose(self.scale, 1.0, rel_tol=1e-9):
            notes.append(
                f"deployment speed {self.linear_speed_m_s:.3f} m/s differs from the training speed "
                f"{self.training_speed_m_s:.3f} m/s (scale {self.scale:.3f}; w scaled alike, so the path "
                f"is kept but the policy sees {self.scale * step_units:.3f} units per step instead of "
                f"{step_units:.3f})"
            )
        if not math.isclose(self.unit_length_m, contract.unit_length_m, rel_tol=1e-9):
            notes.append(
                f"track unit {self.unit_length_m:.3f} m differs from the policy's "
                f"{contract.unit_length_m:.3f} m"
            )
        return notes


@dataclass
class DaemonResult:
    cycles: int = 0  # control cycles run
    deadline_misses: int = 0  # schedule slots skipped because a cycle was more than a period late
    runs: int = 0  # runs armed
    stop_reasons: list[str] = dataclasses.field(default_factory=list)  # one per run, in order
    log_paths: list[Path] = dataclasses.field(default_factory=list)  # one field log per run


@dataclass
class _Run:
    """The run in progress: its log and counters for the footer."""

    writer: FieldLogWriter
    started_t: float
    cycles: int = 0
    moving_cycles: int = 0
    no_pair_cycles: int = 0
    detections: int = 0
    deadline_misses: int = 0
    highest_pair: int = 0
    max_latency_ms: float = 0.0


def pair_index(left_id: int, right_id: int) -> int:
    """The track pair a (left odd, right even) id pair belongs to; pair k is ids (2k-1, 2k)."""
    return min((left_id + 1) // 2, right_id // 2)


def highest_pair_in_view(detections, pairs: int | None = None) -> int:
    """The highest pair k with both markers (ids 2k-1, 2k) detected, k <= ``pairs`` when known; else 0.

    The finish rule's input: both markers, and a pair of this track, so that one misread id (ArUco
    misreads distant markers now and then, e.g. as id 762) cannot pass for the end of the track.
    """
    ids = {int(d.id) for d in detections}
    complete = (right // 2 for right in ids if right > C.FINISH_ID and right % 2 == 0 and right - 1 in ids)
    return max((k for k in complete if pairs is None or k <= pairs), default=0)


class Daemon:
    """The control loop over injected parts (the robot's, or the software-in-the-loop's)."""

    def __init__(
        self,
        config: DaemonConfig,
        *,
        camera,
        detector,
        policy,
        driver,
        clock: Clock | None = None,
        log_dir: str | Path | None = None,
        notifier: Notifier | None = None,
    ):
        self.config = config
        self.camera, self.detector, self.policy, self.driver = camera, detector, policy, driver
        self.clock = clock or MonotonicClock()
        self.log_dir = Path(log_dir or config.log.dir or os.environ.get("LOGS_DIRECTORY") or "runs/field")
        self.notifier = notifier or Notifier(None)
        contract = policy.contract
        self.period_s = 1.0 / contract.control_rate_hz
        self.speeds = DeploymentSpeeds.from_contract(contract, config.drive)
        self.warnings = self.speeds.warnings(contract)
        for note in self.warnings:
            log.warning(note)
        self.limits = safety.SafetyLimits(period_s=self.period_s, track_pairs=config.run.pairs)
        if config.run.pairs is None and config.run.track_spec is not None:
            # onboard/ cannot build a track spec (offline/world/track.py): the pair count must be given.
            self.warnings.append(
                "run.track_spec without run.pairs: the finish marker counts on sight (set run.pairs on a "
                "closed track, whose finish marker is in view from the start)"
            )
            log.warning(self.warnings[-1])
        self.safety = safety.initial_state(autostart=config.run.autostart)
        self.result = DaemonResult()
        self._run: _Run | None = None
        self._stop_request: str | None = None
        self._last_status_t = -math.inf
        self._last_line: dict[str, Any] = {}
        self._frame_error: str | None = None  # the previous frame's, to log a new error once

    # --- control --------------------------------------------------------------------------------
    def request_stop(self, reason: str = "shutdown") -> None:
        """End the loop after the current cycle (safe to call from a signal handler)."""
        self._stop_request = self._stop_request or reason

    def run(self, max_cycles: int | None = None) -> DaemonResult:
        """Cycle until a stop request, ``max_cycles`` or (with run.once) the end of the first run."""
        max_cycles = max_cycles or self.config.run.max_cycles
        self._wait_for_first_frame()
        self.driver.pressed_buttons()  # presses made while the daemon was starting up do not count
        self.notifier.ready(self._status_text())
        log.info(
            "running at %.1f Hz, %.3f m/s, %s",
            1.0 / self.period_s,
            self.speeds.linear_speed_m_s,
            "autostart" if self.config.run.autostart else "waiting for button B0 to arm",
        )
        next_t = self.clock.now()
        reason = "shutdown"
        try:
            while True:
                if max_cycles is not None and self.result.cycles >= max_cycles:
                    reason = "max_cycles"
                    break
                if self.config.run.once and self.result.runs and self._run is None:
                    reason = self.result.stop_reasons[-1]
                    break
                self.clock.sleep_until(next_t)
                if self._stop_request is not None:
                    reason = self._stop_request
                    break
                late = self.clock.now() - next_t
                if late > self.period_s:  # skip the missed slots instead of bursting
                    missed = int(late // self.period_s)
                    self.result.deadline_misses += missed
                    if self._run is not None:
                        self._run.deadline_misses += missed
                    next_t += missed * self.period_s
                    log.warning("cycle %.3f s late: %d deadline(s) missed", late, missed)
                self.cycle(next_t)
                next_t += self.period_s
        except BaseException as exc:
            self._halt(f"error: {type(exc).__name__}: {exc}")
            raise
        self._halt(reason)
        return self.result

    def _wait_for_first_frame(self) -> None:
        """Wait for the camera's first frame and check its size: a wrong size is a ConfigError (exit 2)."""
        deadline = self.clock.now() + CAMERA_STARTUP_TIMEOUT_S
        while (frame := self.camera.latest()) is None and self._stop_request is None:
            if self.clock.now() >= deadline:
                raise RacerError(f"the camera gave no frame within {CAMERA_STARTUP_TIMEOUT_S:.0f} s")
            self.clock.sleep_until(self.clock.now() + self.period_s / 4)
        if frame is None:
            return
        height, width = frame.image.shape[:2]
        calibration = self.detector.intrinsics
        if (width, height) != (calibration.width, calibration.height):
            raise FrameSizeError(
                f"the camera's frames are {width}x{height} but the calibration is for "
                f"{calibration.width}x{calibration.height}: set the camera to that size "
                "([camera.options]) or calibrate at this one"
            )

    def _halt(self, reason: str) -> None:
        """Zero the base, close the run's log with ``reason``, tell systemd we are stopping."""
        try:
            self.driver.stop()
        finally:
            verdict = safety.request_stop(self.safety, reason)
            self.safety = verdict.state
            if self._run is not None:
                self._end_run(reason, self.safety.detail)
            self.notifier.stopping(f"stopped: {reason}")

    # --- one cycle --------------------------------------------------------------------------------
    def cycle(self, scheduled_t: float) -> dict[str, Any]:
        """Run one control cycle scheduled at ``scheduled_t`` (clock s); returns its log record."""
        t0, cpu0 = time.perf_counter(), time.process_time()
        frame = self.camera.latest()
        now = self.clock.now()
        frame_age = None if frame is None else now - frame.t
        t1 = time.perf_counter()
        detections, frame_error = self._detect(frame)
        t2 = time.perf_counter()
        ids, x, z, valid = detections_to_arrays(detections)
        state = build_state(ids, x, z, valid)
        has_pair, _, _, theta, left_id, right_id = find_pair(ids, x, z, valid)
        r = float(reward(theta, has_pair)[0])
        finished = bool(finish_seen(ids, valid)[0])
        nearest = float(nearest_distance(x, z, valid)[0])
        pair = bool(has_pair[0])
        t3 = time.perf_counter()
        w_policy, policy_error = self._act(state, theta, has_pair)
        t4 = time.perf_counter()

        feedback = self.driver.latest("basic_sensor_data")
        sensors = feedback[0] if feedback is not None else None
        pressed = self.driver.pressed_buttons()
        inputs = safety.SafetyInputs(
            has_pair=pair,
            finish_seen=finished,
            nearest_distance_units=nearest,
            frame_age_s=frame_age,
            camera_lost=bool(self.camera.lost),
            link_alive=bool(self.driver.alive),
            highest_pair_in_view=highest_pair_in_view(detections, self.config.run.pairs),
            frame_error=frame_error,
            bumper=sensors.bumper if sensors else 0,
            cliff=sensors.cliff if sensors else 0,
            wheel_drop=sensors.wheel_drop if sensors else 0,
            pressed=pressed,
            policy_error=policy_error,
        )
        verdict = safety.evaluate(self.safety, inputs, self.limits)
        self.safety = verdict.state
        if verdict.move:
            v = self.speeds.linear_speed_m_s
            w = w_policy * self.speeds.scale
            self.driver.set_velocity(v, w)
        else:
            v = w = 0.0
            self.driver.stop()
        t5, cpu5 = time.perf_counter(), time.process_time()

        self.result.cycles += 1
        if verdict.armed_now:
            self._start_run(scheduled_t)
        pair_k = pair_index(int(left_id[0]), int(right_id[0])) if pair else None
        timing_ms = {
            "capture": (t1 - t0) * 1e3,
            "detect": (t2 - t1) * 1e3,
            "state": (t3 - t2) * 1e3,
            "policy": (t4 - t3) * 1e3,
            "command": (t5 - t4) * 1e3,
            "total": (t5 - t0) * 1e3,
            "cpu": (cpu5 - cpu0) * 1e3,  # process CPU time over "total": without the waits for a core
        }
        record = {
            "n": self.result.cycles,
            "t": scheduled_t,
            "late_s": now - scheduled_t,
            "frame": None if frame is None else {"seq": frame.seq, "t": frame.t, "age_s": frame_age},
            "frame_error": frame_error,
            "detections": [[int(d.id), float(d.x), float(d.z)] for d in detections],
            "state": state[0],
            "pair": {"left": int(left_id[0]), "right": int(right_id[0]), "index": pair_k} if pair else None,
            "theta": float(theta[0]) if pair else None,
            "reward": r,
            "nearest": nearest,
            "w_policy": w_policy,
            "v": v,
            "w": w,
            "command": self.driver.last_command,
            "kobuki": self._feedback_summary(feedback),
            "odom": self._odometry(),
            "timing_ms": timing_ms,
            "safety": {
                "mode": self.safety.mode,
                "move": verdict.move,
                "no_pair": self.safety.cycles_without_pair,
                "highest_seen": self.safety.highest_pair_seen,
                "stop": verdict.stopped_now,
                "pressed": pressed,
            },
        }
        self._last_line = record
        if self._run is not None:
            run = self._run
            run.cycles += 1
            run.moving_cycles += verdict.move
            run.no_pair_cycles += not pair
            run.detections += len(detections)
            run.max_latency_ms = max(run.max_latency_ms, timing_ms["total"])
            if pair_k is not None:
                run.highest_pair = max(run.highest_pair, pair_k)
            run.writer.cycle({"i": run.cycles, **record})
            if verdict.stopped_now:
                self._end_run(verdict.stopped_now, self.safety.detail)
        if verdict.stopped_now:
            level = logging.INFO if verdict.stopped_now in ("finish", "disarmed") else logging.WARNING
            log.log(level, "stop: %s (%s)", verdict.stopped_now, self.safety.detail)
        self._notify(now, healthy=record["late_s"] <= self.period_s and not inputs.camera_lost)
        return record

    def _detect(self, frame) -> tuple[list, str | None]:
        """The frame's detections and None, or no detections and why the frame is unusable."""
        if frame is None:
            return [], None
        try:
            detections, error = self.detector.detect(frame.image), None
        except FrameSizeError as exc:  # e.g. the camera came back at another size: a stop, not a crash
            detections, error = [], str(exc)
            if error != self._frame_error:
                log.error("unusable frame: %s", error)
        self._frame_error = error
        return detections, error

    def _act(self, state: np.ndarray, theta: np.ndarray, has_pair: np.ndarray) -> tuple[float, str | None]:
        """The policy's angular velocity (rad/s) and None, or (0, the error) for any failure."""
        try:
            w = np.asarray(self.policy.act(state, theta, has_pair=has_pair), dtype=np.float64)
            w = float(w.reshape(-1)[0])
        except Exception as exc:  # any failure of the policy is a safety stop, not a crash
            return 0.0, f"{type(exc).__name__}: {exc}"
        if not math.isfinite(w):
            return 0.0, f"non-finite angular velocity {w}"
        return w, None

    def _feedback_summary(self, feedback) -> dict[str, Any] | None:
        if feedback is None:
            return None
        record, t_received = feedback
        return {
            "bumper": record.bumper,
            "cliff": record.cliff,
            "wheel_drop": record.wheel_drop,
            "buttons": record.buttons,
            "battery_v": record.battery_v,
            "charger": record.charger,
            "overcurrent": record.overcurrent,
            "age_s": self.driver.clock() - t_received,  # on the driver's own clock
            "alive": bool(self.driver.alive),
        }

    def _odometry(self) -> list[float] | None:
        odometry = self.driver.odometry
        return None if odometry is None else [float(v) for v in tuple(odometry)[:5]]

    # --- runs and their logs ----------------------------------------------------------------------
    def _start_run(self, t: float) -> None:
        writer = FieldLogWriter.create(
            self.log_dir,
            self._header(),
            label=f"{self.config.run.track}-{self.config.run.start or 'X'}",
            fsync=self.config.log.fsync,
        )
        self._run = _Run(writer, started_t=t)
        self.result.runs += 1
        self.result.log_paths.append(writer.path)
        log.info("run %d armed: logging to %s", self.result.runs, writer.path)

    def _end_run(self, reason: str, detail: str | None) -> None:
        run, self._run = self._run, None
        pairs = self.config.run.pairs
        finished = reason == "finish"
        progress = 1.0 if finished else (run.highest_pair / pairs if pairs else None)
        run.writer.close(
            {
                "stop_reason": reason,
                "stop_detail": detail,
                "finished": finished,
                "highest_pair": run.highest_pair,
                "pairs": pairs,
                "progress": progress,
                "cycles": run.cycles,
                "moving_cycles": run.moving_cycles,
                "no_pair_cycles": run.no_pair_cycles,
                "detections": run.detections,
                "deadline_misses": run.deadline_misses,
                "max_latency_ms": run.max_latency_ms,
                "duration_s": self.clock.now() - run.started_t,
                "ended_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            }
        )
        self.result.stop_reasons.append(reason)

    def _header(self) -> dict[str, Any]:
        contract = self.policy.contract
        policy_path = getattr(self.policy, "path", None)
        policy = {
            "source": self.config.policy.path,
            "contract": {k: v for k, v in dataclasses.asdict(contract).items() if k != "metadata"},
            "metadata": dict(contract.metadata),
        }
        if policy_path is not None and Path(policy_path).is_file():
            policy["sha256"] = hashlib.sha256(Path(policy_path).read_bytes()).hexdigest()
        return {
            "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "software": {"name": "aruco-racer", "version": C.software_version()},
            "host": socket.gethostname(),
            "pid": os.getpid(),
            "run_index": self.result.runs + 1,
            "period_s": self.period_s,
            "track": {
                "label": self.config.run.track,
                "start": self.config.run.start,
                "pairs": self.config.run.pairs,
                "spec": self.config.run.track_spec,
            },
            "policy": policy,
            "deployment": dataclasses.asdict(self.speeds),
            "config": self.config.to_dict(),
            "warnings": self.warnings,
        }

    # --- systemd ------------------------------------------------------------------------------------
    def _status_text(self) -> str:
        line = self._last_line
        mode = self.safety.mode + (f" ({self.safety.reason})" if self.safety.mode == safety.STOPPED else "")
        pair = line.get("pair")
        return (
            f"{mode}; run {self.result.runs}; cycle {self.result.cycles}; "
            f"pair {pair['index'] if pair else '-'}; w {line.get('w', 0.0):+.2f} rad/s; "
            f"{self.result.deadline_misses} missed"
        )

    def _notify(self, now: float, *, healthy: bool) -> None:
        self.notifier.watchdog(healthy)
        if now - self._last_status_t >= STATUS_EVERY_S:
            self._last_status_t = now
            self.notifier.status(self._status_text())

