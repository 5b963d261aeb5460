"""A training run's files: the checkpoint, the policy, the replay buffer and the rewards.

A checkpoint (DIR/checkpoint.pt) is a ``torch.save`` dict:
  algo "td3" | "dqn", preset "fast" | "paper", noise bool (trained on noisy tracks), seed int,
  episodes int (completed episodes), config dict (dataclasses.asdict of the hyperparameters: every
  choice of the run), policy_state (state_dict of the exported module), selection (how the exported
  policy was chosen: rule "last", or "best validation" with its episode, scores and history), and the
  resume state: agent_state (networks, targets, optimisers, counters, random generator states),
  episode_log (one dict per episode), total_env_steps, wall_time_s, cpu_time_s, software_version.
DIR/policy.pt is the same without agent_state and episode_log; the replay buffer is stored beside
them (DIR/replay.npz) so that the checkpoint itself stays small. DIR/rewards.csv holds one row per
episode (CSV_FIELDS; a racing run's also lap_time_s and avg_speed_m_s), DIR/rewards.png plots it.
"""

from __future__ import annotations

import csv
import os
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
from torch import nn

from offline.learning.agents import ALGORITHMS, Agent, TrainingSettings
from offline.tools.plots import plot_training_rewards
from onboard.contract import software_version
from onboard.errors import ConfigError

CSV_FIELDS = ("episode", "reward", "steps", "progress", "finished", "segments")
REQUIRED_KEYS = ("algo", "preset", "noise", "seed", "episodes", "config", "policy_state")


def read_checkpoint(checkpoint_path: str | Path) -> dict:
    """The checkpoint dict; ConfigError when the file is missing or not a checkpoint of this project."""
    path = Path(checkpoint_path)
    if not path.is_file():
        raise ConfigError(f"no checkpoint at {path}")
    try:
        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a foreign or truncated file
        raise ConfigError(f"{path} is not a readable checkpoint ({type(exc).__name__}: {exc})") from None
    missing = set(REQUIRED_KEYS) - set(checkpoint)
    if not isinstance(checkpoint, dict) or missing:
        raise ConfigError(f"{path} is not a racer checkpoint (missing {', '.join(sorted(missing))})")
    if checkpoint["algo"] not in ALGORITHMS:
        raise ConfigError(f"{path}: unknown algorithm {checkpoint['algo']!r} (expected td3 or dqn)")
    return checkpoint


def config_from_dict(algo: str, values: dict) -> TrainingSettings:
    """The hyperparameter dataclass of `algo` from a checkpoint's config dict."""
    cls = ALGORITHMS[algo].config_class
    unknown = set(values) - set(cls.__dataclass_fields__)
    if unknown:
        raise ConfigError(f"checkpoint config has unknown {algo} settings: {', '.join(sorted(unknown))}")
    return cls(**values)


def load_policy_module(checkpoint_path: str | Path) -> tuple[nn.Module, dict]:
    """The exported module of a checkpoint, in eval mode, and its metadata.

    The module takes the raw observation, float32 (batch, 12), and returns the TD3 normalised action
    (batch, 1) in [-1, 1] or the DQN q_values (batch, 2). Metadata: algo, preset, noise, seed,
    episodes, config (every hyperparameter), conditions (the world conditions trained under).
    """
    checkpoint = read_checkpoint(checkpoint_path)
    algo = checkpoint["algo"]
    module = ALGORITHMS[algo].build_policy(config_from_dict(algo, checkpoint["config"]))
    module.load_state_dict(checkpoint["policy_state"])
    module.eval()
    metadata = {key: checkpoint[key] for key in ("algo", "preset", "noise", "seed", "episodes", "config")}
    metadata["conditions"] = checkpoint.get("conditions", "ideal")  # older checkpoints: the ideal world
    return module, metadata


def save_training_state(out: Path, *, algo: str, preset: str, noise: bool, seed: int,
                        conditions: str = "ideal", config: TrainingSettings, agent: Agent,
                        episode_log: list[dict], total_env_steps: int,
                        wall_time_s: float = 0.0, cpu_time_s: float = 0.0, policy_state: dict | None = None,
                        selection: dict | None = None) -> None:
    """DIR/checkpoint.pt, DIR/policy.pt and DIR/replay.npz, each written to a temporary file first.

    policy_state: the exported policy (the best validated one, see `selection`); None: the current one.
    wall_time_s, cpu_time_s: the training's wall and CPU time (all threads) over all resumes.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    checkpoint = {
        "algo": algo,
        "preset": preset,
        "noise": bool(noise),
        "seed": int(seed),
        "conditions": str(conditions),
        "episodes": len(episode_log),
        "config": asdict(config),
        "policy_state": policy_state if policy_state is not None else agent.policy.state_dict(),
        "selection": selection or {"rule": "last"},
        "agent_state": agent.state_dict(),
        "episode_log": list(episode_log),
        "total_env_steps": int(total_env_steps),
        "wall_time_s": round(float(wall_time_s), 1),
        "cpu_time_s": round(float(cpu_time_s), 1),
        "software_version": software_version(),
    }
    policy_only = {k: v for k, v in checkpoint.items() if k not in ("agent_state", "episode_log")}
    for name, content in (("checkpoint.pt", checkpoint), ("policy.pt", policy_only)):
        torch.save(content, out / f"{name}.tmp")
        os.replace(out / f"{name}.tmp", out / name)
    agent.buffer.save(out / "replay.tmp.npz")
    os.replace(out / "replay.tmp.npz", out / "replay.npz")


def load_training_state(out: Path, agent: Agent) -> dict:
    """Restore `agent` (and its replay buffer when DIR/replay.npz exists); returns the checkpoint dict."""
    checkpoint = read_checkpoint(Path(out) / "checkpoint.pt")
    agent.load_state_dict(checkpoint["agent_state"])
    if (Path(out) / "replay.npz").is_file():
        agent.buffer.load(Path(out) / "replay.npz")
    return checkpoint


def write_rewards(out: Path, episode_log: list[dict]) -> None:
    """DIR/rewards.csv (one row per episode) and DIR/rewards.png (reward per episode, as the paper)."""
    fields = list(episode_log[0]) if episode_log else CSV_FIELDS  # racing runs add lap time and speed
    with open(Path(out) / "rewards.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(episode_log)
    rewards = np.array([row["reward"] for row in episode_log], dtype=float)
    finished = np.array([row["finished"] for row in episode_log], dtype=float)
    plot_training_rewards(rewards, finished, Path(out) / "rewards.png")
