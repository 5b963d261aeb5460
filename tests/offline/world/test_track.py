"""Track geometry against the original implementation's layout (shared/reference/original-code.md)."""

import math

import numpy as np
import pytest

from offline.world.track import (
    NAMED_SPECS,
    TWO_SEGMENT_SPECS,
    TrackSpecError,
    build_track,
    parse_spec,
    random_two_segment_spec,
)
from onboard import contract as C
from onboard.errors import RacerError

# The reference table: angle -> (pairs on the arc, angular step in degrees, straight pairs after).
REFERENCE = {
    15: (3, 5.0, 12),
    30: (4, 7.5, 11),
    45: (6, 7.5, 9),
    60: (7, 60 / 7, 8),
    75: (8, 9.375, 7),
    90: (10, 9.0, 5),
}


def circle_centre(p1, p2, p3):
    """Centre of the circle through three points."""
    (ax, ay), (bx, by), (cx, cy) = p1, p2, p3
    d = 2 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    ux = ((ax**2 + ay**2) * (by - cy) + (bx**2 + by**2) * (cy - ay) + (cx**2 + cy**2) * (ay - by)) / d
    uy = ((ax**2 + ay**2) * (cx - bx) + (bx**2 + by**2) * (ax - cx) + (cx**2 + cy**2) * (bx - ax)) / d
    return np.array([ux, uy])


def pair_xy(track, k):
    """(left, right) marker positions of pair k (1-based)."""
    return track.marker_xy[2 * k - 2], track.marker_xy[2 * k - 1]


@pytest.mark.parametrize("angle", sorted(REFERENCE))
@pytest.mark.parametrize("sign", [-1, 1])
def test_turn_segments_follow_the_reference_table(angle, sign):
    n_arc, step_deg, n_straight = REFERENCE[angle]
    track = build_track(str(sign * angle))
    assert track.num_pairs == 15 == n_arc + n_straight
    assert track.segments[0].arc_pairs == n_arc
    mids = track.pair_midpoints
    centre = circle_centre(mids[0], mids[1], mids[2])
    # Left turns curve about a centre on the left (+y), right turns on the right.
    assert np.sign(centre[1]) == (1 if sign < 0 else -1)
    inner, outer = (0, 1) if sign < 0 else (1, 0)  # the inner edge: left (odd) on a left turn
    for k in range(1, n_arc + 1):
        pair = pair_xy(track, k)
        assert np.linalg.norm(mids[k - 1] - centre) == pytest.approx(11.0, abs=1e-9)
        assert np.linalg.norm(pair[inner] - centre) == pytest.approx(10.0, abs=1e-9)
        assert np.linalg.norm(pair[outer] - centre) == pytest.approx(12.0, abs=1e-9)
    # Consecutive arc pairs are one angular step apart; the first straight pair sits at the arc's end.
    angles = [math.atan2(*(mids[k] - centre)[::-1]) for k in range(n_arc + 1)]
    steps = np.degrees(np.abs(np.diff(np.unwrap(angles))))
    np.testing.assert_allclose(steps, step_deg, atol=1e-9)
    # The straight after the arc: 1 unit apart, along the exit heading (turned by the full angle).
    exit_dir = np.array([math.cos(math.radians(-sign * angle)), math.sin(math.radians(-sign * angle))])
    straight = mids[n_arc:]
    np.testing.assert_allclose(np.diff(straight, axis=0), np.tile(exit_dir, (n_straight - 1, 1)), atol=1e-9)


def test_straight_segment_and_first_pair_one_unit_after_the_origin():
    track = build_track("straight")
    np.testing.assert_allclose(track.pair_midpoints, [[k, 0.0] for k in range(1, 16)])
    for k in range(1, 16):
        left, right = pair_xy(track, k)
        np.testing.assert_allclose(left, [k, 1.0])
        np.testing.assert_allclose(right, [k, -1.0])
    assert track.start_pose("C") == (0.0, 0.0, 0.0)
    assert track.start_pose("L") == (0.0, 0.5, 0.0)
    assert track.start_pose("R") == (0.0, -0.5, 0.0)


@pytest.mark.parametrize("width, offset", [(2.5, 0.5), (2.0, 0.5), (1.75, 0.375), (1.5, 0.25), (1.0, 0.0)])
def test_offset_starts_keep_the_crash_distance_from_pair_one_on_narrow_tracks(width, offset):
    track = build_track("straight", width=width)
    assert track.start_pose("L") == (0.0, offset, 0.0)
    assert track.start_pose("R") == (0.0, -offset, 0.0)
    # Driving straight on from an offset start passes pair 1's near marker no closer than the crash distance.
    for start in "LR":
        gap = np.abs(track.marker_xy[:2, 1] - track.start_pose(start)[1]).min()
        assert gap >= C.CRASH_DISTANCE_UNITS - 1e-12


def test_ids_count_along_the_chained_track_with_the_finish_last():
    track = build_track("-45,30")
    assert track.num_pairs == 30
    np.testing.assert_array_equal(track.marker_ids[:-1], np.arange(1, 61))
    assert track.marker_ids[-1] == 0
    # Odd ids on the left of the local direction, even ids on the right.
    tangent = np.gradient(track.pair_midpoints, axis=0)
    for k in range(1, 31):
        left, right = pair_xy(track, k)
        mid = track.pair_midpoints[k - 1]
        tx, ty = tangent[k - 1]
        assert tx * (left - mid)[1] - ty * (left - mid)[0] > 0 > tx * (right - mid)[1] - ty * (right - mid)[0]
        assert np.linalg.norm(left - right) == pytest.approx(2.0)
    # Segment 2 starts at pair 16 (ids 31, 32), 1 unit after the centre of pair 15, along the turned heading.
    heading = math.radians(45)
    np.testing.assert_allclose(
        track.pair_midpoints[15], track.pair_midpoints[14] + [math.cos(heading), math.sin(heading)], atol=1e-9
    )


def test_finish_marker_on_the_centre_line_three_units_past_the_last_pair():
    for spec in ("0", "90", "-60,15", "0x5,-135@6x20,60@14"):
        track = build_track(spec)
        last = track.pair_midpoints[-1]
        d = track.finish_xy - last
        assert np.linalg.norm(d) == pytest.approx(3.0)
        assert track.deviation(track.finish_xy) == pytest.approx(0.0, abs=1e-9)
        np.testing.assert_allclose(track.centerline[-1], track.finish_xy)


def test_marker_faces_look_back_turned_twenty_degrees_inward_and_heights_alternate():
    track = build_track("straight")
    yaw = np.degrees(track.marker_normal_yaw)
    np.testing.assert_allclose(np.mod(yaw[0:-1:2], 360), 200.0)  # left: back (180) turned toward -y
    np.testing.assert_allclose(np.mod(yaw[1:-1:2], 360), 160.0)  # right: back turned toward +y
    heights = track.marker_height[:-1].reshape(-1, 2)
    assert np.all(heights[:, 0] == heights[:, 1])
    np.testing.assert_array_equal(heights[:, 0], [0.1 if k % 2 else 0.5 for k in range(1, 16)])


def test_the_ovals_have_90_pairs_and_close_on_themselves():
    for name, turn_sign in (("oval-acw", 1), ("oval-cw", -1)):
        track = build_track(name)
        assert track.num_pairs == 90
        assert sorted(track.marker_ids[:-1]) == list(range(1, 181))
        # The last pair stands where the track began, and the track ends heading the way it started.
        np.testing.assert_allclose(track.pair_midpoints[-1], [0.0, 0.0], atol=1e-9)
        last_dir = track.centerline[-1] - track.centerline[-2]
        assert math.atan2(last_dir[1], last_dir[0]) == pytest.approx(0.0, abs=1e-9)
        # Anti-clockwise laps keep the track on the left (positive signed area).
        x, y = track.pair_midpoints.T
        area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
        assert np.sign(area) == turn_sign


def test_the_169_two_segment_tracks_are_distinct():
    assert len(TWO_SEGMENT_SPECS) == 169 == len(set(TWO_SEGMENT_SPECS))
    layouts = {build_track(spec).marker_xy.round(6).tobytes() for spec in TWO_SEGMENT_SPECS}
    assert len(layouts) == 169
    rng = np.random.default_rng(0)
    assert {random_two_segment_spec(rng) for _ in range(3000)} == set(TWO_SEGMENT_SPECS)


def test_the_arc_rule_is_extended_beyond_90_degrees_and_options_apply():
    assert [s.arc_pairs for s in parse_spec("105,120,135,165,180")] == [11, 12, 14, 15, 15]
    assert parse_spec("-135@6x20")[0].arc_pairs == 14
    track = build_track("-135@6x20")
    assert track.num_pairs == 20
    centre = circle_centre(*track.pair_midpoints[:3])
    assert np.linalg.norm(track.marker_xy[0] - centre) == pytest.approx(6.0)  # left is inner on a left turn
    wide = build_track("straight", width=3.0)
    np.testing.assert_allclose(wide.marker_xy[:2], [[1, 1.5], [1, -1.5]])
    assert build_track("0x5").num_pairs == 5


def test_named_specs_expand():
    assert [s.angle_deg for s in parse_spec("oval-acw")] == [-90, -90, 0, -90, -90, 0]
    assert [s.angle_deg for s in parse_spec("oval-cw")] == [90, 90, 0, 90, 90, 0]
    assert [s.angle_deg for s in parse_spec("left,straight,right")] == [-90, 0, 90]
    assert set(NAMED_SPECS) == {"left", "straight", "right", "oval-acw", "oval-cw"}


@pytest.mark.parametrize(
    ("spec", "names"),
    [
        ("90,abc", "'abc'"),
        ("90,,0", "''"),
        ("-200", "'-200'"),
        ("90@0", "'90@0'"),
        ("0x0", "'0x0'"),
        ("", "empty"),
        ("0x400,0x100", "ids up to 1000"),
    ],
)
def test_bad_specs_name_the_bad_part(spec, names):
    with pytest.raises(TrackSpecError) as err:
        build_track(spec)
    assert names in str(err.value)
    assert isinstance(err.value, RacerError) and isinstance(err.value, ValueError)


def test_noise_is_bounded_and_seeded():
    base = build_track("-90,45")
    a = build_track("-90,45", noise=True, seed=3)
    b = build_track("-90,45", noise=True, seed=3)
    c = build_track("-90,45", noise=True, seed=4)
    np.testing.assert_array_equal(a.marker_xy, b.marker_xy)
    assert not np.array_equal(a.marker_xy, c.marker_xy)
    shift = np.abs(a.marker_xy - base.marker_xy)
    assert shift.max() <= 0.05 and shift.max() > 0.03
    turn = np.abs(np.angle(np.exp(1j * (a.marker_normal_yaw - base.marker_normal_yaw))))
    assert turn.max() <= math.radians(15) + 1e-12 and turn.max() > math.radians(10)
    np.testing.assert_array_equal(a.pair_midpoints, base.pair_midpoints)  # geometry for evaluation stays


def test_progress_and_deviation_along_the_centre_line():
    track = build_track("90,-30")
    assert track.progress(track.start_pose("C")[:2]) == 0.0
    np.testing.assert_allclose(track.progress(track.pair_midpoints), np.arange(1, 31) / 30)
    # Between pairs k and k+1 progress is k / P; after the last pair, 1.
    halfway = 0.5 * (track.pair_midpoints[4] + track.pair_midpoints[5])
    assert track.progress(halfway) == pytest.approx(5 / 30)
    assert track.progress(track.finish_xy) == 1.0
    # Deviation: the lateral distance from the continuous line (zero on it, even between pairs).
    assert track.deviation(track.centerline).max() < 1e-9
    tangent = track.pair_midpoints[3] - track.pair_midpoints[2]
    normal = np.array([-tangent[1], tangent[0]]) / np.linalg.norm(tangent)
    assert track.deviation(track.pair_midpoints[2] + 0.4 * normal) == pytest.approx(0.4, abs=1e-3)
    assert track.deviation(np.zeros((3, 4, 2))).shape == (3, 4)
    # Progress never decreases along the centre line.
    assert np.all(np.diff(track.progress(track.centerline)) >= 0)
