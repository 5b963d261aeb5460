"""Each agent learns a trivial steering task within seconds: the learned policy steers back to the lane."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from offline.learning.agents import dqn, td3
from onboard import contract as C


class ToyLane:
    """N robots with a lateral offset d (units) shown as the first marker's x; the turn moves d.

    Reward 1 - |d| per step; leaving |d| > 1.5 is terminal; 10 steps per episode. The best policy turns
    toward the lane: a negative (rightward) turn for d > 0.
    """

    def __init__(self, num_envs: int, seed: int):
        self.rng = np.random.default_rng(seed)
        self.d = self.rng.uniform(-1.0, 1.0, num_envs)
        self.t = np.zeros(num_envs, dtype=int)

    def obs(self) -> np.ndarray:
        padding = np.tile(np.array([C.PAD_X, C.PAD_Z], dtype=np.float32), C.MARKER_COUNT)
        obs = np.repeat(padding[None], len(self.d), axis=0)
        obs[:, 0], obs[:, 1] = self.d, 1.0
        return obs

    def step(self, turn: np.ndarray):
        """turn in [-1, 1], positive = left: moves the robot left, i.e. the lane centre to its right."""
        self.d = self.d + 0.3 * turn
        self.t += 1
        reward = 1.0 - np.abs(self.d)
        terminal = np.abs(self.d) > 1.5
        done = terminal | (self.t >= 10)
        next_obs = self.obs()
        self.d = np.where(done, self.rng.uniform(-1.0, 1.0, len(self.d)), self.d)
        self.t = np.where(done, 0, self.t)
        return next_obs, reward, terminal


def train(agent, to_turn, steps: int, num_envs: int = 16) -> None:
    env = ToyLane(num_envs, seed=1)
    obs = env.obs()
    for _ in range(steps):
        actions = agent.act(obs, explore=True, episodes_done=10**6)
        next_obs, reward, terminal = env.step(to_turn(actions))
        agent.observe(obs, actions, reward, next_obs, terminal.astype(np.float32))
        obs = env.obs()
        if agent.learning(10**6):
            for _ in range(2):
                agent.update()


def greedy_turns(agent, offsets: np.ndarray) -> np.ndarray:
    env = ToyLane(len(offsets), seed=0)
    env.d = offsets.copy()
    return agent.act(env.obs(), explore=False)


@pytest.fixture(autouse=True)
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


OFFSETS = np.array([-0.9, -0.6, -0.3, 0.3, 0.6, 0.9])


@pytest.mark.parametrize("mirror", [False, True])
def test_td3_learns_to_steer_back(mirror):
    config = replace(td3.PRESETS["paper"], warmup_episodes=0, batch_size=64, gamma=0.5, buffer_size=5000,
                     actor_lr=1e-3, mirror_symmetric=mirror, mirror_augment=mirror, exploration_noise=0.3,
                     obs_scaling=True)
    agent = td3.TD3Agent(config, seed=0)
    train(agent, lambda a: a, steps=400)
    after = greedy_turns(agent, OFFSETS)
    # steer toward the lane: the sign opposite to the offset, and decisively
    assert np.all(np.sign(after) == -np.sign(OFFSETS)), after
    assert np.all(np.abs(after[[0, -1]]) > 0.5), after


@pytest.mark.parametrize("double_dqn", [False, True])
def test_dqn_learns_to_steer_back(double_dqn):
    config = replace(dqn.PRESETS["paper"], hidden=(64, 64), batch_size=64, gamma=0.5, buffer_size=5000,
                     lr=1e-3, epsilon_decay=0.999, epsilon_end=0.05, target_update_interval=50,
                     double_dqn=double_dqn)
    agent = dqn.DQNAgent(config, seed=0)
    # index 0 turns left (+), 1 right (-), as the contract's DQN_ANGULAR_VELOCITIES
    train(agent, lambda a: np.sign(dqn.ALGORITHM.angular_velocity(a)), steps=300)
    after = greedy_turns(agent, OFFSETS)
    assert np.all(np.sign(dqn.ALGORITHM.angular_velocity(after)) == -np.sign(OFFSETS)), after


def test_mirror_symmetric_networks_have_no_side_preference():
    rng = np.random.default_rng(3)
    obs = rng.uniform(-3, 3, size=(50, C.OBS_SIZE)).astype(np.float32)
    obs[:, 1::2] = np.abs(obs[:, 1::2])
    mirrored = torch.from_numpy(obs * np.tile([-1.0, 1.0], C.MARKER_COUNT).astype(np.float32))
    obs_t = torch.from_numpy(obs)
    actor = td3.build_policy(td3.PRESETS["fast"])
    torch.testing.assert_close(actor(mirrored), -actor(obs_t))
    q = dqn.build_policy(dqn.PRESETS["fast"])
    torch.testing.assert_close(q(mirrored), q(obs_t)[:, [1, 0]])
