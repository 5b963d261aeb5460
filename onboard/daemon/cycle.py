"""What one control cycle passes from step to step: what it perceived, what it decided, and its stopwatch.

The daemon (onboard/daemon/loop.py) runs a cycle as ``perceive -> decide -> act``: ``Perception`` is
perceive's result, ``Decision`` decide's (the policy asked through :func:`policy_command`), and act
turns both into the cycle's ``CycleRecord`` (onboard/daemon/fieldlog.py), its stage times from the
``Stopwatch`` the three share.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from onboard.camera.frames import Frame
from onboard.daemon import safety
from onboard.daemon.fieldlog import CurrentPair, StageTimings
from onboard.perception.detect import Detection


@dataclass(frozen=True)
class Perception:
    """What a cycle saw: the frame, its markers and the simulator's reading of them (arrays of one row)."""

    now_s: float  # clock time the frame was taken from the camera
    frame: Frame | None
    frame_error: str | None  # why the frame is unusable; no detections then
    detections: list[Detection]
    state: np.ndarray  # (1, OBS_SIZE) float32, the policy's observation
    theta: np.ndarray  # (1,) heading error to the pair's midpoint, rad
    has_pair: np.ndarray  # (1,) bool
    pair: CurrentPair | None
    reward: float
    finish_seen: bool
    nearest_units: float  # distance to the nearest marker; inf with none

    @property
    def frame_age_s(self) -> float | None:
        return None if self.frame is None else self.now_s - self.frame.t


@dataclass(frozen=True)
class Decision:
    """What a cycle decided: the policy's angular velocity, the safety machine's verdict, what to send."""

    w_policy_rad_s: float  # 0 when the policy failed
    inputs: safety.SafetyInputs
    verdict: safety.Verdict
    feedback: tuple | None  # the driver's newest (BasicSensorData, received at, driver clock s)
    v_m_s: float  # the velocity to send: forward, m/s
    w_rad_s: float  # angular, rad/s (0, 0 unless the verdict lets the base move)


def policy_command(policy, state: np.ndarray, theta: np.ndarray, has_pair) -> tuple[float, float, str | None]:
    """The policy's (angular velocity rad/s, speed units/s) for a one-row state and None, or (0, 0, the
    error) for any failure: the contract's mapping of its output (``Policy.command``), so a policy of
    contract version 1 gives its constant training speed and a racing policy its own."""
    try:
        w, v = policy.command(state, theta, has_pair=has_pair)
        w = float(np.asarray(w, dtype=np.float64).reshape(-1)[0])
        v = float(np.asarray(v, dtype=np.float64).reshape(-1)[0])
    except Exception as exc:  # any failure of the policy is a safety stop, not a crash
        return 0.0, 0.0, f"{type(exc).__name__}: {exc}"
    if not math.isfinite(w):
        return 0.0, 0.0, f"non-finite angular velocity {w}"
    if not math.isfinite(v):
        return 0.0, 0.0, f"non-finite speed {v}"
    return w, v, None


class Stopwatch:
    """A cycle's stage times: time.perf_counter between laps, and process CPU time over the whole."""

    def __init__(self):
        self.start = self.last = time.perf_counter()
        self.cpu_start = time.process_time()
        self.laps_ms: dict[str, float] = {}

    def lap(self, stage: str) -> None:
        now = time.perf_counter()
        self.laps_ms[stage] = (now - self.last) * 1e3
        self.last = now

    def timings(self) -> StageTimings:
        """The laps so far (capture, detect, state, policy, command), their total and the CPU time, ms."""
        cpu_ms = (time.process_time() - self.cpu_start) * 1e3
        return StageTimings(**self.laps_ms, total=(self.last - self.start) * 1e3, cpu=cpu_ms)
