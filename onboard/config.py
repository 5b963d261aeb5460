"""The daemon's configuration: a TOML file (systemd/racer.toml.example documents every key), then
command-line flags on top, validated together at start.

Every mistake is a ConfigError naming the key (``drive.speed_scale: expected a number > 0, got
'fast'``), raised before anything opens a device, so a bad file exits 2 and never moves the robot.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from onboard.errors import ConfigError

KOBUKI_MAX_SPEED_M_S = 0.7  # the base's rated top speed
FINISH_RULES = ("seen", "line")  # run.finish: the simulator's finish rules (offline/world/rules.py)


@dataclass(frozen=True)
class PolicyConfig:
    path: str = "pursuit"  # an ONNX policy file, or "pursuit" for the geometric baseline


@dataclass(frozen=True)
class CameraConfig:
    uri: str = "v4l2:auto"  # v4l2:/dev/videoN, v4l2:auto, realsense, realsense:FILE.db3, replay:PATH
    calibration: str | None = None  # intrinsics file; None: the camera's own intrinsics
    dictionary: str = "DICT_4X4_1000"
    marker_size_m: float | None = None  # printed black square; None: contract size x unit length
    options: dict = field(default_factory=dict)  # passed to open_camera(uri, **options)


@dataclass(frozen=True)
class KobukiConfig:
    port: str = "/dev/kobuki"


@dataclass(frozen=True)
class DriveConfig:
    speed_scale: float = 1.0  # deployment speed / training speed; w scales alike (same path)
    linear_speed_m_s: float | None = None  # alternative to speed_scale: the forward speed itself
    unit_length_m: float | None = None  # one track unit on this track; None: the policy's


@dataclass(frozen=True)
class RunConfig:
    track: str = "track"  # label of the track in the report, e.g. "left", "straight", "oval"
    start: str | None = None  # start position: L, C or R
    pairs: int | None = None  # marker pairs of the track (progress = highest pair reached / pairs)
    track_spec: str | None = None  # the simulator's spec of this track (the report derives pairs)
    finish: str = "seen"  # "seen": stop when the finish marker counts; "line": drive on to the finish line
    autostart: bool = False  # arm the first run at once instead of waiting for button B0
    once: bool = False  # exit after the first run ends
    max_cycles: int | None = None  # exit after this many control cycles


@dataclass(frozen=True)
class LogConfig:
    dir: str | None = None  # field-log directory; None: $LOGS_DIRECTORY or ./runs/field
    fsync: bool = False  # fsync every cycle line too (survives power loss, costs SD-card time)
    level: str = "INFO"  # Python logging level of the daemon's messages
    record_camera: bool = False  # record each run's camera frames beside its field log (.db3)


@dataclass(frozen=True)
class DaemonConfig:
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    kobuki: KobukiConfig = field(default_factory=KobukiConfig)
    drive: DriveConfig = field(default_factory=DriveConfig)
    run: RunConfig = field(default_factory=RunConfig)
    log: LogConfig = field(default_factory=LogConfig)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def load_config(path: str | Path | None, overrides: dict[str, Any] | None = None) -> DaemonConfig:
    """Read the TOML file (None: defaults only), apply ``{"section.key": value}`` overrides, validate."""
    data: dict[str, Any] = {}
    if path is not None:
        try:
            with open(path, "rb") as f:
                data = tomllib.load(f)
        except FileNotFoundError:
            raise ConfigError(f"configuration file {path} does not exist") from None
        except OSError as exc:
            raise ConfigError(f"cannot read configuration file {path}: {exc.strerror}") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    for dotted, value in (overrides or {}).items():
        if value is None:
            continue
        section, key = dotted.split(".", 1)
        table = data.setdefault(section, {})
        if isinstance(table, dict):
            table[key] = value
    return from_dict(data, source=str(path) if path else "configuration")


def from_dict(data: dict[str, Any], source: str = "configuration") -> DaemonConfig:
    hints = typing.get_type_hints(DaemonConfig)
    built = {}
    for name, table in data.items():
        if name not in hints:
            raise ConfigError(f"{source}: unknown section [{name}] (known: {', '.join(hints)})")
        if not isinstance(table, dict):
            raise ConfigError(f"{source}: {name} must be a table ([{name}])")
        built[name] = _build_section(hints[name], name, table, source)
    config = DaemonConfig(**built)
    _check_ranges(config, source)
    return config


def _build_section(cls, name: str, table: dict[str, Any], source: str):
    hints = typing.get_type_hints(cls)
    values = {}
    for key, value in table.items():
        if key not in hints:
            raise ConfigError(f"{source}: unknown key {name}.{key} (known: {', '.join(hints)})")
        values[key] = _check_type(f"{name}.{key}", value, hints[key], source)
    return cls(**values)


def _check_type(key: str, value: Any, hint, source: str):
    allowed = typing.get_args(hint) if isinstance(hint, types.UnionType) else (hint,)
    if value is None and type(None) in allowed:
        return None
    if bool in allowed and isinstance(value, bool):
        return value
    if float in allowed and isinstance(value, int | float) and not isinstance(value, bool):
        if not math.isfinite(value):
            raise ConfigError(f"{source}: {key}: expected a finite number, got {value!r}")
        return float(value)
    if int in allowed and isinstance(value, int) and not isinstance(value, bool):
        return value
    if str in allowed and isinstance(value, str):
        return value
    if dict in allowed and isinstance(value, dict):
        return dict(value)
    names = {bool: "true or false", float: "a number", int: "an integer", str: "a string", dict: "a table"}
    expected = " or ".join(names[t] for t in allowed if t in names)
    raise ConfigError(f"{source}: {key}: expected {expected}, got {value!r}")


def _check_ranges(config: DaemonConfig, source: str) -> None:
    def bad(key: str, expected: str, value: Any) -> ConfigError:
        return ConfigError(f"{source}: {key}: expected {expected}, got {value!r}")

    d, r, c = config.drive, config.run, config.camera
    if not 0.0 < d.speed_scale <= 2.0:
        raise bad("drive.speed_scale", "a number in (0, 2]", d.speed_scale)
    if d.linear_speed_m_s is not None:
        if not 0.0 < d.linear_speed_m_s <= KOBUKI_MAX_SPEED_M_S:
            limit = f"a speed in (0, {KOBUKI_MAX_SPEED_M_S}] m/s"
            raise bad("drive.linear_speed_m_s", limit, d.linear_speed_m_s)
        if d.speed_scale != 1.0:
            raise ConfigError(f"{source}: drive.linear_speed_m_s and drive.speed_scale: set only one of them")
    if d.unit_length_m is not None and not d.unit_length_m > 0.0:
        raise bad("drive.unit_length_m", "a length > 0 m", d.unit_length_m)
    if c.marker_size_m is not None and not c.marker_size_m > 0.0:
        raise bad("camera.marker_size_m", "a size > 0 m", c.marker_size_m)
    if not c.uri:
        raise bad("camera.uri", "a camera URI", c.uri)
    if not config.policy.path:
        raise bad("policy.path", "a policy file or 'pursuit'", config.policy.path)
    if not config.kobuki.port:
        raise bad("kobuki.port", "a serial port", config.kobuki.port)
    if r.start is not None and r.start not in ("L", "C", "R"):
        raise bad("run.start", "L, C or R", r.start)
    if r.finish not in FINISH_RULES:
        raise bad("run.finish", "seen or line", r.finish)
    if r.pairs is not None and r.pairs < 1:
        raise bad("run.pairs", "an integer >= 1", r.pairs)
    if r.max_cycles is not None and r.max_cycles < 1:
        raise bad("run.max_cycles", "an integer >= 1", r.max_cycles)
    if not r.track:
        raise bad("run.track", "a track label", r.track)
    if not isinstance(logging.getLevelName(config.log.level.upper()), int):
        raise bad("log.level", "DEBUG, INFO, WARNING or ERROR", config.log.level)
