"""A checkpoint loads as the exported module and resumes exactly; a foreign file is refused in one line."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import pytest
import torch

from offline.learning.agents import ALGORITHMS
from offline.learning.checkpoints import (
    config_from_dict,
    load_policy_module,
    load_training_state,
    read_checkpoint,
    save_training_state,
)
from onboard import contract as C
from onboard.errors import ConfigError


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


def test_a_config_with_unknown_settings_is_refused():
    values = asdict(ALGORITHMS["dqn"].presets["fast"])
    assert config_from_dict("dqn", values) == ALGORITHMS["dqn"].presets["fast"]
    with pytest.raises(ConfigError, match="unknown dqn settings: actor_lr"):
        config_from_dict("dqn", {**values, "actor_lr": 1e-3})
