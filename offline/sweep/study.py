"""A study's TOML config, checked before anything runs, and its grid expanded into trials.

    [train]            # options of `racer train` shared by every trial, and hyperparameters of the preset
    algo = "td3"
    preset = "fast"
    episodes = 40
    [grid]             # axes: each a list of values of one training option; trials = their product
    seed = [0, 1]
    [evaluate]         # options of `racer evaluate`, the same for every trial
    suites = ["segments"]

[evaluate] takes the options of `racer evaluate` (suites, tracks, noise, camera, detection_noise,
dropout, width, runs, seed, max_steps, conditions: the world conditions evaluated under, default ideal).
Training options: algo, preset, noise, episodes, seed, select ("validation" or "last", as `racer train
--select`), conditions (the world conditions trained under, as `racer train --conditions`); any other
key is a field of the preset's hyperparameter dataclass (offline/learning/agents/),
e.g. actor_lr or gradient_steps_per_transition, typed as the preset's value. A trial's id is its grid
point in words plus a hash of everything it runs, so it names the same trial whatever the order of the
axes, and another id when anything the trial does changes. Every mistake is a ConfigError (one line,
exit 2) naming the key.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from onboard.errors import ConfigError, RacerError

NAMED_TRAIN_OPTIONS = ("algo", "preset", "noise", "episodes", "seed", "select", "conditions")
SELECT_RULES = ("validation", "last")
# [evaluate]: the options of `racer evaluate` and their defaults (None: the suite's or camera's own).
EVALUATE_DEFAULTS = {"suites": ["all"], "tracks": [], "noise": "both", "camera": "paper",
                     "detection_noise": None, "dropout": None, "width": 2.0, "runs": None, "seed": 0,
                     "max_steps": 2000}
SECTIONS = ("train", "grid", "evaluate")


def presets_of(algo) -> dict:
    """The presets (name -> hyperparameter dataclass instance) of a learning algorithm."""
    from offline.learning.agents import ALGORITHMS

    if not isinstance(algo, str) or algo not in ALGORITHMS:
        raise ConfigError(f"unknown algorithm {algo!r} (expected {' or '.join(sorted(ALGORITHMS))})")
    return ALGORITHMS[algo].presets


@dataclass(frozen=True)
class Trial:
    """One training run of a study: train with `train`, export, evaluate with `evaluate`."""

    trial_id: str
    point: dict  # the grid point: axis -> value
    train: dict  # algo, preset, noise, episodes, seed, select, overrides {hyperparameter: value}
    evaluate: dict  # every [evaluate] option, defaults filled in

    @property
    def seed(self) -> int:
        return self.train["seed"]

    @property
    def configuration(self) -> str:
        """What the trials of one configuration share (everything but the seed), as canonical JSON."""
        return canonical({"train": {k: v for k, v in self.train.items() if k != "seed"},
                          "evaluate": self.evaluate})

    @property
    def label(self) -> str:
        """The configuration in words: algo, preset, track noise, then the other non-seed axes."""
        t = self.train
        words = f"{t['algo']} {t['preset']}" + (" noise" if t["noise"] else "")
        if t.get("conditions", "ideal") != "ideal":
            words += f" under {t['conditions']}"
        extra = [f"{k}={json.dumps(v)}" for k, v in self.point.items() if k not in ("seed", "algo", "preset",
                                                                                     "noise", "conditions")]
        return ", ".join([words, *extra])

    def spec(self) -> dict:
        return {"trial": self.trial_id, "point": self.point, "train": self.train, "evaluate": self.evaluate}


@dataclass(frozen=True)
class Study:
    path: Path
    text: str  # the config file as written
    train: dict
    grid: dict  # axis -> list of values, in the file's order
    evaluate: dict

    def trials(self) -> list[Trial]:
        axes = list(self.grid)
        trials = [make_trial(self.train, dict(zip(axes, values, strict=True)), self.evaluate)
                  for values in itertools.product(*self.grid.values())]
        ids = [t.trial_id for t in trials]
        if len(set(ids)) != len(ids):
            raise ConfigError("[grid]: two grid points give the same trial (a value repeated in an axis?)")
        return trials


def canonical(value) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


def load_study(path: str | Path) -> Study:
    """Read and check a study config; every trial is checked too (so a bad grid value fails here)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"no study config at {path}")
    text = path.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    try:
        study = parse_study(data, path, text)
        study.trials()
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    return study


def parse_study(data: dict, path: Path = Path("study.toml"), text: str = "") -> Study:
    unknown = sorted(set(data) - set(SECTIONS))
    if unknown:
        raise ConfigError(f"unknown section or key {unknown[0]!r} (expected [train], [grid], [evaluate])")
    sections = {}
    for name in SECTIONS:
        section = data.get(name, {})
        if not isinstance(section, dict):
            raise ConfigError(f"{name} must be a [{name}] table")
        sections[name] = section
    train, grid = sections["train"], sections["grid"]
    if "algo" not in train and "algo" not in grid:
        raise ConfigError("[train] algo is required (or an algo axis in [grid])")
    for key, values in grid.items():
        if key in train:
            raise ConfigError(f"[grid] {key}: also set in [train] (set it in one place)")
        if not isinstance(values, list) or not values:
            raise ConfigError(f"[grid] {key}: expected a non-empty list of values, got {values!r}")
    return Study(path, text, dict(train), dict(grid), check_evaluate(sections["evaluate"]))


def make_trial(base: dict, point: dict, evaluate: dict) -> Trial:
    """The trial of one grid point: every option checked against the algorithm's preset."""
    options = {**base, **point}
    where = {k: ("[grid]" if k in point else "[train]") for k in options}
    algo, preset = options.get("algo"), options.get("preset", "fast")
    try:
        presets = presets_of(algo)
    except ConfigError as exc:
        raise ConfigError(f"{where['algo']} algo: {exc}") from None
    if not isinstance(preset, str) or preset not in presets:
        raise ConfigError(f"{where.get('preset', '[train]')} preset: unknown preset {preset!r} of {algo} "
                          f"(expected {' or '.join(sorted(presets))})")
    config = presets[preset]
    train = {"algo": algo, "preset": preset,
             "noise": _typed(where, "noise", options.get("noise", False), bool),
             "episodes": _positive(where, "episodes", options.get("episodes")),
             "seed": _typed(where, "seed", options.get("seed", 0), int),
             "select": options.get("select")}
    if train["select"] is not None and train["select"] not in SELECT_RULES:
        raise ConfigError(f"{where['select']} select: expected one of {', '.join(SELECT_RULES)}, "
                          f"got {train['select']!r}")
    conditions = options.get("conditions", "ideal")
    if conditions != "ideal":  # only then part of the trial (and its id): ideal trials keep their ids
        train["conditions"] = _conditions(where, conditions)
    fields = {f.name for f in dataclasses.fields(config)} - {"seed", "episodes"}
    overrides = {}
    for key in sorted(set(options) - set(NAMED_TRAIN_OPTIONS)):
        if key not in fields:
            raise ConfigError(f"{where[key]} {key}: not a training option nor a setting of {algo} "
                              f"(preset {preset})")
        overrides[key] = _like(where, key, options[key], getattr(config, key))
    train["overrides"] = overrides
    digest = hashlib.sha256(canonical({"train": train, "evaluate": evaluate}).encode()).hexdigest()[:8]
    words = "_".join(f"{k}-{_slug(v)}" for k, v in sorted(point.items()))[:48]
    return Trial(f"{words}-{digest}" if words else digest, dict(point), train, evaluate)


def _conditions(where: dict, name) -> str:
    from offline.world.conditions import conditions

    try:
        return conditions(_typed(where, "conditions", name, str)).name
    except ConfigError as exc:
        raise ConfigError(f"{where['conditions']} conditions: {exc}") from None


def _slug(value) -> str:
    return re.sub(r"[^A-Za-z0-9.]+", ".", json.dumps(value)).strip(".") or "x"


def _typed(where: dict, key: str, value, kind: type):
    if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
        raise ConfigError(f"{where.get(key, '[train]')} {key}: expected {kind.__name__}, got {value!r}")
    return value


def _positive(where: dict, key: str, value) -> int | None:
    if value is None:
        return None
    if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
        raise ConfigError(f"{where[key]} {key}: expected a positive whole number, got {value!r}")
    return value


def _like(where: dict, key: str, value, default):
    """`value` in the type of the preset's `default` (JSON-ready: a tuple becomes a list)."""
    if isinstance(default, bool) or isinstance(default, str):
        return _typed(where, key, value, type(default))
    if isinstance(default, int):
        return _typed(where, key, value, int)
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where[key]} {key}: expected a number, got {value!r}")
        return float(value)
    if isinstance(default, tuple):
        if not isinstance(value, list) or not all(isinstance(v, int) and not isinstance(v, bool) and v > 0
                                                  for v in value):
            raise ConfigError(f"{where[key]} {key}: expected a list of positive whole numbers, got {value!r}")
        return list(value)
    raise ConfigError(f"{where[key]} {key}: this setting cannot be set from a study config")


def check_evaluate(section: dict) -> dict:
    """[evaluate] with defaults filled in; suites, tracks, noise and the condition checked."""
    from offline.learning.evaluate import NOISE_SETTINGS, camera_for, suite_names
    from offline.world.track import parse_spec

    unknown = sorted(set(section) - set(EVALUATE_DEFAULTS) - {"conditions"})
    if unknown:
        raise ConfigError(f"[evaluate] {unknown[0]}: unknown option (expected one of "
                          f"{', '.join(EVALUATE_DEFAULTS)}, conditions)")
    ev = {**EVALUATE_DEFAULTS, **section}
    ev.pop("conditions", None)
    conditions = section.get("conditions", "ideal")
    if conditions != "ideal":  # only then part of the trial (and its id): ideal trials keep their ids
        ev["conditions"] = _conditions({"conditions": "[evaluate]"}, conditions)
    for key in ("suites", "tracks"):
        if not isinstance(ev[key], list) or not all(isinstance(v, str) for v in ev[key]):
            raise ConfigError(f"[evaluate] {key}: expected a list of strings, got {ev[key]!r}")
    try:
        ev["suites"] = suite_names(ev["suites"]) + (["track"] if ev["tracks"] else [])
    except ConfigError as exc:
        raise ConfigError(f"[evaluate] suites: {exc}") from None
    for spec in ev["tracks"]:
        try:
            parse_spec(spec)
        except RacerError as exc:  # a TrackSpecError
            raise ConfigError(f"[evaluate] tracks: {exc}") from None
    if ev["noise"] not in NOISE_SETTINGS:
        raise ConfigError(f"[evaluate] noise: expected one of {', '.join(NOISE_SETTINGS)}, "
                          f"got {ev['noise']!r}")
    for key in ("runs", "max_steps"):
        if ev[key] is not None and (not isinstance(ev[key], int) or isinstance(ev[key], bool) or ev[key] < 1):
            raise ConfigError(f"[evaluate] {key}: expected a positive whole number, got {ev[key]!r}")
    if not isinstance(ev["seed"], int) or isinstance(ev["seed"], bool):
        raise ConfigError(f"[evaluate] seed: expected a whole number, got {ev['seed']!r}")
    for key in ("detection_noise", "dropout"):
        if ev[key] is not None and (not isinstance(ev[key], int | float) or not 0 <= ev[key] < 1):
            raise ConfigError(f"[evaluate] {key}: expected a number in [0, 1), got {ev[key]!r}")
    if not isinstance(ev["width"], int | float) or ev["width"] <= 0:
        raise ConfigError(f"[evaluate] width: expected a positive number, got {ev['width']!r}")
    if not isinstance(ev["camera"], str):
        raise ConfigError(f"[evaluate] camera: expected a string, got {ev['camera']!r}")
    try:
        camera_for(condition_of(ev))
    except ConfigError as exc:
        raise ConfigError(f"[evaluate] camera: {exc}") from None
    return ev


def condition_of(ev: dict):
    """The EvaluationSetting of an [evaluate] dict."""
    from offline.learning.evaluate import EvaluationSetting

    return EvaluationSetting(ev["camera"], ev["detection_noise"], ev["dropout"], float(ev["width"]))
