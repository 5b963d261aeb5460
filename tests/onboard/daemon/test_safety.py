"""The safety state machine (onboard/daemon/safety.py): arming, every stop reason, holding, re-arming."""

import math
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard import contract as C
from onboard.daemon import safety as S

CLEAR = S.SafetyInputs(
    has_pair=True,
    finish_seen=False,
    nearest_distance_units=2.0,
    frame_age_s=0.03,
    camera_lost=False,
    link_alive=True,
)


def armed() -> S.SafetyState:
    return S.evaluate(S.initial_state(autostart=True), CLEAR).state


def test_disarmed_until_b0_is_pressed_then_moves():
    state = S.initial_state()
    for _ in range(3):
        verdict = S.evaluate(state, CLEAR)
        assert not verdict.move and verdict.state.mode == S.DISARMED
        state = verdict.state
    verdict = S.evaluate(state, replace(CLEAR, pressed=S.BUTTON_ARM))
    assert verdict.move and verdict.armed_now and verdict.state.mode == S.ARMED
    # another B0 press while armed is not a new run
    verdict = S.evaluate(verdict.state, replace(CLEAR, pressed=S.BUTTON_ARM))
    assert verdict.move and not verdict.armed_now
    # no press, no change: the button's level is not an input
    verdict = S.evaluate(verdict.state, CLEAR)
    assert verdict.move and verdict.state.mode == S.ARMED


def test_autostart_arms_on_the_first_evaluation_only():
    verdict = S.evaluate(S.initial_state(autostart=True), CLEAR)
    assert verdict.armed_now and verdict.move
    stopped = S.evaluate(verdict.state, replace(CLEAR, finish_seen=True))
    assert stopped.stopped_now == "finish"
    assert not S.evaluate(stopped.state, CLEAR).move  # autostart does not re-arm


@pytest.mark.parametrize(
    "change, reason",
    [
        ({"policy_error": "RuntimeError: boom"}, "policy_error"),
        ({"link_alive": False}, "link_lost"),
        ({"bumper": 0x02}, "bumper"),
        ({"cliff": 0x04}, "cliff"),
        ({"wheel_drop": 0x01}, "wheel_drop"),
        ({"camera_lost": True}, "camera_lost"),
        ({"frame_error": "frame is 848x480 but the calibration is for 640x480"}, "frame_size"),
        ({"frame_age_s": None}, "stale_frame"),
        ({"frame_age_s": 2.01 / C.CONTROL_RATE_HZ}, "stale_frame"),
        ({"frame_age_s": math.nan}, "stale_frame"),
        ({"finish_seen": True}, "finish"),
        ({"nearest_distance_units": C.CRASH_DISTANCE_UNITS}, "proximity"),
    ],
)
def test_each_condition_stops_at_once_with_its_reason_and_holds(change, reason):
    verdict = S.evaluate(armed(), replace(CLEAR, **change))
    assert not verdict.move and verdict.stopped_now == reason
    assert verdict.state.mode == S.STOPPED and verdict.state.reason == reason and verdict.state.detail
    # the condition clears: still held at zero, no new stop reported
    held = S.evaluate(verdict.state, CLEAR)
    assert not held.move and held.stopped_now is None and held.state.reason == reason
    # B0 re-arms
    rearmed = S.evaluate(held.state, replace(CLEAR, pressed=S.BUTTON_ARM))
    assert rearmed.move and rearmed.armed_now


def test_frame_of_exactly_two_periods_is_still_an_observation():
    assert S.evaluate(armed(), replace(CLEAR, frame_age_s=2.0 / C.CONTROL_RATE_HZ)).move


def test_pair_watchdog_stops_on_exactly_the_tenth_cycle_without_a_pair():
    state = armed()
    for n in range(1, C.PAIR_WATCHDOG_STEPS):
        verdict = S.evaluate(state, replace(CLEAR, has_pair=False))
        assert verdict.move, n
        assert verdict.state.cycles_without_pair == n
        state = verdict.state
    verdict = S.evaluate(state, replace(CLEAR, has_pair=False))
    assert verdict.stopped_now == "no_pair" and not verdict.move


def test_a_pair_resets_the_watchdog_count():
    state = armed()
    for _ in range(C.PAIR_WATCHDOG_STEPS - 1):
        state = S.evaluate(state, replace(CLEAR, has_pair=False)).state
    state = S.evaluate(state, CLEAR).state
    assert state.cycles_without_pair == 0
    for _ in range(C.PAIR_WATCHDOG_STEPS - 1):
        verdict = S.evaluate(state, replace(CLEAR, has_pair=False))
        assert verdict.move
        state = verdict.state


def test_the_most_urgent_reason_wins():
    verdict = S.evaluate(armed(), replace(CLEAR, finish_seen=True, bumper=1, link_alive=False))
    assert verdict.stopped_now == "link_lost"


def test_b1_disarms_a_moving_robot_and_b0_does_not_arm_while_b1_is_pressed():
    verdict = S.evaluate(armed(), replace(CLEAR, pressed=S.BUTTON_DISARM))
    assert verdict.stopped_now == "disarmed" and verdict.state.mode == S.DISARMED and not verdict.move
    both = S.evaluate(S.initial_state(), replace(CLEAR, pressed=S.BUTTON_ARM | S.BUTTON_DISARM))
    assert not both.move and both.state.mode == S.DISARMED


def test_arming_into_a_hazard_reports_the_hazard():
    verdict = S.evaluate(S.initial_state(), replace(CLEAR, pressed=S.BUTTON_ARM, bumper=1))
    assert verdict.armed_now and verdict.stopped_now == "bumper" and not verdict.move


OVAL = S.SafetyLimits(track_pairs=90)  # the finish counts from pair 87 on


def test_with_the_pair_count_known_the_finish_counts_only_after_the_last_pairs_were_in_view():
    state = S.evaluate(S.initial_state(autostart=True), CLEAR, OVAL).state
    for in_view in (6, 40, 86):  # the lap: the finish marker in view at the start and across the infield
        verdict = S.evaluate(state, replace(CLEAR, finish_seen=True, highest_pair_in_view=in_view), OVAL)
        assert verdict.move and verdict.stopped_now is None
        state = verdict.state
    # a pair >= 87 in view, then only the next lap's first pairs: the finish counts from then on
    state = S.evaluate(state, replace(CLEAR, highest_pair_in_view=87), OVAL).state
    verdict = S.evaluate(state, replace(CLEAR, finish_seen=True, highest_pair_in_view=2), OVAL)
    assert verdict.stopped_now == "finish" and not verdict.move
    assert verdict.state.detail == "finish marker seen after pair 87 of 90"


def test_the_pairs_seen_start_again_with_each_run():
    state = S.evaluate(S.initial_state(autostart=True), replace(CLEAR, highest_pair_in_view=90), OVAL).state
    state = S.evaluate(state, replace(CLEAR, pressed=S.BUTTON_DISARM), OVAL).state
    # seen while disarmed: not part of any run
    state = S.evaluate(state, replace(CLEAR, highest_pair_in_view=90), OVAL).state
    verdict = S.evaluate(state, replace(CLEAR, pressed=S.BUTTON_ARM, finish_seen=True), OVAL)
    assert verdict.armed_now and verdict.move and verdict.state.highest_pair_seen == 0


def test_without_a_pair_count_the_finish_counts_on_sight():
    assert S.evaluate(armed(), replace(CLEAR, finish_seen=True)).stopped_now == "finish"
    short = S.SafetyLimits(track_pairs=2)  # fewer pairs than the margin: any run counts
    assert S.evaluate(armed(), replace(CLEAR, finish_seen=True), short).stopped_now == "finish"


def test_requested_stop_is_a_run_end_only_when_armed():
    verdict = S.request_stop(armed(), "shutdown")
    assert verdict.stopped_now == "shutdown" and verdict.state.mode == S.STOPPED
    assert S.request_stop(S.initial_state(), "shutdown").stopped_now is None


inputs_strategy = st.builds(
    S.SafetyInputs,
    has_pair=st.booleans(),
    finish_seen=st.sampled_from([False] * 5 + [True]),
    nearest_distance_units=st.sampled_from([math.inf, 3.0, 0.6, 0.5, 0.2]),
    frame_age_s=st.sampled_from([0.01, 0.03, 0.39, 0.41, None]),
    camera_lost=st.sampled_from([False] * 7 + [True]),
    link_alive=st.sampled_from([True] * 7 + [False]),
    bumper=st.sampled_from([0] * 7 + [1]),
    cliff=st.sampled_from([0] * 7 + [4]),
    wheel_drop=st.sampled_from([0] * 7 + [2]),
    pressed=st.sampled_from([0, 0, 0, S.BUTTON_ARM, S.BUTTON_DISARM, S.BUTTON_ARM | S.BUTTON_DISARM]),
    policy_error=st.sampled_from([None] * 7 + ["boom"]),
    highest_pair_in_view=st.sampled_from([0, 3, 12, 15]),
    frame_error=st.sampled_from([None] * 7 + ["848x480"]),
)


@settings(max_examples=200, deadline=None)
@given(st.booleans(), st.lists(inputs_strategy, min_size=1, max_size=40), st.sampled_from([None, 15]))
def test_never_moves_into_a_hazard_and_never_after_a_stop_without_a_new_b0_press(autostart, sequence, pairs):
    limits = S.SafetyLimits(track_pairs=pairs)
    state = S.initial_state(autostart)
    may_move = autostart  # an arming event has happened since the last stop
    for inputs in sequence:
        verdict = S.evaluate(state, inputs, limits)
        if inputs.pressed & S.BUTTON_DISARM:
            may_move = False
        elif inputs.pressed & S.BUTTON_ARM:
            may_move = True
        if verdict.move:
            assert may_move
            assert S.hazard(inputs, verdict.state, limits) is None
        if verdict.stopped_now:
            assert verdict.state.reason == verdict.stopped_now and not verdict.move
            may_move = False
        state = verdict.state


LINE = S.SafetyLimits(finish_rule="line")


def test_under_the_line_rule_the_finish_is_the_lines_crossing_not_the_markers_sight():
    seen = S.evaluate(armed(), replace(CLEAR, finish_seen=True), LINE)
    assert seen.move and seen.stopped_now is None
    crossed = S.evaluate(seen.state, replace(CLEAR, line_crossed=True), LINE)
    assert crossed.stopped_now == "finish" and "finish line crossed" in crossed.state.detail
    # the paper's rule ignores the crossing input and stops at the sight
    assert S.evaluate(armed(), replace(CLEAR, line_crossed=True)).move


def test_under_the_line_rule_the_finish_marker_in_view_is_a_sight_for_the_pair_watchdog():
    home_stretch = replace(CLEAR, has_pair=False, finish_seen=True)
    state = armed()
    for _ in range(3 * C.PAIR_WATCHDOG_STEPS):
        verdict = S.evaluate(state, home_stretch, LINE)
        assert verdict.move
        state = verdict.state
    for _ in range(C.PAIR_WATCHDOG_STEPS - 1):
        state = S.evaluate(state, replace(home_stretch, finish_seen=False), LINE).state
    assert S.evaluate(state, replace(home_stretch, finish_seen=False), LINE).stopped_now == "no_pair"


def test_under_the_line_rule_the_line_estimated_ahead_keeps_the_watchdog_off_until_it_is_crossed():
    blind = replace(CLEAR, has_pair=False, line_ahead=True)
    state = armed()
    for _ in range(2 * C.PAIR_WATCHDOG_STEPS):
        verdict = S.evaluate(state, blind, LINE)
        assert verdict.move
        state = verdict.state
    assert S.evaluate(state, replace(blind, line_crossed=True), LINE).stopped_now == "finish"
    assert S.evaluate(armed(), blind).move  # the paper's rule: no such input
