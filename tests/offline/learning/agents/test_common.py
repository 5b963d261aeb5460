"""The registry and what every agent shares: its records, observe, mirrored sampling, the replay buffer."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from offline.learning.agents import ALGORITHMS, Agent, TrainingSettings
from offline.learning.agents.common import ReplayBuffer
from onboard import contract as C


@pytest.mark.parametrize("name", ["td3", "dqn"])
def test_each_record_of_the_registry_holds_its_algorithms_parts(name):
    algorithm = ALGORITHMS[name]
    racing = {"race"} if name == "td3" else set()
    assert algorithm.name == name and set(algorithm.presets) == {"paper", "fast"} | racing
    assert all(isinstance(p, algorithm.config_class) for p in algorithm.presets.values())
    assert issubclass(algorithm.config_class, TrainingSettings) and issubclass(algorithm.agent_class, Agent)
    module = algorithm.build_policy(algorithm.presets["fast"])
    width = {"td3": 1, "dqn": len(C.DQN_ANGULAR_VELOCITIES)}[name]
    assert module(torch.zeros(3, C.OBS_SIZE)).shape == (3, width)
    agent = algorithm.agent_class(algorithm.presets["fast"], seed=0)
    assert isinstance(agent.policy, type(module))
    actions = agent.act(np.zeros((4, C.OBS_SIZE), np.float32), explore=False)
    w = algorithm.angular_velocity(actions)
    assert w.shape == (4,) and np.all(np.abs(w) <= C.TD3_MAX_ANGULAR_VELOCITY)


def _filled(name: str, n: int = 32):
    algorithm = ALGORITHMS[name]
    config = replace(algorithm.presets["fast"], mirror_augment=True, batch_size=256)
    agent = algorithm.agent_class(config, seed=4)
    rng = np.random.default_rng(0)
    obs = rng.uniform(-2, 2, (n, C.OBS_SIZE)).astype(np.float32)
    actions = agent.act(obs, explore=True, episodes_done=10**6)
    agent.observe(obs, actions, np.arange(n, dtype=np.float32), obs[::-1].copy(), np.zeros(n, np.float32))
    return agent, obs, actions


@pytest.mark.parametrize("name, shape, dtype", [("td3", (32, 1), np.float32), ("dqn", (32,), np.int64)])
def test_observe_stores_the_actions_in_the_buffers_shape_and_counts_transitions(name, shape, dtype):
    agent, obs, actions = _filled(name)
    assert agent.transitions == 32 and agent.buffer.size == 32
    stored = agent.buffer.actions[:32]
    assert stored.shape == shape and stored.dtype == dtype
    np.testing.assert_array_equal(stored.reshape(-1), np.asarray(actions).reshape(-1))


@pytest.mark.parametrize("name", ["td3", "dqn"])
def test_mirror_augment_mirrors_about_half_of_a_batch_obs_and_actions_together(name):
    agent, obs, actions = _filled(name)
    batch = agent.sample()
    rows = batch["rewards"].numpy().astype(int)  # the reward is the row's index
    mirror = np.tile(np.array([-1.0, 1.0], np.float32), C.MARKER_COUNT)
    flipped = ~np.all(batch["obs"].numpy() == obs[rows], axis=1)
    assert 0.3 < flipped.mean() < 0.7
    np.testing.assert_array_equal(batch["obs"].numpy()[flipped], obs[rows][flipped] * mirror)
    np.testing.assert_array_equal(batch["next_obs"].numpy()[flipped], obs[::-1][rows][flipped] * mirror)
    got = batch["actions"].numpy().reshape(len(rows))
    want = np.asarray(actions).reshape(-1)[rows]
    mirrored = -want if name == "td3" else 1 - want  # the turn negated; left and right swapped
    np.testing.assert_array_equal(got, np.where(flipped, mirrored, want))


def test_replay_buffer_wraps_around_and_saves_what_it_holds(tmp_path):
    buffer = ReplayBuffer(5, (), np.int64, np.random.default_rng(0))
    for start in (0, 3):
        n = 3
        obs = np.full((n, C.OBS_SIZE), start, np.float32) + np.arange(n, dtype=np.float32)[:, None]
        buffer.add(obs, np.arange(start, start + n), np.zeros(n), obs, np.zeros(n))
    assert buffer.size == 5 and buffer.position == 1
    np.testing.assert_array_equal(buffer.actions, [5, 1, 2, 3, 4])  # the oldest overwritten first
    buffer.save(tmp_path / "replay.npz")
    restored = ReplayBuffer(5, (), np.int64, np.random.default_rng(0))
    restored.load(tmp_path / "replay.npz")
    assert (restored.size, restored.position) == (5, 1)
    np.testing.assert_array_equal(restored.actions, buffer.actions)
    np.testing.assert_array_equal(restored.obs, buffer.obs)
