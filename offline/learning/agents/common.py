"""What DQN and TD3 share: the run settings, observation scaling, mirror symmetry and the replay buffer.

Mirror symmetry: the track seen in a mirror is another valid track. Mirroring negates every marker's
lateral x (z and the ascending-z order stay), swaps the roles of left and right markers, negates the
heading error and keeps the reward. So a mirrored transition (obs with x negated, turn negated) is as
true as the original; the agents use this to remove any left/right bias.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from onboard import contract as C

VALIDATE_EVERY_EPISODES = 250  # the fast presets' validation interval (and `racer train --select validation`)


@dataclass
class RunConfig:
    """Settings of a training run that both algorithms share (the simulator and the training loop)."""

    episodes: int = 5000  # completed episodes over all environments
    num_envs: int = 1  # robots simulated in one batch
    seed: int = 0
    torch_threads: int = 1  # small MLPs: one thread is the fastest and leaves the other core free
    max_steps: int = C.MAX_EPISODE_STEPS  # truncation of one episode, steps
    # Training tracks. "paper": every robot drives two random segments per episode (the paper).
    # "randomised": robots are split into groups with other radii, angles, widths, cameras, detection
    # noise and dropout (see offline/learning/train.py, make_training_sims).
    tracks: str = "paper"
    camera: str = "paper"  # camera preset of the "paper" track set-up
    obs_scaling: bool = False  # scale the raw observation inside the network (the export keeps raw obs)
    mirror_symmetric: bool = False  # the network is mirror symmetric by construction (no turning bias)
    mirror_augment: bool = False  # mirror a random half of every sampled batch
    # The learning reward: reward_scale * the paper's reward - centre_penalty * (deviation / half width)^2,
    # deviation from the simulator's centre line: privileged training information the policy never sees.
    reward_scale: float = 1.0  # keeps Q values ~O(10) with the fast preset's 0.1
    centre_penalty: float = 0.0
    bootstrap_on_finish: bool = False  # seeing the finish ends the episode but is not a terminal state
    gradient_steps_per_transition: float = 10.0  # gradient steps per collected environment transition
    # Every this many episodes the greedy policy drives the validation tracks (offline/learning/train.py
    # VALIDATION_GROUPS); the exported policy is the one with the best finish rate so far. 0: the last.
    validate_every: int = 0
    batch_size: int = 64
    gamma: float = 0.99
    buffer_size: int = 50_000


# The run settings both fast presets share: many robots on randomised tracks, a network that takes the
# raw observation and cannot prefer a side, and the centring term in the learning reward.
FAST_RUN_SETTINGS = dict(
    episodes=3000,
    num_envs=64,
    tracks="randomised",
    validate_every=VALIDATE_EVERY_EPISODES,
    obs_scaling=True,
    mirror_symmetric=True,
    mirror_augment=True,
    reward_scale=0.1,
    centre_penalty=10.0,
    bootstrap_on_finish=True,
    buffer_size=300_000,
    grad_clip_norm=10.0,
)


# Raw observation -> network input: lateral x / 2 units, forward z mapped from [0, 10] to [-1, 1].
_OBS_OFFSET = np.tile(np.array([0.0, C.PAD_Z / 2], dtype=np.float32), C.MARKER_COUNT)
_OBS_SCALE = np.tile(np.array([2.0, C.PAD_Z / 2], dtype=np.float32), C.MARKER_COUNT)
_MIRROR = np.tile(np.array([-1.0, 1.0], dtype=np.float32), C.MARKER_COUNT)


class ObservationScaler(nn.Module):
    """Affine map of the raw 12-float observation to roughly [-1, 1]; identity when disabled.

    A part of the exported module, so the ONNX policy takes the raw observation of the contract.
    """

    def __init__(self, enabled: bool):
        super().__init__()
        offset = _OBS_OFFSET if enabled else np.zeros(C.OBS_SIZE, dtype=np.float32)
        scale = _OBS_SCALE if enabled else np.ones(C.OBS_SIZE, dtype=np.float32)
        self.register_buffer("offset", torch.from_numpy(offset.copy()))
        self.register_buffer("inv_scale", torch.from_numpy(1.0 / scale))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return (obs - self.offset) * self.inv_scale


def mirror_obs(obs):
    """The observation of the mirrored track: every lateral x negated (numpy or torch, (..., 12))."""
    if isinstance(obs, torch.Tensor):
        return obs * torch.as_tensor(_MIRROR, device=obs.device)
    return obs * _MIRROR


def mirror_random_half(batch: dict[str, torch.Tensor], rng: np.random.Generator) -> torch.Tensor:
    """Mirror obs and next_obs of a random half of a sampled batch in place; returns the (B,) mask.

    The caller mirrors the actions of the masked rows (their meaning depends on the algorithm).
    """
    flip = torch.from_numpy(rng.random(len(batch["obs"])) < 0.5)
    for key in ("obs", "next_obs"):
        batch[key] = torch.where(flip.unsqueeze(1), mirror_obs(batch[key]), batch[key])
    return flip


def mlp(sizes: list[int], activation=nn.ReLU) -> nn.Sequential:
    """Linear layers of the given sizes with `activation` between them (none after the last)."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(activation())
    return nn.Sequential(*layers)


class ReplayBuffer:
    """A ring buffer of transitions in numpy; samples uniformly into torch tensors."""

    def __init__(self, capacity: int, action_shape: tuple[int, ...], action_dtype, rng: np.random.Generator):
        self.capacity = capacity
        self.rng = rng
        self.obs = np.zeros((capacity, C.OBS_SIZE), dtype=np.float32)
        self.next_obs = np.zeros((capacity, C.OBS_SIZE), dtype=np.float32)
        self.actions = np.zeros((capacity, *action_shape), dtype=action_dtype)
        self.rewards = np.zeros(capacity, dtype=np.float32)
        self.terminals = np.zeros(capacity, dtype=np.float32)  # 1: no bootstrapping from next_obs
        self.position = 0  # next slot to write
        self.size = 0

    def add(self, obs, actions, rewards, next_obs, terminals) -> None:
        """Append a batch of N transitions (arrays with a leading N axis)."""
        n = len(obs)
        idx = (self.position + np.arange(n)) % self.capacity
        self.obs[idx] = obs
        self.actions[idx] = actions
        self.rewards[idx] = rewards
        self.next_obs[idx] = next_obs
        self.terminals[idx] = terminals
        self.position = int((self.position + n) % self.capacity)
        self.size = int(min(self.size + n, self.capacity))

    def sample(self, batch_size: int) -> dict[str, torch.Tensor]:
        idx = self.rng.integers(0, self.size, size=batch_size)
        return {
            "obs": torch.from_numpy(self.obs[idx]),
            "actions": torch.from_numpy(self.actions[idx]),
            "rewards": torch.from_numpy(self.rewards[idx]),
            "next_obs": torch.from_numpy(self.next_obs[idx]),
            "terminals": torch.from_numpy(self.terminals[idx]),
        }

    def save(self, path) -> None:
        n = self.size
        np.savez(
            path, obs=self.obs[:n], actions=self.actions[:n], rewards=self.rewards[:n],
            next_obs=self.next_obs[:n], terminals=self.terminals[:n], position=self.position,
        )

    def load(self, path) -> None:
        with np.load(path) as data:
            n = min(len(data["obs"]), self.capacity)
            for name in ("obs", "actions", "rewards", "next_obs", "terminals"):
                getattr(self, name)[:n] = data[name][:n]
            self.size = n
            self.position = int(data["position"]) % self.capacity


def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """target <- tau * source + (1 - tau) * target, parameter by parameter."""
    with torch.no_grad():
        torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)
