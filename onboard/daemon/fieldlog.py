"""Field-evaluation logs: one JSON-lines file per run, written by the daemon, read by `racer report`.

A run is one arming of the robot: from the cycle it is armed (button B0 or --autostart) to the cycle
it stops. The file holds

- a header line ``{"type": "header", ...}``: format version, software version, start time, the
  daemon configuration, the policy's contract, the track (``label``, ``start``, ``pairs``, ``spec``),
  the deployment speeds and any warnings;
- one ``{"type": "cycle", ...}`` line per control cycle (see ``Daemon`` for the fields: timestamps,
  detections, state, pair, theta, reward, w, the command sent, Kobuki feedback, odometry, stage
  timings, safety status);
- a footer line ``{"type": "footer", ...}``: stop reason, counts, deadline misses, progress.

Every line is flushed as it is written, so killing the daemon loses at most the line being written;
the reader drops a truncated last line and says so in ``FieldLog.warnings``.

Numbers are plain JSON: non-finite values are written as null.
"""

from __future__ import annotations

import json
import math
import os
import re
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from onboard.errors import RacerError

FORMAT = "racer-fieldlog"
FORMAT_VERSION = 1


def clean(value: Any, digits: int = 6) -> Any:
    """JSON-ready: numpy scalars and arrays to Python, floats rounded, non-finite floats to None."""
    if isinstance(value, dict):
        return {str(k): clean(v, digits) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [clean(v, digits) for v in value]
    if hasattr(value, "tolist"):  # numpy array or scalar
        return clean(value.tolist(), digits)
    if isinstance(value, bool) or value is None or isinstance(value, str | int):
        return value
    if isinstance(value, float):
        return round(value, digits) if math.isfinite(value) else None
    return str(value)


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
            writer._write(
                {"type": "header", "format": FORMAT, "version": FORMAT_VERSION, **header}, sync=True
            )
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

    def _write(self, record: dict[str, Any], *, sync: bool) -> None:
        self._file.write(json.dumps(clean(record), separators=(",", ":"), allow_nan=False) + "\n")
        self._file.flush()
        if sync:
            os.fsync(self._file.fileno())
        self.lines += 1

    def cycle(self, record: dict[str, Any]) -> None:
        self._write({"type": "cycle", **record}, sync=self._fsync)

    def close(self, footer: dict[str, Any]) -> None:
        if self._file.closed:
            return
        self._write({"type": "footer", **footer}, sync=True)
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
    path: Path
    header: dict[str, Any]
    cycles: list[dict[str, Any]]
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
    cycles = [r for r in records[1:] if r.get("type") == "cycle"]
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
