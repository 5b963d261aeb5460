"""The robot's control loop: camera -> ArUco -> state -> policy -> safety -> Kobuki, at the policy's rate.

One cycle, every control period (1 / the contract's control_rate_hz) on an absolute schedule, in three
steps:

perceive
    1. the newest camera frame (its age counts: older than two periods is no observation);
    2. ArUco detections with pose, in track units (onboard/perception/detect.py); a frame whose size
       differs from the calibration's is refused before the first run is armed and, later, is a
       ``frame_size`` stop;
    3. the state, the marker pair, theta and the reward, with the simulator's own functions
       (onboard/perception/state.py);
decide
    4. the policy's angular velocity and speed (``Policy.command``, onboard/control/policy.py);
    5. the safety machine (onboard/daemon/safety.py) on all of the above plus the Kobuki's bumper,
       cliff, wheel drop and link, and the buttons pressed since the previous cycle (the driver
       latches every press);
act
    6. the base command: ``driver.set_velocity(v, w)`` when armed and safe, else ``driver.stop()``, at
       the deployment speeds (onboard/daemon/speeds.py);
    7. the cycle's record (onboard/daemon/fieldlog.py ``CycleRecord``), a field-log line while a run is
       on (onboard/daemon/runs.py), the run's pairs passed and lap estimate (onboard/daemon/laps.py;
       under run.finish = "line" the next cycle's finish), and sd_notify status and watchdog pings.

Every stage is timed with ``time.perf_counter`` (real compute time, also under a virtual clock), and
the whole frame-to-command path also in process CPU time (what it costs without waiting for a core); the
schedule runs on the injected clock (``now()``, ``sleep_until(t)``), so the software-in-the-loop and
the tests run this very loop on virtual time. A cycle more than a period late skips the missed slots
and counts them as deadline misses instead of bursting to catch up.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
from dataclasses import dataclass
from pathlib import Path

from onboard import contract as C
from onboard.camera.frames import Frame
from onboard.camera.realsense import import_pyrealsense2
from onboard.clocks import Clock, MonotonicClock
from onboard.config import DaemonConfig
from onboard.daemon import safety
from onboard.daemon.cycle import Decision, Perception, Stopwatch, policy_command
from onboard.daemon.fieldlog import (
    CurrentPair,
    CycleRecord,
    FrameStamp,
    KobukiStatus,
    SafetyStatus,
    StageTimings,
)
from onboard.daemon.notify import Notifier
from onboard.daemon.runs import Run, finish_rule_warnings, highest_pair_in_view, pair_index, run_header
from onboard.daemon.speeds import DeploymentSpeeds
from onboard.errors import RacerError
from onboard.perception.detect import Detection, FrameSizeError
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


@dataclass
class DaemonResult:
    cycles: int = 0  # control cycles run
    deadline_misses: int = 0  # schedule slots skipped because a cycle was more than a period late
    runs: int = 0  # runs armed
    stop_reasons: list[str] = dataclasses.field(default_factory=list)  # one per run, in order
    log_paths: list[Path] = dataclasses.field(default_factory=list)  # one field log per run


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
        self.warnings = self.speeds.warnings(contract) + finish_rule_warnings(config.run)
        for note in self.warnings:
            log.warning(note)
        if config.log.record_camera:  # a missing SDK is an error at start, not at the first run
            import_pyrealsense2()
        self.limits = safety.SafetyLimits(
            period_s=self.period_s, track_pairs=config.run.pairs, finish_rule=config.run.finish
        )
        self.safety = safety.initial_state(autostart=config.run.autostart)
        self.result = DaemonResult()
        self._run: Run | None = None
        self._stop_request: str | None = None
        self._last_status_t = -math.inf
        self._last_record: CycleRecord | None = None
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
                if self.camera.ended:  # a recording played to its end
                    reason = "camera_ended"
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
    def cycle(self, scheduled_t: float) -> CycleRecord:
        """Run one control cycle scheduled at ``scheduled_t`` (clock s); returns its record."""
        watch = Stopwatch()
        seen = self.perceive(watch)
        decision = self.decide(seen, watch)
        return self.act(scheduled_t, seen, decision, watch)

    def perceive(self, watch: Stopwatch) -> Perception:
        """The newest frame, its detections, and the state, pair, reward the simulator would compute."""
        frame = self.camera.latest()
        now = self.clock.now()
        watch.lap("capture")
        detections, frame_error = self._detect(frame)
        watch.lap("detect")
        ids, x, z, valid = detections_to_arrays(detections)
        has_pair, _, _, theta, left_id, right_id = find_pair(ids, x, z, valid)
        pair = None
        if has_pair[0]:
            left, right = int(left_id[0]), int(right_id[0])
            pair = CurrentPair(left, right, pair_index(left, right))
        seen = Perception(
            now_s=now,
            frame=frame,
            frame_error=frame_error,
            detections=detections,
            state=build_state(ids, x, z, valid),
            theta=theta,
            has_pair=has_pair,
            pair=pair,
            reward=float(reward(theta, has_pair)[0]),
            finish_seen=bool(finish_seen(ids, valid)[0]),
            nearest_units=float(nearest_distance(x, z, self._obstacles(ids, valid))[0]),
        )
        watch.lap("state")
        return seen

    def _obstacles(self, ids, valid):
        """The detections the proximity stop counts: all, but the finish marker under run.finish = "line"."""
        return valid & (ids != C.FINISH_ID) if self.config.run.finish == "line" else valid

    def decide(self, seen: Perception, watch: Stopwatch) -> Decision:
        """The policy's w, the safety machine's verdict on it, the sensors and the buttons; what to send."""
        w_policy, v_policy, policy_error = policy_command(self.policy, seen.state, seen.theta, seen.has_pair)
        watch.lap("policy")
        feedback = self.driver.latest("basic_sensor_data")
        sensors = feedback[0] if feedback is not None else None
        pressed = self.driver.pressed_buttons()
        inputs = safety.SafetyInputs(
            has_pair=seen.pair is not None,
            finish_seen=seen.finish_seen,
            nearest_distance_units=seen.nearest_units,
            frame_age_s=seen.frame_age_s,
            camera_lost=bool(self.camera.lost),
            link_alive=bool(self.driver.alive),
            highest_pair_in_view=highest_pair_in_view(seen.detections, self.config.run.pairs),
            frame_error=seen.frame_error,
            bumper=sensors.bumper if sensors else 0,
            cliff=sensors.cliff if sensors else 0,
            wheel_drop=sensors.wheel_drop if sensors else 0,
            pressed=pressed,
            policy_error=policy_error,
            line_crossed=self._run is not None and self._run.laps.line_crossed,
            line_ahead=self._run is not None and self._run.laps.line_ahead,
        )
        verdict = safety.evaluate(self.safety, inputs, self.limits)
        self.safety = verdict.state
        if not verdict.move:
            return Decision(w_policy, inputs, verdict, feedback, v_m_s=0.0, w_rad_s=0.0)
        v, w = self.speeds.command(v_policy, w_policy)
        return Decision(w_policy, inputs, verdict, feedback, v_m_s=v, w_rad_s=w)

    def act(self, scheduled_t: float, seen: Perception, decision: Decision, watch: Stopwatch) -> CycleRecord:
        """Send the decided velocity (or stop the base), start or end the run, log the cycle; its record."""
        verdict = decision.verdict
        if verdict.move:
            self.driver.set_velocity(decision.v_m_s, decision.w_rad_s)
        else:
            self.driver.stop()
        watch.lap("command")
        timings = watch.timings()
        self.result.cycles += 1
        if verdict.armed_now:
            self._start_run(scheduled_t)
        record = self._record(scheduled_t, seen, decision, timings)
        self._last_record = record
        if self._run is not None:
            self._run.record(record, seen.frame)
            if verdict.stopped_now:
                self._end_run(verdict.stopped_now, self.safety.detail)
        if verdict.stopped_now:
            level = logging.INFO if verdict.stopped_now in ("finish", "disarmed") else logging.WARNING
            log.log(level, "stop: %s (%s)", verdict.stopped_now, self.safety.detail)
        self._notify(seen.now_s, healthy=record.late_s <= self.period_s and not decision.inputs.camera_lost)
        return record

    def _record(
        self, scheduled_t: float, seen: Perception, decision: Decision, timings: StageTimings
    ) -> CycleRecord:
        """The cycle's record: what it saw, decided and sent, and what it cost."""
        frame = seen.frame
        return CycleRecord(
            i=None if self._run is None else self._run.cycles + 1,
            n=self.result.cycles,
            t=scheduled_t,
            late_s=seen.now_s - scheduled_t,
            frame=None if frame is None else FrameStamp(frame.seq, frame.t, seen.frame_age_s),
            frame_error=seen.frame_error,
            detections=[(int(d.id), float(d.x), float(d.z)) for d in seen.detections],
            state=seen.state[0].tolist(),
            pair=seen.pair,
            theta=float(seen.theta[0]) if seen.pair else None,
            reward=seen.reward,
            nearest=seen.nearest_units,
            w_policy=decision.w_policy_rad_s,
            v=decision.v_m_s,
            w=decision.w_rad_s,
            command=self.driver.last_command,
            kobuki=self._kobuki_status(decision.feedback),
            odom=self._odometry(),
            timing_ms=timings,
            safety=SafetyStatus(
                mode=self.safety.mode,
                move=decision.verdict.move,
                no_pair=self.safety.cycles_without_pair,
                highest_seen=self.safety.highest_pair_seen,
                stop=decision.verdict.stopped_now,
                pressed=decision.inputs.pressed,
            ),
        )

    def _detect(self, frame: Frame | None) -> tuple[list[Detection], str | None]:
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

    def _kobuki_status(self, feedback) -> KobukiStatus | None:
        if feedback is None:
            return None
        sensors, t_received = feedback
        age_s = self.driver.clock() - t_received  # on the driver's own clock
        return KobukiStatus.from_sensors(sensors, age_s=age_s, alive=bool(self.driver.alive))

    def _odometry(self) -> list[float] | None:
        odometry = self.driver.odometry
        return None if odometry is None else [float(v) for v in tuple(odometry)[:5]]

    # --- runs and their logs ----------------------------------------------------------------------
    def _start_run(self, t: float) -> None:
        header = run_header(
            self.config,
            self.policy,
            self.speeds,
            period_s=self.period_s,
            run_index=self.result.runs + 1,
            warnings=self.warnings,
        )
        camera = (self.detector.intrinsics, 1.0 / self.period_s)
        unit = self.speeds.unit_length_m
        self._run = Run.start(self.log_dir, header, self.config, t, camera=camera, unit_length_m=unit)
        self.result.runs += 1
        self.result.log_paths.append(self._run.writer.path)
        log.info("run %d armed: logging to %s", self.result.runs, self._run.writer.path)

    def _end_run(self, reason: str, detail: str | None) -> None:
        run, self._run = self._run, None
        run.close(reason, detail, pairs=self.config.run.pairs, now_s=self.clock.now())
        self.result.stop_reasons.append(reason)

    # --- systemd ------------------------------------------------------------------------------------
    def _status_text(self) -> str:
        record = self._last_record
        mode = self.safety.mode + (f" ({self.safety.reason})" if self.safety.mode == safety.STOPPED else "")
        pair = record.pair if record else None
        return (
            f"{mode}; run {self.result.runs}; cycle {self.result.cycles}; "
            f"pair {pair.index if pair else '-'}; w {record.w if record else 0.0:+.2f} rad/s; "
            f"{self.result.deadline_misses} missed"
        )

    def _notify(self, now: float, *, healthy: bool) -> None:
        self.notifier.watchdog(healthy)
        if now - self._last_status_t >= STATUS_EVERY_S:
            self._last_status_t = now
            self.notifier.status(self._status_text())
