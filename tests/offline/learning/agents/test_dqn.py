"""DQN: the paper preset is the paper's set-up, and the agent learns the toy steering task."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
from toy_lane import OFFSETS, greedy_turns, train_on_lane

from offline.learning.agents import dqn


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


@pytest.mark.parametrize("double_dqn", [False, True])
def test_dqn_learns_to_steer_back(double_dqn):
    config = replace(dqn.PRESETS["paper"], hidden=(64, 64), batch_size=64, gamma=0.5, buffer_size=5000,
                     lr=1e-3, epsilon_decay=0.999, epsilon_end=0.05, target_update_interval=50,
                     double_dqn=double_dqn)
    agent = dqn.DQNAgent(config, seed=0)
    # index 0 turns left (+), 1 right (-), as the contract's DQN_ANGULAR_VELOCITIES
    train_on_lane(agent, lambda a: np.sign(dqn.ALGORITHM.angular_velocity(a)), steps=300)
    after = greedy_turns(agent, OFFSETS)
    assert np.all(np.sign(dqn.ALGORITHM.angular_velocity(after)) == -np.sign(OFFSETS)), after
