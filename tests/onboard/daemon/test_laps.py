"""The robot's lap estimate: the last sight of a marker plus the odometry driven since."""

from __future__ import annotations

import pytest

from onboard.daemon.laps import LapTracker

UNIT_M = 0.85


def drive(tracker, sights, speed_m_s=0.5, period_s=0.2, first=0):
    """Feed cycles first, first + 1, ... along a straight line at ``speed_m_s`` from x = 0 at t = 10 s;
    ``sights[i]`` are the detections of the i-th cycle fed."""
    for i, detections in enumerate(sights, start=first):
        x = i * speed_m_s * period_s
        tracker.update(10.0 + i * period_s, detections, [x, 0.0, 0.0, speed_m_s, 0.0])


def test_the_finish_line_is_crossed_where_the_odometry_reaches_the_finish_markers_last_distance():
    tracker = LapTracker(UNIT_M, pairs=None)
    # the finish marker 1 unit ahead at cycle 2 (0.2 m driven): the line at 0.2 + 0.85 m, i.e. 2.1 s
    drive(tracker, [[], [], [(0, 0.1, 1.0)]] + [[]] * 20)
    lap = tracker.lap()
    assert tracker.line_crossed and lap.extrapolated_m == 0.0
    assert lap.distance_m == pytest.approx(0.2 + UNIT_M)
    assert lap.time_s == pytest.approx((0.2 + UNIT_M) / 0.5)
    assert lap.avg_speed_m_s == pytest.approx(0.5)


def test_a_run_that_stops_at_the_first_sight_has_the_rest_extrapolated_at_its_last_speed():
    tracker = LapTracker(UNIT_M, pairs=None)
    drive(tracker, [[], [], [], [(0, 0.0, 8.0)]])
    lap = tracker.lap()
    assert not tracker.line_crossed and lap.extrapolated_m == pytest.approx(8.0 * UNIT_M)
    assert lap.time_s == pytest.approx(0.6 + 8.0 * UNIT_M / 0.5)


def test_the_finish_marker_counts_only_after_one_of_the_last_pairs_was_in_view():
    tracker = LapTracker(UNIT_M, pairs=10)
    start = [(0, 0.0, 3.0), (5, -1.0, 2.0), (6, 1.0, 2.0)]  # an oval's start: the finish in view
    drive(tracker, [start] + [[]] * 40)
    assert tracker.lap() is None and not tracker.line_crossed
    tracker = LapTracker(UNIT_M, pairs=10)
    end = [(0, 0.0, 3.0), (13, -1.0, 1.0), (14, 1.0, 1.0)]  # pair 7 = 10 - 3 in view
    drive(tracker, [start, end] + [[]] * 40)
    assert tracker.line_crossed and tracker.lap().distance_m == pytest.approx(0.1 + 3.0 * UNIT_M)


def test_pairs_count_once_they_went_behind_and_misread_ids_do_not_count():
    tracker = LapTracker(UNIT_M, pairs=15)
    ahead = [(1, -1.0, 1.0), (2, 1.0, 1.2), (4, 1.0, 2.0), (771, 0.3, 6.0)]  # pair 1, half of 2, a misread
    drive(tracker, [ahead] + [[]] * 6)  # 0.6 m: less than pair 1's 1.1 units (0.935 m)
    assert tracker.pairs_passed == 0
    drive(tracker, [[]] * 6, first=7)
    assert tracker.passed == {1}  # 1.2 m driven: pair 1 is behind, pair 2 (1.7 m) is not
    drive(tracker, [[]] * 6, first=13)
    assert tracker.passed == {1, 2} and tracker.distance_m == pytest.approx(1.8)


def test_a_sight_counts_from_where_its_frame_was_captured_not_from_the_cycle():
    late, prompt = LapTracker(UNIT_M), LapTracker(UNIT_M)
    for i in range(12):  # 0.1 m per cycle; the finish 1 unit ahead in cycle 2's frame
        odometry = [0.1 * i, 0.0, 0.0, 0.5, 0.0]
        sight = [(0, 0.0, 1.0)] if i == 2 else []
        late.update(0.2 * i, sight, odometry, captured_t=0.2 * i - 0.1)  # captured half a cycle earlier
        prompt.update(0.2 * i, sight, odometry)
    assert prompt.lap().distance_m == pytest.approx(0.2 + UNIT_M)
    assert late.lap().distance_m == pytest.approx(0.15 + UNIT_M)  # 0.05 m driven while it travelled
    assert late.lap().time_s == pytest.approx(prompt.lap().time_s - 0.1)
