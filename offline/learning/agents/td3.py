"""TD3 (Fujimoto et al. 2018): twin critics, target-policy smoothing, delayed actor and target updates.

Read top to bottom: the hyperparameters and their presets, the networks (the actor is the module
that is exported to ONNX: raw observation (batch, 12) -> normalised action (batch, 1) in [-1, 1],
mapped to a * TD3_MAX_ANGULAR_VELOCITY rad/s by the runtime; the race preset's (batch, 2), steering
and speed by contract.race_speeds), then the agent: acting with exploration noise and one gradient
step (the replay buffer, mirroring and the resume state are common.py's Agent), and last the
algorithm's record in the registry.

Optional CAPS regularisation (Mysore et al. 2021) adds to the actor loss a temporal term
|pi(s) - pi(s')| and a spatial term |pi(s) - pi(s + N(0, sigma))|, which smooths the steering.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from offline.learning.agents.common import FAST_RUN_SETTINGS, Agent, Algorithm, TrainingSettings
from offline.learning.agents.networks import ObservationScaler, gradient_step, mirror_obs, mlp, soft_update
from onboard import contract as C


@dataclass
class TD3Config(TrainingSettings):
    """The paper preset's values are the defaults (the paper and its original code)."""

    actor_hidden: tuple[int, ...] = (64, 64, 32)
    critic_hidden: tuple[int, ...] = (64, 64, 32)
    actor_lr: float = 1e-4
    critic_lr: float = 1e-3
    batch_size: int = 32
    gamma: float = 0.99
    tau: float = 0.005  # soft target update rate
    buffer_size: int = 20_000
    policy_delay: int = 2  # critic steps per actor and target update
    exploration_noise: float = 0.1  # std of N(0, .) added to the normalised action while training
    policy_noise: float = 0.2  # std of the target-policy smoothing noise, drawn per sample
    noise_clip: float = 0.5  # the smoothing noise is clipped to +/- this, per sample
    gradient_steps_per_transition: float = 10.0
    warmup_episodes: int = 100  # episodes of uniformly random actions before learning starts
    caps_temporal: float = 0.0  # weight of |pi(s) - pi(s')| in the actor loss
    caps_spatial: float = 0.0  # weight of |pi(s) - pi(s + noise)| in the actor loss
    caps_sigma: float = 0.05  # std of the spatial CAPS observation noise, track units
    grad_clip_norm: float = 0.0  # 0: no clipping
    # Weight of mean(z^2), z the actor's pre-tanh outputs, in the actor loss. Without it an action the
    # critic always wants more of (a racing speed) drives z far past the tanh's knee, where its gradient
    # vanishes (tanh'(5) = 2e-4) and the policy can no longer learn to brake. 0.01 holds z near 2-3
    # (tanh 0.96-0.99) at the cap. As the original SAC code's 1e-3 * mean(mu^2) on its pre-tanh mean.
    preactivation_penalty: float = 0.0


FAST = TD3Config(
    **FAST_RUN_SETTINGS,
    actor_lr=3e-4,
    critic_lr=1e-3,
    batch_size=512,
    exploration_noise=0.2,
    gradient_steps_per_transition=0.125,
    warmup_episodes=200,
    validation_patience=4,
    caps_temporal=0.5,
    caps_spatial=0.5,
)
PRESETS: dict[str, TD3Config] = {
    "paper": TD3Config(),
    "fast": FAST,
    # Racing: steering and speed, to the finish line, rewarded for progress along the track
    # (common.py TrainingSettings); trained under `--conditions random` (docs/training.md).
    "race": replace(
        FAST,
        validate_every=250,
        gradient_steps_per_transition=0.25,
        validation_patience=0,
        action="race",
        finish="line",
        reward="race",
        heading_per_speed=True,
        tracks="racing",
        progress_weight=2.0,
        smoothness_penalty=0.02,
        failure_penalty=0.5,
        preactivation_penalty=0.01,
    ),
}


# --- networks -----------------------------------------------------------------------------------------
class Actor(nn.Module):
    """Raw observation (batch, 12) -> normalised action (batch, width) in [-1, 1]. The exported module.
    width 1: steering; 2: steering and speed (racing).

    Mirror symmetric (option): steering pi(s) = (f(s) - f(mirror(s))) / 2, so the mirrored situation
    gets exactly the opposite turn and the policy cannot prefer one side; a racing speed is even,
    (f(s) + f(mirror(s))) / 2: the same on the mirrored track.
    """

    def __init__(self, hidden: tuple[int, ...], obs_scaling: bool, mirror_symmetric: bool, width: int = 1):
        super().__init__()
        self.scaler = ObservationScaler(obs_scaling)
        self.net = mlp([C.OBS_SIZE, *hidden, width])
        self.mirror_symmetric = mirror_symmetric
        self.width = width
        if width == 2:  # steering odd under the mirror, speed even (steering policies keep their state_dict)
            self.register_buffer("mirror_sign", torch.tensor([-1.0, 1.0]))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.squash(self.preactivation(obs))

    def preactivation(self, obs: torch.Tensor) -> torch.Tensor:
        """The network's outputs before the tanh: (batch, width), mirror symmetric (2, batch, width),
        the observation and its mirror image."""
        if self.mirror_symmetric:  # both views in one pass: (2, batch, 12)
            return self.net(self.scaler(torch.stack([obs, mirror_obs(obs)])))
        return self.net(self.scaler(obs))

    def squash(self, preactivation: torch.Tensor) -> torch.Tensor:
        """Pre-tanh outputs -> the normalised action (batch, width)."""
        if self.mirror_symmetric:
            both = torch.tanh(preactivation)
            if self.width == 1:
                return 0.5 * (both[0] - both[1])
            return 0.5 * (both[0] + self.mirror_sign * both[1])
        return torch.tanh(preactivation)


class TwinCritic(nn.Module):
    """TD3's two critics, computed together: (observation (batch, 12), action (batch, width)) -> Q (2, batch).

    Each critic is an MLP 12 + width -> hidden -> 1 (ReLU); every layer holds both critics' weights, shape
    (2, in, out), so one batched matrix product serves both (small networks on a CPU are bound by the
    number of operations, not by their size).
    """

    def __init__(self, hidden: tuple[int, ...], obs_scaling: bool, action_width: int = 1):
        super().__init__()
        self.scaler = ObservationScaler(obs_scaling)
        sizes = [C.OBS_SIZE + action_width, *hidden, 1]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
            bound = 1.0 / np.sqrt(fan_in)  # nn.Linear's default initialisation
            self.weights.append(nn.Parameter(torch.empty(2, fan_in, fan_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(2, 1, fan_out).uniform_(-bound, bound)))

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        x = torch.cat([self.scaler(obs), action], dim=1).expand(2, -1, -1)
        last = len(self.weights) - 1
        for i, (weight, bias) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = torch.baddbmm(bias, x, weight)
            if i < last:
                x = torch.relu(x)
        return x.squeeze(2)


def action_width(config: TD3Config) -> int:
    """Columns of the action: 2 for racing (steering, speed), else 1 (steering)."""
    return 2 if config.action == "race" else 1


def build_policy(config: TD3Config) -> Actor:
    width = action_width(config)
    return Actor(tuple(config.actor_hidden), config.obs_scaling, config.mirror_symmetric, width)


# --- the agent ----------------------------------------------------------------------------------------
class TD3Agent(Agent):
    state_names = ("actor", "critics", "actor_target", "critics_target", "actor_optimizer",
                   "critic_optimizer")
    action_shape = (1,)  # a normalised action in [-1, 1]; racing: (2,), steering and speed
    action_dtype = np.float32

    def __init__(self, config: TD3Config, seed: int = 0):
        self.action_shape = (action_width(config),)
        super().__init__(config, seed)
        self.torch_rng = torch.Generator().manual_seed(seed)  # the smoothing and CAPS noise
        self.actor = build_policy(config)
        self.critics = TwinCritic(tuple(config.critic_hidden), config.obs_scaling, action_width(config))
        self.actor_target = copy.deepcopy(self.actor)
        self.critics_target = copy.deepcopy(self.critics)
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=config.actor_lr)
        self.critic_optimizer = torch.optim.Adam(self.critics.parameters(), lr=config.critic_lr)

    @property
    def policy(self) -> Actor:
        return self.actor

    def learning(self, episodes_done: int) -> bool:
        """Learning (and the policy's own actions) start after the warm-up episodes."""
        return episodes_done >= self.config.warmup_episodes and self.buffer.size >= self.config.batch_size

    def act(self, obs: np.ndarray, *, explore: bool, episodes_done: int = 0) -> np.ndarray:
        """Normalised actions (N,) for observations (N, 12), racing (N, 2): random in warm-up, policy +
        noise when exploring, the plain policy otherwise."""
        size = len(obs) if self.action_shape == (1,) else (len(obs), *self.action_shape)
        if explore and episodes_done < self.config.warmup_episodes:
            return self.rng.uniform(-1.0, 1.0, size=size).astype(np.float32)
        with torch.no_grad():
            action = self.actor(torch.as_tensor(obs, dtype=torch.float32)).reshape(size).numpy()
        if explore:
            action = action + self.rng.normal(0.0, self.config.exploration_noise, size=size)
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    def mirror_actions(self, actions: torch.Tensor) -> torch.Tensor:
        if self.action_shape == (1,):
            return -actions  # the turn negated
        return actions * self.actor.mirror_sign  # the turn negated, a racing speed kept

    def _randn(self, like: torch.Tensor) -> torch.Tensor:
        return torch.randn(like.shape, generator=self.torch_rng)

    def update(self) -> dict[str, float]:
        """One critic gradient step; every policy_delay-th step also the actor and the targets."""
        cfg = self.config
        b = self.sample()
        with torch.no_grad():
            # Target-policy smoothing: clipped noise drawn independently for every sample.
            noise = (self._randn(b["actions"]) * cfg.policy_noise).clamp(-cfg.noise_clip, cfg.noise_clip)
            next_actions = (self.actor_target(b["next_obs"]) + noise).clamp(-1.0, 1.0)
            next_q = self.critics_target(b["next_obs"], next_actions).min(dim=0).values  # clipped double-Q
            target_q = b["rewards"] + cfg.gamma * (1.0 - b["terminals"]) * next_q
        q = self.critics(b["obs"], b["actions"])
        critic_loss = F.mse_loss(q[0], target_q) + F.mse_loss(q[1], target_q)
        gradient_step(self.critic_optimizer, critic_loss, self.critics.parameters(), cfg.grad_clip_norm)
        self.gradient_steps += 1
        stats = {"critic_loss": critic_loss.item(), "q": q[0].mean().item()}
        if self.gradient_steps % cfg.policy_delay == 0:
            actor_loss = self._actor_loss(b)
            gradient_step(self.actor_optimizer, actor_loss, self.actor.parameters(), cfg.grad_clip_norm)
            soft_update(self.actor_target, self.actor, cfg.tau)
            soft_update(self.critics_target, self.critics, cfg.tau)
            stats["actor_loss"] = actor_loss.item()
        return stats

    def _actor_loss(self, b: dict[str, torch.Tensor]) -> torch.Tensor:
        """-Q1(s, pi(s)), plus the CAPS terms and the pre-activation penalty; the actor runs on s, and for
        CAPS on s' and s + noise, in one pass."""
        cfg = self.config
        views = [b["obs"]]
        if cfg.caps_temporal > 0:
            views.append(b["next_obs"])
        if cfg.caps_spatial > 0:
            views.append(b["obs"] + cfg.caps_sigma * self._randn(b["obs"]))
        preactivation = self.actor.preactivation(torch.cat(views))
        actions = self.actor.squash(preactivation).split(len(b["obs"]))
        action = actions[0]
        actor_loss = -self.critics(b["obs"], action)[0].mean()
        if cfg.preactivation_penalty > 0:
            actor_loss = actor_loss + cfg.preactivation_penalty * (preactivation**2).mean()
        if cfg.caps_temporal > 0:
            actor_loss = actor_loss + cfg.caps_temporal * (action - actions[1]).abs().mean()
        if cfg.caps_spatial > 0:
            actor_loss = actor_loss + cfg.caps_spatial * (action - actions[-1]).abs().mean()
        return actor_loss

    def state_dict(self) -> dict:
        return {**super().state_dict(), "torch_rng": self.torch_rng.get_state()}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.torch_rng.set_state(state["torch_rng"])


ALGORITHM = Algorithm("td3", TD3Config, TD3Agent, PRESETS, build_policy,
                      C.td3_angular_velocity)  # normalised actions (N,) -> rad/s
