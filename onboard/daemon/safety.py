"""Safety: a small pure state machine the daemon evaluates every cycle, before any motion.

Three modes. ``disarmed``: waiting for the operator (Kobuki button B0, or ``--autostart`` for the
first run). ``armed``: the base may move. ``stopped``: a stop condition fired; the base is held at
zero until B0 re-arms it. B1 disarms at any time. Buttons come in as presses since the previous
cycle (latched by the Kobuki driver from every 50 Hz packet), so a press shorter than a cycle counts,
and holding a button is one press. Every stop carries one reason, which the daemon logs.

The stop conditions, checked in this order so the reported reason is the most urgent one:

=================  =====================================================================
reason             condition
=================  =====================================================================
``policy_error``   the policy raised or returned a non-finite angular velocity
``link_lost``      the Kobuki link is not alive (no valid feedback packet lately)
``bumper``         a bumper is pressed
``cliff``          a cliff sensor fires
``wheel_drop``     a wheel is dropped (the robot was lifted or fell)
``camera_lost``    the camera reports it is lost
``frame_size``     the frame's size differs from the calibration's (its poses would be wrong)
``stale_frame``    no frame, or the newest frame is older than two control periods
``finish``         the finish marker (id 0) is detected, and counts (below): a finished run
``proximity``      the nearest detected marker is <= 0.5 units away (a crash in simulation)
``no_pair``        the 10th consecutive cycle without a marker pair (the simulator's watchdog)
=================  =====================================================================

The finish rule. On a closed track (the ovals) the finish marker stands 3 units past the lap's last
pair, which is just ahead of the start: it is in view from the start pose. So when the track's number
of pairs is known (``SafetyLimits.track_pairs``), the finish marker counts only once the run has had
one of the track's last pairs in view (both its markers in one frame, see
``runs.highest_pair_in_view``): a pair >= pairs - FINISH_MARGIN_PAIRS (pair k is ids 2k-1 and 2k).
Before that a visible id 0 is ignored: no stop (the state never contains it). The
pairs *in view* count, not the daemon's current pair (the lowest visible ids): at the end of a lap
the next lap's pairs 1 and 2 come into view ahead and become the current pair before the finish
marker does. Without a pair count (a single segment, an unknown track) the finish counts on sight.

The finish line (``SafetyLimits.finish_rule = "line"``, the daemon's ``run.finish``): instead of at the
sight, the run finishes on the cycle after the finish line (through the finish marker, across the
track) is crossed, as the lap estimate (onboard/daemon/laps.py, the finish rule above included) has
it: ``SafetyInputs.line_crossed``. The finish marker then marks the line and is no obstacle: the daemon
leaves it out of the proximity distance, and a cycle with it in view is a sight for the pair watchdog
(the home stretch has no pairs), as in the simulator's "line" rule (offline/world/rules.py). So is a
cycle after its last sight while the line is estimated ahead (``line_ahead``): the marker leaves the
camera's view about 1.2 units before the line, 12 cycles at the paper's 0.1 units per cycle, and the
watchdog would stop the robot short of it. That blind stretch is bounded by the marker's distance at
its last sight.

Besides those, ``disarmed`` (B1) and any reason the daemon itself requests with :func:`request_stop`
(``shutdown`` on SIGTERM/SIGINT, ``max_cycles``).

Pure: :func:`evaluate` maps (previous state, this cycle's inputs) to a new state and a verdict and
touches nothing, so every transition is testable without a robot.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from onboard import contract as C

DISARMED, ARMED, STOPPED = "disarmed", "armed", "stopped"

BUTTON_ARM = 0x01  # B0
BUTTON_DISARM = 0x02  # B1

# The finish counts once a pair >= pairs - FINISH_MARGIN_PAIRS was in view: the last pairs may be
# missed (occluded, too close to the frame's edge), the pairs before them are in view for many cycles.
FINISH_MARGIN_PAIRS = 3


@dataclass(frozen=True)
class SafetyLimits:
    """Thresholds; the defaults are the contract's (onboard/contract.py)."""

    period_s: float = 1.0 / C.CONTROL_RATE_HZ
    max_frame_age_periods: float = 2.0  # a frame older than this many periods is no observation
    crash_distance_units: float = C.CRASH_DISTANCE_UNITS
    pair_watchdog_steps: int = C.PAIR_WATCHDOG_STEPS
    track_pairs: int | None = None  # marker pairs of the track; None: unknown, the finish counts on sight
    finish_rule: str = "seen"  # "seen": finish at the sight; "line": at the finish line's crossing

    @property
    def max_frame_age_s(self) -> float:
        return self.max_frame_age_periods * self.period_s

    @property
    def finish_from_pair(self) -> int:
        """The pair that must have been in view before the finish marker counts (0: always counts)."""
        return 0 if self.track_pairs is None else max(0, self.track_pairs - FINISH_MARGIN_PAIRS)


@dataclass(frozen=True)
class SafetyInputs:
    """What one cycle observed. Sensor masks are the Kobuki's raw bit fields (0 = nothing)."""

    has_pair: bool
    finish_seen: bool
    nearest_distance_units: float  # inf when no marker is detected
    frame_age_s: float | None  # None: no frame at all
    camera_lost: bool
    link_alive: bool
    bumper: int = 0
    cliff: int = 0
    wheel_drop: int = 0
    pressed: int = 0  # buttons pressed since the previous cycle (B0 0x01, B1 0x02, B2 0x04)
    policy_error: str | None = None
    highest_pair_in_view: int = 0  # highest pair k with both markers (ids 2k-1, 2k) detected; 0: none
    frame_error: str | None = None  # the frame could not be used (its size differs from the calibration's)
    line_crossed: bool = False  # the finish line is behind the robot (onboard/daemon/laps.py estimate)
    line_ahead: bool = False  # the finish marker counted and its line is estimated still ahead


@dataclass(frozen=True)
class SafetyState:
    mode: str = DISARMED
    cycles_without_pair: int = 0  # consecutive armed cycles without a pair
    highest_pair_seen: int = 0  # highest pair in view since the run was armed (the finish rule)
    reason: str | None = None  # why the last stop happened (None before the first stop)
    detail: str | None = None  # e.g. the policy's error message, the frame age
    arm_requested: bool = False  # --autostart: arm on the first evaluation


@dataclass(frozen=True)
class Verdict:
    state: SafetyState
    move: bool  # the base may be sent this cycle's velocity
    armed_now: bool = False  # this cycle armed the base (a new run starts)
    stopped_now: str | None = None  # this cycle's stop reason (a run ends)


def initial_state(autostart: bool = False) -> SafetyState:
    return SafetyState(arm_requested=autostart)


def hazard(inputs: SafetyInputs, state: SafetyState, limits: SafetyLimits) -> tuple[str, str] | None:
    """The most urgent stop condition of this cycle as (reason, detail), or None.

    ``state`` is the armed state updated with this cycle's inputs (pair count, highest pair seen)."""
    if inputs.policy_error is not None:
        return "policy_error", inputs.policy_error
    if not inputs.link_alive:
        return "link_lost", "no valid Kobuki feedback"
    if inputs.bumper:
        return "bumper", f"mask 0x{inputs.bumper:02x}"
    if inputs.cliff:
        return "cliff", f"mask 0x{inputs.cliff:02x}"
    if inputs.wheel_drop:
        return "wheel_drop", f"mask 0x{inputs.wheel_drop:02x}"
    if inputs.camera_lost:
        return "camera_lost", "the camera reports lost"
    if inputs.frame_error is not None:
        return "frame_size", inputs.frame_error
    if inputs.frame_age_s is None:
        return "stale_frame", "no frame"
    if not inputs.frame_age_s <= limits.max_frame_age_s:  # also catches NaN
        return "stale_frame", f"frame {inputs.frame_age_s:.3f} s old"
    if limits.finish_rule == "line":
        if inputs.line_crossed:
            return "finish", "finish line crossed (odometry since the finish marker's last sight)"
    elif inputs.finish_seen and state.highest_pair_seen >= limits.finish_from_pair:
        seen = f" after pair {state.highest_pair_seen} of {limits.track_pairs}" if limits.track_pairs else ""
        return "finish", "finish marker seen" + seen
    if inputs.nearest_distance_units <= limits.crash_distance_units:
        return "proximity", f"marker {inputs.nearest_distance_units:.2f} units away"
    if state.cycles_without_pair >= limits.pair_watchdog_steps:
        return "no_pair", f"{state.cycles_without_pair} cycles without a marker pair"
    return None


def evaluate(state: SafetyState, inputs: SafetyInputs, limits: SafetyLimits = SafetyLimits()) -> Verdict:
    """One cycle: buttons first (B1 disarms, B0 or a pending autostart arms), then the stop conditions.

    B1 wins over a B0 pressed in the same cycle."""
    was_armed = state.mode == ARMED

    if inputs.pressed & BUTTON_DISARM:
        state = replace(state, mode=DISARMED, arm_requested=False)
        if was_armed:
            state = replace(state, reason="disarmed", detail="button B1")
            return Verdict(state, move=False, stopped_now="disarmed")
        return Verdict(state, move=False)

    armed_now = False
    if state.mode != ARMED and (inputs.pressed & BUTTON_ARM or state.arm_requested):
        state = replace(state, mode=ARMED, arm_requested=False, cycles_without_pair=0, highest_pair_seen=0)
        armed_now = True
    if state.mode != ARMED:
        return Verdict(state, move=False)

    sight = inputs.has_pair or (limits.finish_rule == "line" and (inputs.finish_seen or inputs.line_ahead))
    state = replace(
        state,
        cycles_without_pair=0 if sight else state.cycles_without_pair + 1,
        highest_pair_seen=max(state.highest_pair_seen, inputs.highest_pair_in_view),
    )
    found = hazard(inputs, state, limits)
    if found is None:
        return Verdict(state, move=True, armed_now=armed_now)
    reason, detail = found
    state = replace(state, mode=STOPPED, reason=reason, detail=detail)
    return Verdict(state, move=False, armed_now=armed_now, stopped_now=reason)


def request_stop(state: SafetyState, reason: str, detail: str | None = None) -> Verdict:
    """A stop the daemon asks for itself (``shutdown``, ``max_cycles``); reported only when armed."""
    was_armed = state.mode == ARMED
    state = replace(state, mode=STOPPED if was_armed else state.mode, arm_requested=False)
    if not was_armed:
        return Verdict(state, move=False)
    state = replace(state, reason=reason, detail=detail)
    return Verdict(state, move=False, stopped_now=reason)
