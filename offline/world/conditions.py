"""Named world conditions - the light, the camera, the latency, the base's dynamics and the markers'
placement an episode runs under - and the simulator's motion under them.

A `Conditions` holds a range (low, high) per parameter; `draw` picks one episode's values (a
`ConditionSample`). `ideal` is the world without any of these effects (the simulator and the software
in the loop as they are without conditions, exactly); `lab` is the paper's room; `dim` and `bright`
the ends of the paper's range of light; `random` draws from ranges that cover all of them (domain
randomisation during training). Every value and its source is in docs/conditions.md, the one table
of them. Draws: each range uniformly, the multiplicative `gain` and `light` log-uniformly (as many
episodes below 1 as above); a range with low == high gives that value and still takes its one number
from the generator, so a sample depends only on the seed and the conditions.

:class:`Dynamics` is how BatchSim (offline/world/sim.py) moves and sees under conditions other than
ideal (under ideal it moves a unicycle at the constant forward speed, the command taking effect at
once, and observes the pose it moved to). Each robot draws its own ConditionSample per episode:

- the limiter (when the conditions' ``acceleration_limits``): each step the commanded (v, w) - v the
  training speed or the racing action's, w the action's - goes through kobuki.kinematics
  limit_acceleration over the step (0.2 s) from the velocity the robot had, as the Kobuki driver
  ramps it at 50 Hz; the robot moves at the mean of the two, the ramp being linear within a step.
  Each episode starts from rest;
- latency: the frame a command is computed from shows the pose ``latency`` before the command lands.
  The step's arc (closed form, from the step's start pose) is evaluated twice: for the whole step (the
  true pose: progress and the crash rule) and for step - latency (the capture pose: what the camera
  sees, so the observation the next command comes from). Latencies are clipped to one step;
- placement: each marker off by a normal error of the sample's placement_error_m and _deg.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from kobuki.kinematics import limit_acceleration
from offline.world.rules import STEP_S
from onboard import contract as C
from onboard.daemon.speeds import scale_command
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
IDEAL_SAMPLE = IDEAL.draw(np.random.default_rng(0))  # every range fixed: the same sample for any seed
LAB = Conditions(
    name="lab", exposure_ms=(20.0, 33.0), gain=point(1.0), light=(0.8, 1.25), read_noise=point(2.0),
    rolling_shutter_ms=point(18.0), glare=(0.0, 0.1), latency_ms=(40.0, 100.0),
    placement_error_m=point(0.01), placement_error_deg=point(1.5), acceleration_limits=True,
    lens_distortion=True,
)
# The lab's room at the ends of its light: the same camera, robot and track.
DIM = replace(LAB, name="dim", exposure_ms=point(33.0), gain=(2.0, 4.0), light=(0.2, 0.35), glare=point(0.0))
BRIGHT = replace(LAB, name="bright", exposure_ms=(8.0, 12.0), light=(3.0, 5.0), glare=(0.3, 0.8),
                 latency_ms=(30.0, 90.0))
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


# --- the simulator under conditions ------------------------------------------------------------
FULL_SPEED_M_S = C.LINEAR_SPEED_UNITS_S * C.UNIT_LENGTH_M


def arc(pose: np.ndarray, v_units_s, w_rad_s, dt_s) -> np.ndarray:
    """The unicycle's poses (N, 3) after dt_s at (v, w) from pose, integrated at the mid heading (the
    simulator's own rule, exact enough at 0.08 rad per step). Arguments broadcast per robot."""
    mid_yaw = pose[:, 2] + 0.5 * w_rad_s * dt_s
    out = np.empty_like(pose)
    out[:, 0] = pose[:, 0] + v_units_s * dt_s * np.cos(mid_yaw)
    out[:, 1] = pose[:, 1] + v_units_s * dt_s * np.sin(mid_yaw)
    out[:, 2] = np.mod(pose[:, 2] + w_rad_s * dt_s + np.pi, 2 * np.pi) - np.pi
    return out


class Dynamics:
    """Per-robot velocity through the limiter, latency and this episode's ConditionSample."""

    @staticmethod
    def of(named: str | Conditions, num_envs: int, speed_scale: float = 1.0) -> Dynamics | None:
        """The dynamics of the named (or given) conditions at a speed scale (v and w x speed_scale, as
        the robot's deployment speed); None for the ideal world (a fixed ideal sample) at scale 1, which
        the simulator moves and sees as without conditions."""
        chosen = conditions(named) if isinstance(named, str) else named
        if speed_scale == 1.0 and chosen.fixed() and chosen.draw(np.random.default_rng(0)).is_ideal:
            return None
        return Dynamics(chosen, num_envs, speed_scale)

    def __init__(self, conditions: Conditions, num_envs: int, speed_scale: float = 1.0):
        self.conditions = conditions
        self.speed_scale = speed_scale  # deployment / training speed, v and w alike (scale_command)
        n = num_envs
        self.samples: list[ConditionSample] = [IDEAL_SAMPLE] * n
        self.v_m_s = np.zeros(n)  # the velocity the limiter let through last step
        self.w_rad_s = np.zeros(n)
        self.latency_s = np.zeros(n)
        self.capture_pose = np.zeros((n, 3))  # where each camera was when its newest frame was taken
        # The samples' camera values as arrays, so that a step reads them without a loop over robots.
        self.exposure_ms = np.full(n, IDEAL_SAMPLE.exposure_ms)
        self.gain = np.full(n, IDEAL_SAMPLE.gain)
        self.light = np.full(n, IDEAL_SAMPLE.light)
        self.glare = np.full(n, IDEAL_SAMPLE.glare)
        self.glare_shift = np.zeros(n)  # each episode's ranking of its pads under glare (pad_rank)

    def start_episodes(self, rows: np.ndarray, pose: np.ndarray, rng: np.random.Generator) -> None:
        """New episodes for robots rows (already at their starts): a fresh sample each, at rest."""
        for row in rows:
            sample = self.conditions.draw(rng)
            self.samples[row] = sample
            self.latency_s[row] = min(sample.latency_s, STEP_S)
            self.exposure_ms[row] = sample.exposure_ms
            self.gain[row] = sample.gain
            self.light[row] = sample.light
            self.glare[row] = sample.glare
            if sample.glare > 0:  # drawn only with glare: the other conditions' draws stay as they are
                self.glare_shift[row] = rng.random()
        self.v_m_s[rows] = 0.0
        self.w_rad_s[rows] = 0.0
        self.capture_pose[rows] = pose[rows]

    def sight(self, rows):
        """The measured detector's view (offline/world/imaging/detection_model.py) for robots rows this
        step: their episodes' exposure, light, gain and glare, and the velocity during the exposure; None
        where no robot's camera has an exposure to model."""
        from offline.world.imaging.detection_model import Sight  # the measured table loads only here

        exposure_ms = self.exposure_ms[rows]
        if not (exposure_ms > 0).any():
            return None  # an ideal camera (no exposure modelled): the geometric limits, as in the ideal world
        return Sight.of_arrays(exposure_ms, self.gain[rows], self.light[rows],
                               self.v_m_s[rows] / C.UNIT_LENGTH_M, self.w_rad_s[rows], glare=self.glare[rows],
                               glare_shift=self.glare_shift[rows])

    def move(self, pose: np.ndarray, w_rad_s: np.ndarray, moving: np.ndarray | None = None,
             v_units_s: np.ndarray | None = None) -> None:
        """One step: pose (N, 3) becomes the true pose in place, capture_pose the pose latency earlier.
        The command is (v_units_s (N,), None: the constant training speed; w_rad_s); robots not
        ``moving`` (finished, standing still) are commanded zero."""
        v_m_s = np.full(len(pose), FULL_SPEED_M_S) if v_units_s is None else v_units_s * C.UNIT_LENGTH_M
        target_v, target_w = scale_command(v_m_s, np.asarray(w_rad_s, dtype=np.float64), self.speed_scale)
        if moving is not None:
            target_v, target_w = np.where(moving, target_v, 0.0), np.where(moving, target_w, 0.0)
        if self.conditions.acceleration_limits:
            v, w = limit_acceleration((self.v_m_s, self.w_rad_s), (target_v, target_w), STEP_S)
            v_mean, w_mean = 0.5 * (self.v_m_s + v), 0.5 * (self.w_rad_s + w)
        else:
            v = v_mean = target_v
            w = w_mean = target_w
        self.v_m_s, self.w_rad_s = v, w
        v_units_s = v_mean / C.UNIT_LENGTH_M
        self.capture_pose[:] = arc(pose, v_units_s, w_mean, STEP_S - self.latency_s)
        pose[:] = arc(pose, v_units_s, w_mean, STEP_S)


def true_distance2(markers, pose: np.ndarray) -> np.ndarray:
    """Squared distances (K, R) from each robot's pose (R, 3) to its candidate markers (x, y first of
    ``markers``, (K, R) each), units: the crash rule's, at the true pose."""
    dx = markers[0] - pose[:, 0].astype(np.float32)
    dy = markers[1] - pose[:, 1].astype(np.float32)
    return dx * dx + dy * dy


def misplace(xy: np.ndarray, yaw: np.ndarray, rows: np.ndarray, samples: list[ConditionSample],
             rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Markers (R, M, 2) xy units and (R, M) yaw rad of robots rows as laid by tape measure: each
    marker off by a normal error of its episode's placement_error_m (std, in each of x and y) and
    placement_error_deg (yaw)."""
    error_units = np.array([samples[r].placement_error_m for r in rows]) / C.UNIT_LENGTH_M
    error_rad = np.radians([samples[r].placement_error_deg for r in rows])
    xy = xy + error_units[:, None, None] * rng.standard_normal(xy.shape)
    yaw = yaw + error_rad[:, None] * rng.standard_normal(yaw.shape)
    return xy, yaw
