"""A speed scale (the paper's real robot ran at 0.5 of its simulated speed): the simulator and the
daemon scale v and w by one rule (onboard/daemon/speeds.py scale_command), the episode's cycle limit
stretches with it, and racer evaluate records it and refuses a scale outside (0, 2]."""

from __future__ import annotations

import json

import numpy as np
import pytest

from offline.world.conditions import FULL_SPEED_M_S, Dynamics
from offline.world.sim import BatchSim
from onboard import contract as C
from onboard.cli import main as racer
from onboard.daemon.speeds import episode_cycles, scale_command


def drive(scale: float, conditions: str, w_rad_s: float, steps: int) -> np.ndarray:
    sim = BatchSim(1, tracks=["0x40"], starts="C", camera="paper", seed=0, conditions=conditions,
                   speed_scale=scale, autoreset=False)
    sim.reset(seed=0)
    start = sim.poses[0]
    for _ in range(steps):
        sim.step(np.array([w_rad_s]))
    return sim.poses[0] - start


@pytest.mark.parametrize("scale", [0.5, 0.75])
def test_the_ideal_world_at_a_scale_moves_v_and_w_times_the_scale(scale):
    full, scaled = drive(1.0, "ideal", 0.0, 10), drive(scale, "ideal", 0.0, 10)
    assert scaled[0] == pytest.approx(scale * full[0], rel=1e-9)
    assert full[0] == pytest.approx(10 * C.LINEAR_SPEED_UNITS_S / C.CONTROL_RATE_HZ, rel=1e-9)
    turned_full, turned = drive(1.0, "ideal", 0.2, 5)[2], drive(scale, "ideal", 0.2, 5)[2]
    assert turned == pytest.approx(scale * turned_full, rel=1e-9)


def test_under_lab_the_limiter_climbs_to_the_scaled_speed():
    dynamics = Dynamics.of("lab", 2, speed_scale=0.5)
    dynamics.start_episodes(np.arange(2), np.zeros((2, 3)), np.random.default_rng(0))
    for _ in range(20):
        dynamics.move(np.zeros((2, 3)), np.array([0.4, -0.4]))
    np.testing.assert_allclose(dynamics.v_m_s, 0.5 * FULL_SPEED_M_S)
    np.testing.assert_allclose(dynamics.w_rad_s, [0.2, -0.2])


def test_the_ideal_world_at_scale_1_has_no_dynamics_and_at_another_scale_has():
    assert Dynamics.of("ideal", 3, speed_scale=1.0) is None
    assert Dynamics.of("ideal", 3, speed_scale=0.5).speed_scale == 0.5


def test_one_rule_for_the_command_and_the_cycle_limit():
    assert scale_command(0.425, -0.4, 0.5) == (0.2125, -0.2)
    assert episode_cycles(1.0) == C.MAX_EPISODE_STEPS and episode_cycles(0.5) == 2 * C.MAX_EPISODE_STEPS


def test_racer_evaluate_at_half_speed_takes_twice_the_steps_and_records_the_scale(tmp_path, capsys):
    mean_steps = {}
    for scale in (1.0, 0.5):
        out = tmp_path / f"{scale}.json"
        assert racer(["evaluate", "pursuit", "--track", "0x6", "--runs", "1", "--noise", "off",
                      "--speed-scale", str(scale), "--json", str(out)]) == 0
        data = json.loads(out.read_text())
        assert data["settings"]["speed_scale"] == scale
        assert data["settings"]["max_steps"] == episode_cycles(scale)
        group = data["suites"]["track"]["groups"]["no-noise track, 0x6"]
        assert group["finish_pct"] == 100.0
        mean_steps[scale] = group["mean_steps"]
    assert "speed scale 0.5" in capsys.readouterr().out
    assert mean_steps[0.5] == pytest.approx(2 * mean_steps[1.0], rel=0.1)


@pytest.mark.parametrize("command", [["evaluate", "pursuit", "--track", "0x6"],
                                     ["sil", "pursuit", "--track", "0x6", "--start", "C"]])
@pytest.mark.parametrize("scale", ["0", "2.5"])
def test_a_scale_outside_0_2_is_one_line_and_exit_2(command, scale, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert racer([*command, "--speed-scale", scale]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--speed-scale must lie in (0, 2]" in err[0]
