"""Named world conditions: the light, the camera, the latency, the base's dynamics and the track's
placement that an episode runs under.

A `Conditions` holds a range (low, high) per parameter; `draw` picks one episode's values (a
`ConditionSample`). `ideal` is the world without any of these effects (today's simulator and software
in the loop, exactly); `lab` is the paper's room; `dim` and `bright` the ends of the paper's range of
light; `random` draws from ranges that cover all of them (domain randomisation during training).
Every value and its source is in docs/conditions.md, the one table of them.

Draws: each range is drawn uniformly, except the multiplicative `gain` and `light`, drawn
log-uniformly (as many dim episodes below 1 as bright ones above); a range with low == high gives
that value and still takes its one number from the generator, so a sample depends only on the seed
and the conditions, never on which ranges happen to be fixed.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from onboard.errors import ConfigError

Range = tuple[float, float]

# Parameters drawn log-uniformly: a factor of 2 below 1 is as likely as a factor of 2 above.
LOG_UNIFORM = ("gain", "light")


@dataclass(frozen=True)
class ConditionSample:
    """One episode's values of a Conditions' parameters (same names, one float each)."""

    name: str
    exposure_ms: float
    gain: float
    light: float
    read_noise: float
    rolling_shutter_ms: float
    glare: float
    latency_ms: float
    placement_error_m: float
    placement_error_deg: float
    acceleration_limits: bool
    lens_distortion: bool

    @property
    def latency_s(self) -> float:
        return self.latency_ms / 1000.0

    @property
    def exposure_s(self) -> float:
        return self.exposure_ms / 1000.0

    @property
    def is_ideal(self) -> bool:
        """True when the sample changes nothing about the world (every effect off)."""
        return replace(self, name=IDEAL_SAMPLE.name) == IDEAL_SAMPLE


@dataclass(frozen=True)
class Conditions:
    """One named world condition: a range (low, high) per parameter, drawn per episode."""

    name: str
    exposure_ms: Range  # the colour sensor's exposure time (0 = an instantaneous, blur-free frame)
    gain: Range  # analogue gain multiplier on the signal (1 = the lab's)
    light: Range  # scene light relative to the lab's (1 = the paper's room)
    read_noise: Range  # sensor noise std in grey levels (0..255) at gain 1
    rolling_shutter_ms: Range  # top-to-bottom row readout time (0 = global shutter)
    glare: Range  # strength of specular glare on the white pads (0 = none, 1 = a pad's full white)
    latency_ms: Range  # capture (mid-exposure) to the command landing at the base
    placement_error_m: Range  # std of each marker's position error (tape-measure placement)
    placement_error_deg: Range  # std of each marker's yaw error
    acceleration_limits: bool  # kobuki_core's acceleration limiter between command and wheels
    lens_distortion: bool  # apply the calibration's lens distortion to rendered frames

    def __post_init__(self):
        for name in range_names():
            low, high = getattr(self, name)
            if not 0.0 <= low <= high:
                raise ValueError(f"{self.name}: {name} range {low}..{high} is not 0 <= low <= high")
            if name in LOG_UNIFORM and low <= 0.0:
                raise ValueError(f"conditions {self.name}: {name} is drawn log-uniformly, needs low > 0")

    def draw(self, rng: np.random.Generator) -> ConditionSample:
        """One episode's values: one number from `rng` per range, in the order of the fields."""
        values = {}
        for name in range_names():
            low, high = getattr(self, name)
            u = float(rng.random())
            if name in LOG_UNIFORM:
                values[name] = float(np.exp(np.log(low) + u * (np.log(high) - np.log(low))))
            else:
                values[name] = low + u * (high - low)
        return ConditionSample(name=self.name, acceleration_limits=self.acceleration_limits,
                               lens_distortion=self.lens_distortion, **values)

    def fixed(self) -> bool:
        """True when every range is a single value (every draw gives the same sample)."""
        return all(getattr(self, n)[0] == getattr(self, n)[1] for n in range_names())


def range_names() -> tuple[str, ...]:
    """The names of the drawn parameters, in draw order."""
    return tuple(f.name for f in fields(Conditions) if f.type == "Range")


def point(value: float) -> Range:
    return (value, value)


IDEAL = Conditions(
    name="ideal", exposure_ms=point(0.0), gain=point(1.0), light=point(1.0), read_noise=point(0.0),
    rolling_shutter_ms=point(0.0), glare=point(0.0), latency_ms=point(0.0), placement_error_m=point(0.0),
    placement_error_deg=point(0.0), acceleration_limits=False, lens_distortion=False,
)
IDEAL_SAMPLE = ConditionSample(
    name="ideal", exposure_ms=0.0, gain=1.0, light=1.0, read_noise=0.0, rolling_shutter_ms=0.0, glare=0.0,
    latency_ms=0.0, placement_error_m=0.0, placement_error_deg=0.0, acceleration_limits=False,
    lens_distortion=False,
)
LAB = Conditions(
    name="lab", exposure_ms=(20.0, 33.0), gain=point(1.0), light=(0.8, 1.25), read_noise=point(2.0),
    rolling_shutter_ms=point(18.0), glare=(0.0, 0.1), latency_ms=(40.0, 100.0),
    placement_error_m=point(0.01), placement_error_deg=point(1.5), acceleration_limits=True,
    lens_distortion=True,
)
DIM = Conditions(
    name="dim", exposure_ms=point(33.0), gain=(2.0, 4.0), light=(0.2, 0.35), read_noise=point(2.0),
    rolling_shutter_ms=point(18.0), glare=point(0.0), latency_ms=(40.0, 100.0),
    placement_error_m=point(0.01), placement_error_deg=point(1.5), acceleration_limits=True,
    lens_distortion=True,
)
BRIGHT = Conditions(
    name="bright", exposure_ms=(8.0, 12.0), gain=point(1.0), light=(3.0, 5.0), read_noise=point(2.0),
    rolling_shutter_ms=point(18.0), glare=(0.3, 0.8), latency_ms=(30.0, 90.0),
    placement_error_m=point(0.01), placement_error_deg=point(1.5), acceleration_limits=True,
    lens_distortion=True,
)
RANDOM = Conditions(
    name="random", exposure_ms=(0.0, 33.0), gain=(1.0, 4.0), light=(0.2, 5.0), read_noise=(0.0, 3.0),
    rolling_shutter_ms=(0.0, 20.0), glare=(0.0, 0.8), latency_ms=(0.0, 120.0),
    placement_error_m=(0.0, 0.02), placement_error_deg=(0.0, 3.0), acceleration_limits=True,
    lens_distortion=True,
)

CONDITIONS: dict[str, Conditions] = {c.name: c for c in (IDEAL, LAB, DIM, BRIGHT, RANDOM)}


def conditions(name: str) -> Conditions:
    """The named conditions; an unknown name is a ConfigError (one line, exit 2)."""
    try:
        return CONDITIONS[name]
    except KeyError:
        raise ConfigError(f"unknown conditions {name!r}: choose one of {', '.join(CONDITIONS)}") from None
