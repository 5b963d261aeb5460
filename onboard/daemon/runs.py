"""A run and how far it gets: the marker-pair rules, the run's field log, its header and footer.

A run is one arming of the robot, from the cycle it is armed to the cycle it stops, logged in a field
log of its own (onboard/daemon/fieldlog.py). Pair k of a track is its markers (2k-1, 2k): odd ids line
the left edge, even ids the right, and id 0 is the finish marker. A run's progress is the pairs it
passed over the track's pairs (1 for a finished run), its lap time the estimated crossing of the
finish line (onboard/daemon/laps.py).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from onboard import contract as C
from onboard.camera.frames import Frame
from onboard.camera.recording import RunRecording
from onboard.config import DaemonConfig, RunConfig
from onboard.daemon.fieldlog import CycleRecord, FieldLogWriter
from onboard.daemon.laps import LapTracker, highest_complete_pair
from onboard.daemon.speeds import DeploymentSpeeds


def pair_index(left_id: int, right_id: int) -> int:
    """The track pair a (left odd, right even) id pair belongs to; pair k is ids (2k-1, 2k)."""
    return min((left_id + 1) // 2, right_id // 2)


def highest_pair_in_view(detections, pairs: int | None = None) -> int:
    """The highest pair k with both markers (ids 2k-1, 2k) detected, k <= ``pairs`` when known; else 0.

    The finish rule's input: both markers, and a pair of this track, so that one misread id (ArUco
    misreads distant markers now and then, e.g. as id 762) cannot pass for the end of the track.
    """
    return highest_complete_pair({int(d.id) for d in detections}, pairs)


def finish_rule_warnings(run: RunConfig) -> list[str]:
    """What the [run] section leaves the finish rule without: the pair count of a track given by its spec.

    onboard/ cannot build a track from its spec (offline/world/track.py), so the count must be given.
    """
    if run.pairs is None and run.track_spec is not None:
        return [
            "run.track_spec without run.pairs: the finish marker counts on sight (set run.pairs on a "
            "closed track, whose finish marker is in view from the start)"
        ]
    return []


@dataclass
class Run:
    """The run in progress: its field log, and what its footer reports."""

    writer: FieldLogWriter
    started_t: float  # daemon clock s
    cycles: int = 0
    moving_cycles: int = 0  # cycles the base was sent the policy's velocity
    no_pair_cycles: int = 0
    detections: int = 0  # markers detected, summed over the cycles
    deadline_misses: int = 0
    highest_pair: int = 0  # highest current pair index of any cycle
    max_latency_ms: float = 0.0  # the slowest frame-to-command time
    camera: RunRecording | None = None  # the run's camera frames, with log.record_camera
    laps: LapTracker | None = None  # pairs passed and the finish-line crossing, from sights and odometry

    @classmethod
    def start(
        cls,
        log_dir: str | Path,
        header: dict[str, Any],
        config: DaemonConfig,
        t: float,
        *,
        camera=None,
        unit_length_m: float = C.UNIT_LENGTH_M,
    ) -> Run:
        """A run armed at clock time ``t``: its log, named after the track and start, header written.

        ``camera`` (intrinsics, rate Hz) with log.record_camera: the frames go to the log's .db3 beside it.
        ``unit_length_m``: the track's unit, for the distances to the markers in view (LapTracker).
        """
        label = f"{config.run.track}-{config.run.start or 'X'}"
        writer = FieldLogWriter.create(log_dir, header, label=label, fsync=config.log.fsync)
        laps = LapTracker(unit_length_m, config.run.pairs)
        if not config.log.record_camera:
            return cls(writer, started_t=t, laps=laps)
        recording = RunRecording(writer.path.with_suffix(".db3"), *camera)
        return cls(writer, started_t=t, camera=recording, laps=laps)

    def record(self, cycle: CycleRecord, frame: Frame | None = None) -> None:
        """Count the cycle and write its line (``cycle.i`` is this run's next number), and record its
        camera frame where the run records them."""
        if self.camera is not None:
            self.camera.write(frame)
        self.cycles += 1
        self.moving_cycles += cycle.safety.move
        self.no_pair_cycles += cycle.pair is None
        self.detections += len(cycle.detections)
        self.max_latency_ms = max(self.max_latency_ms, cycle.timing_ms.total)
        if cycle.pair is not None:
            self.highest_pair = max(self.highest_pair, cycle.pair.index)
        if self.laps is not None:
            self.laps.update(cycle.t, cycle.detections, cycle.odom, cycle.frame.t if cycle.frame else None)
        self.writer.cycle(cycle)

    def close(self, reason: str, detail: str | None, *, pairs: int | None, now_s: float) -> None:
        """Write the footer: how the run ended and how far it got on a track of ``pairs`` pairs."""
        finished = reason == "finish"
        passed = self.laps.pairs_passed if self.laps else 0
        progress = 1.0 if finished else (min(1.0, passed / pairs) if pairs else None)
        lap = self.laps.lap() if finished and self.laps else None
        footer: dict[str, Any] = {
            "stop_reason": reason,
            "stop_detail": detail,
            "finished": finished,
            "highest_pair": self.highest_pair,
            "pairs": pairs,
            "pairs_passed": passed,
            "progress": progress,
            "lap_time_s": lap.time_s if lap else None,
            "lap_distance_m": lap.distance_m if lap else None,
            "lap_extrapolated_m": lap.extrapolated_m if lap else None,
            "avg_speed_m_s": lap.avg_speed_m_s if lap else None,
            "distance_m": self.laps.distance_m if self.laps else None,
            "cycles": self.cycles,
            "moving_cycles": self.moving_cycles,
            "no_pair_cycles": self.no_pair_cycles,
            "detections": self.detections,
            "deadline_misses": self.deadline_misses,
            "max_latency_ms": self.max_latency_ms,
            "duration_s": now_s - self.started_t,
            "ended_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        if self.camera is not None:
            self.camera.close()
        self.writer.close(footer)


def run_header(
    config: DaemonConfig,
    policy,
    speeds: DeploymentSpeeds,
    *,
    period_s: float,
    run_index: int,
    warnings: list[str],
) -> dict[str, Any]:
    """A run's log header: the software, the host, the track, the policy and its file, the speeds."""
    contract = policy.contract
    policy_path = getattr(policy, "path", None)
    policy_record = {
        "source": config.policy.path,
        "contract": {k: v for k, v in dataclasses.asdict(contract).items() if k != "metadata"},
        "metadata": dict(contract.metadata),
    }
    if policy_path is not None and Path(policy_path).is_file():
        policy_record["sha256"] = hashlib.sha256(Path(policy_path).read_bytes()).hexdigest()
    return {
        "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "software": {"name": "aruco-racer", "version": C.software_version()},
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "run_index": run_index,
        "period_s": period_s,
        "track": {
            "label": config.run.track,
            "start": config.run.start,
            "pairs": config.run.pairs,
            "spec": config.run.track_spec,
        },
        "policy": policy_record,
        "deployment": dataclasses.asdict(speeds),
        "config": config.to_dict(),
        "warnings": warnings,
    }
