"""The race preset (issue 16): steering and speed, the racing reward, the racing validation score, the
export as a contract-version-2 policy and that policy driving the simulator."""

from __future__ import annotations

import csv
from dataclasses import replace

import numpy as np
import onnxruntime as ort
import pytest
import torch

from offline.learning import racing
from offline.learning.agents import ALGORITHMS
from offline.learning.agents.networks import mirror_obs
from offline.learning.agents.td3 import TD3Agent, build_policy
from offline.learning.export import export_checkpoint, random_observations
from offline.learning.racing import ActionMemory, learning_reward, validate_race
from offline.learning.train import train
from offline.world.rules import STEP_S
from offline.world.sim import BatchSim
from onboard import contract as C
from onboard.cli import main
from onboard.control.policy import Policy
from onboard.errors import ConfigError

RACE = ALGORITHMS["td3"].presets["race"]
TINY = {"num_envs": 8, "warmup_episodes": 2, "batch_size": 32, "validate_every": 0, "buffer_size": 5000}


@pytest.fixture(scope="module")
def race_run(tmp_path_factory):
    """A seconds-long racing run under random conditions, and its export."""
    out = tmp_path_factory.mktemp("race") / "run"
    checkpoint = train("td3", preset="race", episodes=12, seed=3, out=out, progress=False, overrides=TINY,
                       conditions="random")
    policy = export_checkpoint(out / "checkpoint.pt", out.parent / "race.onnx")
    return out, checkpoint, policy


def test_the_race_preset_races_and_the_others_are_unchanged():
    assert (RACE.action, RACE.finish, RACE.reward, RACE.mirror_symmetric) == ("race", "line", "race", True)
    assert RACE.heading_per_speed and RACE.tracks == "racing"
    for algo in ("td3", "dqn"):
        for name in ("paper", "fast"):
            preset = ALGORITHMS[algo].presets[name]
            assert (preset.action, preset.finish, preset.reward) == ("steer", "seen", "paper")
    steering = build_policy(ALGORITHMS["td3"].presets["fast"])
    assert "mirror_sign" not in steering.state_dict()  # the shipped steering policies load as before


def test_the_racing_actor_mirrors_steering_odd_and_speed_even():
    actor = build_policy(RACE)
    obs = torch.from_numpy(random_observations(64, seed=4))
    with torch.no_grad():
        a, mirrored = actor(obs), actor(mirror_obs(obs))
    assert a.shape == (64, 2)
    torch.testing.assert_close(mirrored[:, 0], -a[:, 0])
    torch.testing.assert_close(mirrored[:, 1], a[:, 1])
    agent = TD3Agent(RACE, seed=0)
    torch.testing.assert_close(agent.mirror_actions(a), torch.stack([-a[:, 0], a[:, 1]], dim=1))


def test_the_racing_reward_is_the_papers_plus_progress_less_the_change_of_action_and_failures():
    config = replace(RACE, heading_per_speed=False)
    info = {"progress_units": np.array([0.15, 0.10, 0.05]), "crashed": np.array([False, True, False]),
            "lost": np.array([False, False, True]), "deviation": np.array([0.0, 0.5, 1.0])}
    paper_rewards = np.array([10.0, 5.0, 0.0])
    memory = ActionMemory()
    done = np.array([False, False, True])
    first = learning_reward(config, paper_rewards, info, 2.0, np.zeros((3, 2)), memory, done)
    paper = config.reward_scale * paper_rewards - config.centre_penalty * np.array([0.0, 0.25, 1.0])
    race = config.progress_weight * info["progress_units"] - config.failure_penalty * np.array([0, 1, 1])
    np.testing.assert_allclose(first, paper + race)  # no change of action on the first step
    actions = np.array([[0.5, 0.5], [0.0, -1.0], [1.0, 1.0]])
    second = learning_reward(config, paper_rewards, info, 2.0, actions, memory, np.zeros(3, bool))
    change = np.array([1.0, 1.0, 0.0])  # robot 2 began a new episode: its first step has no change
    np.testing.assert_allclose(second, first - config.smoothness_penalty * change)
    fast = ALGORITHMS["td3"].presets["fast"]
    steering = learning_reward(fast, paper_rewards, info, 2.0, actions[:, :1], ActionMemory(), done)
    np.testing.assert_allclose(steering, fast.reward_scale * paper_rewards - fast.centre_penalty * np.array(
        [0.0, 0.25, 1.0]))
    assert config.progress_weight > 0 and config.smoothness_penalty > 0 and config.failure_penalty > 0


def test_the_heading_term_per_speed_pays_nothing_to_a_robot_that_stands():
    info = {"progress_units": np.zeros(3), "crashed": np.zeros(3, bool), "lost": np.zeros(3, bool),
            "deviation": np.zeros(3)}
    facing = np.full(3, 10.0)  # the paper's best reward: heading straight for the pair
    actions = np.array([[0.0, -1.0], [0.0, 0.0], [0.0, 1.0]])  # standing, half the cap, the cap
    per_step = learning_reward(replace(RACE, heading_per_speed=False), facing, info, 2.0, actions,
                               ActionMemory(), np.zeros(3, bool))
    per_speed = learning_reward(RACE, facing, info, 2.0, actions, ActionMemory(), np.zeros(3, bool))
    np.testing.assert_allclose(per_step, RACE.reward_scale * 10.0)
    np.testing.assert_allclose(per_speed, RACE.reward_scale * 10.0 * np.array([0.0, 0.5, 1.0]))
    with pytest.raises(ConfigError, match="heading_per_speed"):
        steering = replace(ALGORITHMS["td3"].presets["fast"], heading_per_speed=True)
        racing.check_racing_settings("td3", steering)


class Straight:
    """A stand-in agent: straight ahead at one normalised speed."""

    def __init__(self, speed: float):
        self.speed = speed

    def act(self, obs, *, explore):
        return np.tile([0.0, self.speed], (len(obs), 1)).astype(np.float32)


def test_the_racing_score_is_the_finish_rate_weighted_by_the_speed_as_a_share_of_the_cap(monkeypatch):
    monkeypatch.setattr(racing, "VALIDATION_GROUPS", (("straight",), ("right turn",)))
    sims = [BatchSim(3, tracks=[spec], starts="C", finish="line", autoreset=False) for spec in ("0", "90")]
    result = validate_race(Straight(1.0), sims)
    assert result["straight"] == 100.0 and result["right turn"] == 0.0
    assert result["straight m/s"] == pytest.approx(C.KOBUKI_MAX_SPEED_M_S, rel=1e-3)
    assert result["score"] == pytest.approx(50.0, abs=0.1)  # half the groups finished, at the cap
    slower = validate_race(Straight(0.0), sims)
    assert slower["straight m/s"] == pytest.approx(C.KOBUKI_MAX_SPEED_M_S / 2, rel=1e-3)
    assert slower["score"] == pytest.approx(25.0, abs=0.1)  # the same runs at half the cap


def test_a_racing_run_logs_lap_times_and_exports_a_version_2_policy(race_run):
    out, checkpoint, policy_path = race_run
    assert checkpoint["conditions"] == "random" and checkpoint["config"]["action"] == "race"
    with open(out / "rewards.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) >= 12 and {"lap_time_s", "avg_speed_m_s"} <= set(rows[0])
    session = ort.InferenceSession(str(policy_path), providers=["CPUExecutionProvider"])
    action = session.run(None, {C.INPUT_NAME: random_observations(256, seed=1)})[0]
    assert action.shape == (256, 2) and np.all(np.abs(action) <= 1.0)
    policy = Policy(policy_path)
    contract = policy.contract
    assert contract.learned_speed and contract.contract_version == 2
    assert contract.linear_speed_units_s == C.RACE_MAX_SPEED_UNITS_S
    assert contract.max_angular_velocity_rad_s == C.RACE_MAX_ANGULAR_VELOCITY
    w, v = contract.speeds(policy.outputs(random_observations(256, seed=2)))
    assert np.all(np.abs(w) <= C.RACE_MAX_ANGULAR_VELOCITY)
    assert np.all((v >= 0) & (v <= C.RACE_MAX_SPEED_UNITS_S))


def test_a_version_2_policy_drives_the_simulator_at_its_own_speed(race_run):
    policy = Policy(race_run[2])
    sim = BatchSim(6, tracks=["0", "-45,30"], starts=["L", "C", "R"], finish="line", autoreset=False, seed=0)
    obs = sim.reset(seed=0)
    driven = np.zeros(6)
    for _ in range(20):
        w, v = policy.contract.speeds(policy.outputs(obs))
        moving = ~sim._done
        obs, _, _, _, info = sim.step(w, v)
        driven += np.where(moving, v * STEP_S, 0.0)
    np.testing.assert_allclose(info["distance_units"], driven, rtol=1e-9)  # the ideal world: no limiter


def test_racer_train_race_preset_and_the_refusals(tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["train", "--algo", "td3", "--preset", "race", "--episodes", "2", "--select", "last",
                 "--out", str(out)]) == 0
    assert "race" in capsys.readouterr().out
    assert main(["train", "--algo", "dqn", "--preset", "race", "--out", str(tmp_path / "dqn")]) == 2
    assert "no preset 'race'" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="td3 only"):
        racing.check_racing_settings("dqn", RACE)
