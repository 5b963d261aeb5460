"""Field-evaluation logs: one JSON-lines file per run, written by the daemon, read by `racer report`.

A run is one arming of the robot: from the cycle it is armed (button B0 or --autostart) to the cycle
it stops. The file holds

- a header line ``{"type": "header", ...}``: format version, software version, start time, the
  daemon configuration, the policy's contract, the track (``label``, ``start``, ``pairs``, ``spec``),
  the deployment speeds and any warnings;
- one ``{"type": "cycle", ...}`` line per control cycle, a :class:`CycleRecord`: timestamps, the
  frame, detections, state, pair, theta, reward, w, the command sent, Kobuki feedback, odometry,
  stage timings and the safety status, the keys in the order of its fields;
- a footer line ``{"type": "footer", ...}``: stop reason, counts, deadline misses, progress.

Every line is flushed as it is written, so killing the daemon loses at most the line being written;
the reader drops a truncated last line and says so in ``FieldLog.warnings``.

Numbers are plain JSON: non-finite values are written as null. The reader returns every cycle line as
a :class:`CycleRecord`; a key that a log from an older daemon lacks reads as None.
"""

from __future__ import annotations

import json
import math
import os
import re
import time
import uuid
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

from onboard.errors import RacerError

FORMAT = "racer-fieldlog"
FORMAT_VERSION = 1


def clean(value: Any, digits: int = 6) -> Any:
    """JSON-ready: records to objects, numpy values to Python, floats rounded, non-finite floats to None."""
    # The plain values first: a cycle line holds about a hundred of them and few records.
    if isinstance(value, float):
        return round(value, digits) if math.isfinite(value) else None
    if isinstance(value, bool | str | int) or value is None:
        return value
    if isinstance(value, dict):
        return {str(k): clean(v, digits) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [clean(v, digits) for v in value]
    if is_dataclass(value) and not isinstance(value, type):
        return {f.name: clean(getattr(value, f.name), digits) for f in fields(value)}  # in field order
    if hasattr(value, "tolist"):  # numpy array or scalar
        return clean(value.tolist(), digits)
    return str(value)


# --- the cycle line ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class FrameStamp:
    """The camera frame a cycle used."""

    seq: int  # the camera's frame counter
    t: float  # when it was captured, daemon clock s
    age_s: float  # its age when the cycle took it


@dataclass(frozen=True)
class CurrentPair:
    """The marker pair the state is built on: the lowest visible odd (left) and even (right) ids."""

    left: int  # odd id
    right: int  # even id
    index: int  # the track pair k these ids belong to (pair k is ids 2k-1, 2k)


@dataclass(frozen=True)
class KobukiStatus:
    """The Kobuki's newest basic sensor data, as the safety machine read it (bit masks as on the wire)."""

    bumper: int
    cliff: int
    wheel_drop: int
    buttons: int  # held now: 0x01 B0, 0x02 B1, 0x04 B2
    battery_v: float
    charger: int
    overcurrent: int
    age_s: float  # the packet's age, on the driver's own clock
    alive: bool  # the link is alive (valid packets lately)

    @classmethod
    def from_sensors(cls, sensors, *, age_s: float, alive: bool) -> KobukiStatus:
        """From the driver's kobuki.protocol.BasicSensorData, received ``age_s`` ago."""
        s = sensors
        power = (s.battery_v, s.charger, s.overcurrent)
        return cls(s.bumper, s.cliff, s.wheel_drop, s.buttons, *power, age_s=age_s, alive=alive)


@dataclass(frozen=True)
class StageTimings:
    """Compute time of a cycle's stages, ms (time.perf_counter: real time, also under a virtual clock)."""

    capture: float  # taking the newest frame from the camera
    detect: float  # ArUco detection and pose
    state: float  # state, pair, theta, reward
    policy: float  # the policy's angular velocity
    command: float  # Kobuki feedback, the safety machine and the base command
    total: float  # frame to command
    cpu: float | None  # process CPU time over ``total``: what it costs without waiting for a core


@dataclass(frozen=True)
class SafetyStatus:
    """The safety machine after the cycle (onboard/daemon/safety.py)."""

    mode: str  # disarmed | armed | stopped
    move: bool  # the base was sent the policy's velocity
    no_pair: int  # consecutive cycles without a marker pair
    highest_seen: int | None  # highest track pair with both markers in view during the run
    stop: str | None  # the stop reason, on the cycle the run stops
    pressed: int | None  # buttons pressed since the previous cycle (mask as ``KobukiStatus.buttons``)


@dataclass(frozen=True)
class CycleRecord:
    """One control cycle, as the daemon ran it and as its ``{"type": "cycle", ...}`` line holds it.

    Positions are in track units (x right, z forward, the camera's axes), angles in rad, angular
    velocities in rad/s, times in daemon-clock seconds. None: not there this cycle (no frame, no pair,
    no feedback yet). Read from an older daemon's log, any field it did not log is None.
    """

    i: int | None  # the cycle's number in its run, from 1; None outside a run (such cycles are not logged)
    n: int  # the cycle's number since the daemon started, from 1
    t: float  # the scheduled start, s
    late_s: float  # how late the cycle took its frame
    frame: FrameStamp | None
    frame_error: str | None  # why the frame was unusable (its size is not the calibration's)
    detections: list[tuple[int, float, float]]  # (id, x, z) per detected marker
    state: list[float]  # the policy's observation, (x0, z0, x1, z1, ...)
    pair: CurrentPair | None
    theta: float | None  # heading error to the pair's midpoint (positive: midpoint to the right)
    reward: float  # the simulator's reward for this state
    nearest: float | None  # distance to the nearest detected marker; inf (logged as null) with none
    w_policy: float  # the policy's angular velocity
    v: float  # forward speed sent, m/s
    w: float  # angular velocity sent (the policy's, scaled with the speed)
    command: tuple[int, int]  # the base command this cycle set, as the driver streams it: (mm/s, radius mm)
    kobuki: KobukiStatus | None
    odom: list[float] | None  # wheel odometry: x m, y m, heading rad, v m/s, w rad/s
    timing_ms: StageTimings
    safety: SafetyStatus

    @classmethod
    def from_json(cls, line: dict[str, Any]) -> CycleRecord:
        """The record of a parsed cycle line; missing keys read as None, unknown keys are ignored."""
        values = _known_fields(cls, line)
        nested = {"frame": FrameStamp, "pair": CurrentPair, "kobuki": KobukiStatus}
        nested.update(timing_ms=StageTimings, safety=SafetyStatus)
        for name, kind in nested.items():
            if isinstance(values[name], dict):
                values[name] = kind(**_known_fields(kind, values[name]))
        if values["detections"] is not None:
            values["detections"] = [tuple(d) for d in values["detections"]]
        if values["command"] is not None:
            values["command"] = tuple(values["command"])
        return cls(**values)


def _known_fields(kind, line: dict[str, Any]) -> dict[str, Any]:
    return {f.name: line.get(f.name) for f in fields(kind)}


class FieldLogWriter:
    """Writes one run's log; create it with :meth:`create`, then ``cycle()`` per cycle and ``close()``."""

    def __init__(self, path: Path, *, fsync: bool = False):
        self.path = path
        self._fsync = fsync
        self._file = open(path, "x", encoding="utf-8")  # open for the whole run
        self.lines = 0

    @classmethod
    def create(cls, log_dir: str | Path, header: dict[str, Any], *, label: str = "run", fsync: bool = False):
        """A new file ``run-<UTC time>-<label>.jsonl`` in ``log_dir`` (made if missing), header written.

        The header goes into a hidden temporary file that is then linked under the final name, so a
        reader (``racer report``, a test polling the directory) never finds a log without its header.
        """
        log_dir = Path(log_dir)
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", label)
        try:
            log_dir.mkdir(parents=True, exist_ok=True)
            writer = cls(log_dir / f".run-{os.getpid()}-{uuid.uuid4().hex}.tmp", fsync=fsync)
            writer._write("header", {"format": FORMAT, "version": FORMAT_VERSION, **header}, sync=True)
            temporary = writer.path
            for n in range(1000):
                # a second run within the same second: run-STAMP.1-..., which sorts after run-STAMP-...
                writer.path = log_dir / f"run-{stamp}{'' if n == 0 else f'.{n}'}-{safe}.jsonl"
                if _link(temporary, writer.path):
                    break
            else:
                temporary.unlink()
                raise RacerError(f"too many field logs named {writer.path.name} in {log_dir}")
            temporary.unlink(missing_ok=True)  # gone already after a rename
        except OSError as exc:
            raise RacerError(f"cannot write a field log in {log_dir}: {exc.strerror or exc}") from None
        return writer

    def _write(self, kind: str, body: dict[str, Any] | CycleRecord, *, sync: bool) -> None:
        line = {"type": kind, **clean(body)}
        self._file.write(json.dumps(line, separators=(",", ":"), allow_nan=False) + "\n")
        self._file.flush()
        if sync:
            os.fsync(self._file.fileno())
        self.lines += 1

    def cycle(self, record: CycleRecord) -> None:
        self._write("cycle", record, sync=self._fsync)

    def close(self, footer: dict[str, Any]) -> None:
        if self._file.closed:
            return
        self._write("footer", footer, sync=True)
        self._file.close()


def _link(source: Path, target: Path) -> bool:
    """Give ``source`` the name ``target`` unless that exists; False when it does."""
    try:
        os.link(source, target)
        return True
    except FileExistsError:
        return False
    except OSError:  # a file system without hard links (e.g. FAT on a USB stick): not atomic, but close
        if target.exists():
            return False
        os.rename(source, target)
        return True


@dataclass
class FieldLog:
    """One run's log as read back."""

    path: Path
    header: dict[str, Any]
    cycles: list[CycleRecord]
    footer: dict[str, Any] | None  # None: the daemon was killed before it could write one
    truncated: bool = False  # the last line was cut off (and ignored)
    warnings: list[str] = field(default_factory=list)

    @property
    def track(self) -> dict[str, Any]:
        return self.header.get("track") or {}


def read_log(path: str | Path) -> FieldLog:
    """Read one field log. A truncated last line is dropped with a warning; damage elsewhere is an error."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise RacerError(f"cannot read {path}: {exc.strerror}") from None
    lines = text.split("\n")
    complete = text.endswith("\n")
    if lines and lines[-1] == "":
        lines.pop()
    records, warnings, truncated = [], [], False
    for number, line in enumerate(lines, start=1):
        last = number == len(lines)
        try:
            record = json.loads(line)
            if not isinstance(record, dict):
                raise ValueError("not an object")
        except ValueError:
            if last:
                truncated = True
                warnings.append(f"{path}: last line ({len(line)} bytes) is truncated and was ignored")
                break
            raise RacerError(f"{path}:{number}: not a field-log line") from None
        if last and not complete:  # parsed, but the newline never made it: still the whole record
            warnings.append(f"{path}: last line has no newline")
        records.append(record)
    if not records or records[0].get("type") != "header" or records[0].get("format") != FORMAT:
        raise RacerError(f"{path}: not a racer field log (no header line)")
    header = records[0]
    if header.get("version") != FORMAT_VERSION:
        raise RacerError(f"{path}: field-log version {header.get('version')} (this reader: {FORMAT_VERSION})")
    cycles = [CycleRecord.from_json(r) for r in records[1:] if r.get("type") == "cycle"]
    footers = [r for r in records[1:] if r.get("type") == "footer"]
    footer = footers[-1] if footers else None
    if footer is None:
        warnings.append(f"{path}: no footer (the daemon was killed or lost power during the run)")
    return FieldLog(path, header, cycles, footer, truncated, warnings)


def find_logs(paths: list[str | Path]) -> list[Path]:
    """Field-log files among ``paths``: files as given, directories searched for ``*.jsonl``."""
    found: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found.extend(sorted(p.rglob("*.jsonl")))
        elif p.exists():
            found.append(p)
        else:
            raise RacerError(f"{p}: no such file or directory")
    return found
