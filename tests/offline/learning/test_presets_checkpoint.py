"""The paper preset is the paper's set-up; a checkpoint loads as the exported module and resumes exactly."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import pytest
import torch

from offline.learning.agents import ALGORITHMS, dqn, td3
from offline.learning.checkpoints import (
    load_policy_module,
    load_training_state,
    read_checkpoint,
    save_training_state,
)
from onboard import contract as C
from onboard.errors import ConfigError


def test_dqn_paper_preset_is_the_paper():
    p = dqn.PRESETS["paper"]
    net = dqn.build_policy(p)
    linears = [m for m in net.net if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(12, 1024), (1024, 512), (512, 2)]
    assert all(isinstance(m, torch.nn.ReLU) for m in net.net if not isinstance(m, torch.nn.Linear))
    assert (p.lr, p.batch_size, p.gamma, p.buffer_size) == (1e-4, 64, 0.95, 50_000)
    assert (p.epsilon_start, p.epsilon_decay, p.epsilon_end) == (1.0, 0.9999, 0.001)
    assert p.gradient_steps_per_transition == 10 and p.target_update_interval > 0
    assert not p.huber_loss and not p.double_dqn
    assert (p.episodes, p.num_envs, p.tracks, p.camera) == (5000, 1, "paper", "paper")
    assert not (p.obs_scaling or p.mirror_symmetric or p.mirror_augment) and p.reward_scale == 1.0


def test_td3_paper_preset_is_the_paper():
    p = td3.PRESETS["paper"]
    agent = td3.TD3Agent(p)
    linears = [m for m in agent.actor.net if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(12, 64), (64, 64), (64, 32), (32, 1)]
    # two critics, each 13 -> 64 -> 64 -> 32 -> 1
    shapes = [tuple(w.shape) for w in agent.critics.weights]
    assert shapes == [(2, 13, 64), (2, 64, 64), (2, 64, 32), (2, 32, 1)]
    out = agent.actor(torch.full((4, 12), 50.0))  # tanh output: bounded
    assert torch.all(out.abs() <= 1.0)
    assert (p.actor_lr, p.critic_lr, p.batch_size, p.gamma, p.tau) == (1e-4, 1e-3, 32, 0.99, 0.005)
    assert (p.buffer_size, p.policy_delay, p.exploration_noise) == (20_000, 2, 0.1)
    assert (p.gradient_steps_per_transition, p.warmup_episodes) == (10, 100)
    assert (p.episodes, p.num_envs, p.tracks, p.camera) == (5000, 1, "paper", "paper")
    assert p.caps_temporal == 0 and p.caps_spatial == 0 and not p.mirror_symmetric


def _fill_and_train(agent, steps: int, rng) -> None:
    for _ in range(steps):
        obs = rng.uniform(-2, 2, size=(8, C.OBS_SIZE)).astype(np.float32)
        actions = agent.act(obs, explore=True, episodes_done=10**6)
        agent.observe(obs, actions, rng.uniform(0, 10, 8), obs[::-1].copy(), np.zeros(8, np.float32))
        agent.update()


@pytest.mark.parametrize("algo", ["td3", "dqn"])
def test_checkpoint_round_trip_and_resume(algo, tmp_path):
    config = ALGORITHMS[algo].presets["fast"]
    agent = ALGORITHMS[algo].agent_class(config, seed=5)
    rng = np.random.default_rng(0)
    _fill_and_train(agent, 6, rng)
    log = [{"episode": 1, "reward": 3.5, "steps": 10, "progress": 0.2, "finished": 0, "segments": "1,-2"}]
    save_training_state(tmp_path, algo=algo, preset="fast", noise=True, seed=5, config=config, agent=agent,
                        episode_log=log, total_env_steps=48)

    module, meta = load_policy_module(tmp_path / "checkpoint.pt")
    assert meta["algo"] == algo and meta["preset"] == "fast" and meta["noise"] is True
    assert meta["seed"] == 5 and meta["episodes"] == 1 and meta["config"] == asdict(config)
    obs = torch.from_numpy(rng.uniform(-3, 3, size=(7, C.OBS_SIZE)).astype(np.float32))
    with torch.no_grad():
        out = module(obs)
        expected = agent.policy(obs)
    assert out.shape == ((7, 1) if algo == "td3" else (7, 2))
    torch.testing.assert_close(out, expected)

    # resume: a fresh agent restored from the files continues exactly as the original does
    restored = ALGORITHMS[algo].agent_class(config, seed=99)
    state = load_training_state(tmp_path, restored)
    assert state["episode_log"] == log and state["total_env_steps"] == 48
    assert restored.buffer.size == agent.buffer.size
    _fill_and_train(agent, 2, np.random.default_rng(1))
    _fill_and_train(restored, 2, np.random.default_rng(1))
    with torch.no_grad():
        torch.testing.assert_close(restored.policy(obs), agent.policy(obs))


def test_foreign_file_is_refused_with_one_message(tmp_path):
    bad = tmp_path / "x.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ConfigError, match="not a readable checkpoint"):
        read_checkpoint(bad)
    torch.save({"algo": "td3"}, bad)
    with pytest.raises(ConfigError, match="missing"):
        read_checkpoint(bad)
    with pytest.raises(ConfigError, match="no checkpoint"):
        read_checkpoint(tmp_path / "absent.pt")
