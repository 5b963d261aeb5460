"""What every agent shares: the training settings, the Agent base class, the Algorithm record of the
registry and the replay buffer."""

from __future__ import annotations

import abc
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from offline.learning.agents.networks import mirror_obs
from onboard import contract as C

VALIDATE_EVERY_EPISODES = 125  # the fast presets' validation interval (and `racer train --select validation`)


@dataclass
class TrainingSettings:
    """The settings of a training run that every algorithm shares (the simulator and the training loop);
    each algorithm's config dataclass extends it with its own hyperparameters."""

    episodes: int = 5000  # completed episodes over all environments
    num_envs: int = 1  # robots simulated in one batch
    seed: int = 0
    torch_threads: int = 1  # small MLPs: one thread is the fastest and leaves the other core free
    max_steps: int = C.MAX_EPISODE_STEPS  # truncation of one episode, steps
    # Training tracks. "paper": every robot drives two random segments per episode (the paper).
    # "randomised": robots are split into groups with other radii, angles, widths, cameras, detection
    # noise and dropout; "racing": those and groups of tight bends (offline/learning/training_tracks.py).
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
    # Racing (the race preset, docs/training.md). action "race": the TD3 action is (steering, speed),
    # contract.race_speeds; "steer": steering at the constant speed. finish: the training simulators'
    # finish rule, "seen" or "line" (offline/world/rules.py). reward "race": the paper's learning reward
    # above plus progress_weight * the centre-line arc length gained in the step (units; privileged, as
    # the deviation) - smoothness_penalty * |a - a_prev| (summed over the action's columns) -
    # failure_penalty on a crash or a loss; "paper": the paper's learning reward alone.
    # heading_per_speed (reward "race"): the paper's term times the commanded speed's share of the cap,
    # so it pays per unit of distance driven toward the pair, not per step (standing earns nothing).
    action: str = "steer"
    finish: str = "seen"
    reward: str = "paper"
    heading_per_speed: bool = False
    progress_weight: float = 1.0
    smoothness_penalty: float = 0.0
    failure_penalty: float = 0.0
    gradient_steps_per_transition: float = 10.0  # gradient steps per collected environment transition
    # Every this many episodes the greedy policy drives the validation tracks (offline/learning/validation.py
    # VALIDATION_GROUPS); the exported policy is the one with the best finish rate so far. 0: the last.
    validate_every: int = 0
    # Early stopping: the run ends once this many validations in a row have not beaten the best score
    # (the drift after the peak, docs/training.md). 0: train all episodes.
    validation_patience: int = 0
    # ... counted only from a best of at least this validation score, %: a run still at the floor (not
    # learned to drive yet) has no peak to drift from.
    early_stop_min_score: float = 50.0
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


class Agent(abc.ABC):
    """What the training loop asks of an agent, and the scaffolding every agent shares.

    The loop calls act (exploring), observe (every batch of transitions), learning (whether gradient
    steps are due yet) and update (one gradient step); a checkpoint stores policy.state_dict() (the
    exported module) and state_dict() (all that a resume needs). A subclass builds its networks and
    optimisers after this __init__, names them in `state_names`, and states its actions' shape in the
    replay buffer and their mirror image.
    """

    state_names: tuple[str, ...]  # the networks and optimisers saved for resuming
    action_shape: tuple[int, ...]  # one action in the replay buffer: () an index, (1,) a number, (2,) a pair
    action_dtype: type

    def __init__(self, config: TrainingSettings, seed: int = 0):
        self.config = config
        self.seed = seed
        self.gradient_steps = 0
        self.transitions = 0  # collected, over the whole run
        torch.manual_seed(seed)  # the networks' initial weights
        self.rng = np.random.default_rng(seed)  # exploration, replay sampling and mirroring
        self.buffer = ReplayBuffer(config.buffer_size, self.action_shape, self.action_dtype, self.rng)

    @property
    @abc.abstractmethod
    def policy(self) -> nn.Module:
        """The module that is exported to ONNX."""

    @abc.abstractmethod
    def act(self, obs: np.ndarray, *, explore: bool, episodes_done: int = 0) -> np.ndarray:
        """Actions (N,) for observations (N, 12); exploring while training, the plain policy otherwise."""

    @abc.abstractmethod
    def learning(self, episodes_done: int) -> bool:
        """Whether gradient steps (and validation) are due after `episodes_done` episodes."""

    @abc.abstractmethod
    def update(self) -> dict[str, float]:
        """One gradient step; returns its losses and values for logging."""

    @abc.abstractmethod
    def mirror_actions(self, actions: torch.Tensor) -> torch.Tensor:
        """The actions of the mirrored track (a batch as the replay buffer samples it)."""

    def observe(self, obs, actions, rewards, next_obs, terminals) -> None:
        """Store N transitions (arrays with a leading N axis; terminals 1: no bootstrapping from next_obs)."""
        self.buffer.add(obs, np.asarray(actions).reshape(len(obs), *self.action_shape), rewards, next_obs,
                        terminals)
        self.transitions += len(obs)

    def sample(self) -> dict[str, torch.Tensor]:
        """A batch from the replay buffer; with mirror_augment a random half of it mirrored."""
        batch = self.buffer.sample(self.config.batch_size)
        if self.config.mirror_augment:
            flip = torch.from_numpy(self.rng.random(len(batch["obs"])) < 0.5)
            for key in ("obs", "next_obs"):
                batch[key] = torch.where(flip.unsqueeze(1), mirror_obs(batch[key]), batch[key])
            actions = batch["actions"]
            flip = flip.view(-1, *(1,) * len(self.action_shape))  # one flag per sample, any action width
            batch["actions"] = torch.where(flip, self.mirror_actions(actions), actions)
        return batch

    def state_dict(self) -> dict:
        """The networks and optimisers of state_names, the counters and the random generator's state."""
        return {
            **{name: getattr(self, name).state_dict() for name in self.state_names},
            "gradient_steps": self.gradient_steps,
            "transitions": self.transitions,
            "numpy_rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict) -> None:
        for name in self.state_names:
            getattr(self, name).load_state_dict(state[name])
        self.gradient_steps = int(state["gradient_steps"])
        self.transitions = int(state["transitions"])
        self.rng.bit_generator.state = state["numpy_rng"]


@dataclass(frozen=True)
class Algorithm:
    """One learning algorithm as the training loop, the checkpoints and `racer train` see it."""

    name: str  # "td3" | "dqn", the checkpoint's and the policy file's algorithm
    config_class: type[TrainingSettings]  # the hyperparameter dataclass
    agent_class: type[Agent]
    presets: dict[str, TrainingSettings]  # "paper", "fast"
    build_policy: Callable[[TrainingSettings], nn.Module]  # the exported module of a config
    angular_velocity: Callable[[np.ndarray], np.ndarray]  # actions (N,) -> rad/s, the contract's mapping
