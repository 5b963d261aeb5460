"""The learning agents (one file per algorithm: dqn.py, td3.py) and their checkpoint format.

A checkpoint is a ``torch.save`` dict:
  algo "td3" | "dqn", preset "fast" | "paper", noise bool (trained on noisy tracks), seed int,
  episodes int (completed episodes), config dict (dataclasses.asdict of the hyperparameters: every
  choice of the run), policy_state (state_dict of the exported module), and the resume state:
  agent_state (networks, targets, optimisers, counters, random generator states), episode_log (one
  dict per episode), total_env_steps, software_version. The replay buffer is stored beside it
  (replay.npz) so the checkpoint itself stays small.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from offline.learning.agents import dqn, td3
from onboard.errors import ConfigError

ALGORITHMS = {"td3": td3, "dqn": dqn}
CONFIG_CLASSES = {"td3": td3.TD3Config, "dqn": dqn.DQNConfig}
AGENT_CLASSES = {"td3": td3.TD3Agent, "dqn": dqn.DQNAgent}
PRESETS_BY_ALGO = {"td3": td3.PRESETS, "dqn": dqn.PRESETS}


def config_from_dict(algo: str, values: dict):
    """The hyperparameter dataclass of `algo` from a checkpoint's config dict."""
    cls = CONFIG_CLASSES[algo]
    known = set(cls.__dataclass_fields__)
    unknown = set(values) - known
    if unknown:
        raise ConfigError(f"checkpoint config has unknown {algo} settings: {', '.join(sorted(unknown))}")
    return cls(**values)


def read_checkpoint(checkpoint_path: str | Path) -> dict:
    """The checkpoint dict; ConfigError when the file is missing or not a checkpoint of this project."""
    path = Path(checkpoint_path)
    if not path.is_file():
        raise ConfigError(f"no checkpoint at {path}")
    try:
        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a foreign or truncated file
        raise ConfigError(f"{path} is not a readable checkpoint ({type(exc).__name__}: {exc})") from None
    missing = {"algo", "preset", "noise", "seed", "episodes", "config", "policy_state"} - set(checkpoint)
    if not isinstance(checkpoint, dict) or missing:
        raise ConfigError(f"{path} is not a racer checkpoint (missing {', '.join(sorted(missing))})")
    if checkpoint["algo"] not in ALGORITHMS:
        raise ConfigError(f"{path}: unknown algorithm {checkpoint['algo']!r} (expected td3 or dqn)")
    return checkpoint


def load_policy_module(checkpoint_path: str | Path) -> tuple[nn.Module, dict]:
    """The exported module of a checkpoint, in eval mode, and its metadata.

    The module takes the raw observation, float32 (batch, 12), and returns the TD3 normalised action
    (batch, 1) in [-1, 1] or the DQN q_values (batch, 2). Metadata: algo, preset, noise, seed,
    episodes, config (every hyperparameter).
    """
    checkpoint = read_checkpoint(checkpoint_path)
    algo = checkpoint["algo"]
    config = config_from_dict(algo, checkpoint["config"])
    module = ALGORITHMS[algo].build_policy(config)
    module.load_state_dict(checkpoint["policy_state"])
    module.eval()
    metadata = {key: checkpoint[key] for key in ("algo", "preset", "noise", "seed", "episodes", "config")}
    return module, metadata
