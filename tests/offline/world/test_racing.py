"""Racing in the simulator: a per-robot forward speed (through the limiter under conditions), the
finish line (offline/world/rules.py finish_crossing) and the lap clock (lap_time_s, distance_units)."""

from __future__ import annotations

import numpy as np
import pytest

from kobuki.kinematics import limit_acceleration
from offline.world.env import ArucoTrackEnv
from offline.world.parallel import ParallelBatchSim
from offline.world.rules import STEP_S, finish_crossing, finish_line
from offline.world.sim import BatchSim
from offline.world.track import build_track
from onboard import contract as C
from onboard.errors import ConfigError


def run_straight(
    v_units_s: float, finish: str, track: str = "0", conditions: str = "ideal", steps: int = 400
):
    """One robot from the centre start straight down `track` at v; every step's info."""
    sim = BatchSim(
        1, tracks=[track], starts="C", seed=0, autoreset=False, finish=finish, conditions=conditions
    )
    sim.reset(seed=0)
    infos = []
    for _ in range(steps):
        *_, info = sim.step(np.zeros(1), np.full(1, v_units_s))
        infos.append(info)
    return sim, infos


@pytest.mark.parametrize("v_units_s", [0.5, 0.7, C.RACE_MAX_SPEED_UNITS_S])
def test_a_straight_lap_takes_its_length_over_the_speed_and_finishes_once(v_units_s):
    sim, infos = run_straight(v_units_s, "line")
    length = sim.track(0).length  # the centre start is the centre line's start; the line at its end
    finished = np.array([i["finished"][0] for i in infos])
    assert finished.sum() == 1  # through the finish marker on the centre line: no crash, one crossing
    step = int(np.flatnonzero(finished)[0]) + 1
    assert (step - 1) * v_units_s * STEP_S <= length + 1e-9 <= step * v_units_s * STEP_S + 2e-9
    assert infos[step - 1]["lap_time_s"][0] == pytest.approx(length / v_units_s, rel=1e-9)
    assert infos[step - 1]["distance_units"][0] == pytest.approx(length, rel=1e-9)
    gained = np.array([i["progress_units"][0] for i in infos[:step]])  # along the centre line, to its end
    assert gained[:-1] == pytest.approx(v_units_s * STEP_S) and gained.sum() == pytest.approx(
        length, abs=1e-9
    )
    assert np.isnan(infos[step - 2]["lap_time_s"][0])
    assert not any(i["crashed"][0] or i["lost"][0] for i in infos)


def test_under_seen_the_run_ends_at_the_sight_of_the_finish_before_the_line():
    sim, infos = run_straight(0.5, "seen")
    end = next(k for k, i in enumerate(infos) if i["finished"][0])
    assert np.isnan(infos[end]["lap_time_s"][0])
    assert infos[end]["distance_units"][0] == pytest.approx((end + 1) * 0.5 * STEP_S, rel=1e-9)
    assert infos[end]["distance_units"][0] < sim.track(0).length


def test_the_speed_goes_through_the_limiter_under_lab():
    v_target = C.RACE_MAX_SPEED_UNITS_S
    _, infos = run_straight(v_target, "line", track="0x40", conditions="lab", steps=8)
    last, expected = 0.0, 0.0
    for info in infos:  # the robot moves at the mean of the limited command of the step and the last
        v, _ = limit_acceleration(
            (np.array([last]), np.zeros(1)), (np.array([v_target * C.UNIT_LENGTH_M]), np.zeros(1)), STEP_S
        )
        expected += 0.5 * (last + v[0]) / C.UNIT_LENGTH_M * STEP_S
        last = v[0]
        assert info["distance_units"][0] == pytest.approx(expected, rel=1e-9)
    assert expected < 8 * STEP_S * v_target  # the ramp costs distance: the limiter took part
    assert last == pytest.approx(v_target * C.UNIT_LENGTH_M)


@pytest.mark.parametrize("conditions", ["ideal", "lab"])
def test_the_constant_speed_given_explicitly_drives_exactly_as_none(conditions):
    runs = []
    for speed in (None, np.full(6, C.LINEAR_SPEED_UNITS_S)):
        sim = BatchSim(6, seed=4, conditions=conditions, track_noise=True)
        sim.reset(seed=2)
        rng = np.random.default_rng(0)
        out = [sim.step(rng.uniform(-0.4, 0.4, 6), speed) for _ in range(150)]
        runs.append((sim.poses, [o[1] for o in out], [o[4]["progress"] for o in out]))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(np.array(runs[0][1]), np.array(runs[1][1]))
    np.testing.assert_array_equal(np.array(runs[0][2]), np.array(runs[1][2]))


def test_a_crossing_counts_forward_within_the_line_and_once_armed():
    line = finish_line(build_track("0"))
    args = dict(
        point=line.point[None],
        forward=line.forward[None],
        half_length=np.array([line.half_length]),
        armed_s=np.array([line.armed_s]),
    )
    x = line.point[0]

    def crossing(x0, x1, y=0.0, s=None):
        s = np.array([line.armed_s + 1.0 if s is None else s])
        return finish_crossing(np.array([[x0, y]]), np.array([[x1, y]]), s, **args)[0]

    assert crossing(x - 0.3, x + 0.1) == pytest.approx(0.75)
    assert np.isnan(crossing(x + 0.1, x - 0.3))  # backwards
    assert np.isnan(crossing(x - 0.3, x - 0.1))  # short of it
    assert np.isnan(crossing(x - 0.3, x + 0.1, y=line.half_length + 0.01))  # beside the track
    assert np.isnan(crossing(x - 0.3, x + 0.1, s=line.armed_s - 0.5))  # the last pair not passed yet


def test_on_a_noisy_track_the_line_runs_through_the_moved_marker_across_the_track():
    for seed in range(5):
        clean, noisy = build_track("0"), build_track("0", noise=True, seed=seed)
        line, clean_line = finish_line(noisy), finish_line(clean)
        np.testing.assert_allclose(line.point, noisy.finish_xy)
        np.testing.assert_allclose(line.forward, clean_line.forward)  # along the track, as without noise
        x = line.point[0]
        s = np.array([line.armed_s + 1.0])
        crossed = finish_crossing(np.array([[x - 0.3, 0.0]]), np.array([[x + 0.1, 0.0]]), s, line.point[None],
                                  line.forward[None], np.array([line.half_length]), np.array([line.armed_s]))
        assert not np.isnan(crossed[0])


def test_on_the_oval_the_line_over_the_start_is_armed_only_at_the_laps_end():
    track = build_track("oval-acw")
    line = finish_line(track)
    assert line.armed_s == pytest.approx(track.pair_s[-1])
    assert line.armed_s > track.length - 4.0  # the lap's start, driven through at s ~ 3, never counts


def test_an_unknown_finish_rule_is_a_config_error():
    with pytest.raises(ConfigError, match="finish rule"):
        BatchSim(1, tracks=["0"], finish="flag")


def test_the_parallel_simulator_takes_the_speed_and_returns_the_lap_clock():
    kwargs = dict(tracks=["0", "45,0"], starts=["L", "C", "R"], finish="line", autoreset=False)
    v = np.linspace(0.3, C.RACE_MAX_SPEED_UNITS_S, 6)
    one = BatchSim(6, seed=1, **kwargs)
    one.reset(seed=1)
    with ParallelBatchSim(6, workers=2, seed=1, **kwargs) as two:
        two.reset(seed=1)
        for _ in range(60):
            a, b = one.step(np.zeros(6), v), two.step(np.zeros(6), v)
            for key in ("lap_time_s", "distance_units", "progress_units", "finished"):
                np.testing.assert_array_equal(a[4][key], b[4][key])
    going = ~(a[2] | a[3])  # robots whose run has not ended: each drove its own speed all along
    assert going.sum() >= 2
    assert a[4]["distance_units"][going] == pytest.approx(60 * STEP_S * v[going])


def test_the_race_env_maps_two_numbers_to_steering_and_speed():
    env = ArucoTrackEnv(track="0", start="C", action="race", finish="line")
    assert env.action_space.shape == (2,)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.0, 1.0], dtype=np.float32))
    assert info["distance_units"] == pytest.approx(C.RACE_MAX_SPEED_UNITS_S * STEP_S)
    _, _, _, _, info = env.step(np.array([0.0, -1.0], dtype=np.float32))  # -1: standing still
    assert info["distance_units"] == pytest.approx(C.RACE_MAX_SPEED_UNITS_S * STEP_S)
    with pytest.raises(ValueError, match="race"):
        ArucoTrackEnv(action="fly")
