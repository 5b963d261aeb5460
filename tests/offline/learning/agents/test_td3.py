"""TD3: the paper preset is the paper's set-up, and the agent learns the toy steering task."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
from toy_lane import OFFSETS, greedy_turns, train_on_lane

from offline.learning.agents import td3
from offline.learning.agents.networks import gradient_step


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


@pytest.mark.parametrize("mirror", [False, True])
def test_td3_learns_to_steer_back(mirror):
    config = replace(td3.PRESETS["paper"], warmup_episodes=0, batch_size=64, gamma=0.5, buffer_size=5000,
                     actor_lr=1e-3, mirror_symmetric=mirror, mirror_augment=mirror, exploration_noise=0.3,
                     obs_scaling=True)
    agent = td3.TD3Agent(config, seed=0)
    train_on_lane(agent, lambda a: a, steps=400)
    after = greedy_turns(agent, OFFSETS)
    # steer toward the lane: the sign opposite to the offset, and decisively
    assert np.all(np.sign(after) == -np.sign(OFFSETS)), after
    assert np.all(np.abs(after[[0, -1]]) > 0.5), after


class _MoreSpeedCritic(torch.nn.Module):
    """Both critics value only speed, more always better: Q = a_v."""

    def forward(self, obs, action):
        return action[:, 1].expand(2, -1)


@pytest.mark.parametrize("penalty", [0.0, 0.01])
def test_the_preactivation_penalty_keeps_a_saturated_speed_learnable(penalty):
    config = replace(td3.PRESETS["race"], preactivation_penalty=penalty, actor_lr=1e-2)
    agent = td3.TD3Agent(config, seed=0)
    agent.critics = _MoreSpeedCritic()
    with torch.no_grad():
        agent.actor.net[-1].bias[1] = 6.0  # the speed far past the tanh's knee, as a trained racer's
    obs = torch.as_tensor(np.random.default_rng(0).normal(0.0, 2.0, (256, 12)), dtype=torch.float32)
    batch = {"obs": obs, "next_obs": obs + 0.1}
    for _ in range(300):
        gradient_step(agent.actor_optimizer, agent._actor_loss(batch), agent.actor.parameters(), 0.0)
    with torch.no_grad():
        speed_z = agent.actor.preactivation(obs)[..., 1]
        speed = agent.actor(obs)[:, 1]
    if penalty == 0.0:
        assert speed_z.mean() > 5.5  # the critic's pull keeps it saturated: tanh' about 1e-5
    else:
        assert 1.5 < speed_z.mean() < 3.5  # back where a critic that wants less speed can move it
        assert speed.min() > 0.9  # and still close to the cap
