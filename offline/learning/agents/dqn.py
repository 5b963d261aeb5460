"""DQN (Mnih et al. 2015) with a target network, and the Double-DQN target (van Hasselt et al. 2016).

Read top to bottom: the hyperparameters and their two presets, the Q-network (the module that is
exported to ONNX: raw observation (batch, 12) -> q_values (batch, 2); action index 0 turns left, 1
right, as DQN_ANGULAR_VELOCITIES in onboard/contract.py), then the agent: epsilon-greedy acting and
one gradient step (the replay buffer, mirroring and the resume state are common.py's Agent), and last
the algorithm's record in the registry.

The paper's original code bootstrapped from the online network itself; here the target always comes
from a separate target network, copied from the online one every `target_update_interval` steps.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from offline.learning.agents.common import FAST_RUN_SETTINGS, Agent, Algorithm, TrainingSettings
from offline.learning.agents.networks import ObservationScaler, gradient_step, mirror_obs, mlp
from onboard import contract as C

NUM_ACTIONS = len(C.DQN_ANGULAR_VELOCITIES)
_SWAP_ACTIONS = [1, 0]  # the mirror image of "left" is "right"


@dataclass
class DQNConfig(TrainingSettings):
    """The paper preset's values are the defaults (the paper and its original code)."""

    hidden: tuple[int, ...] = (1024, 512)
    lr: float = 1e-4
    batch_size: int = 64
    gamma: float = 0.95
    buffer_size: int = 50_000
    epsilon_start: float = 1.0
    epsilon_decay: float = 0.9999  # epsilon is multiplied by this per transition ...
    epsilon_end: float = 0.001  # ... down to this
    gradient_steps_per_transition: float = 10.0
    target_update_interval: int = 1000  # gradient steps between hard copies into the target network
    double_dqn: bool = False  # pick the next action with the online net, value it with the target
    huber_loss: bool = False  # smooth L1 instead of the paper's MSE
    grad_clip_norm: float = 0.0  # 0: no clipping


PRESETS: dict[str, DQNConfig] = {
    "paper": DQNConfig(),
    "fast": DQNConfig(
        **FAST_RUN_SETTINGS,
        lr=3e-4,
        batch_size=128,
        epsilon_decay=0.99998,
        epsilon_end=0.02,
        gradient_steps_per_transition=1 / 64,
        target_update_interval=500,
        double_dqn=True,
        huber_loss=True,
    ),
}


# --- network ------------------------------------------------------------------------------------------
class QNetwork(nn.Module):
    """Raw observation (batch, 12) -> q_values (batch, 2). The exported module.

    Mirror symmetric (option): Q(s) = (f(s) + swap(f(mirror(s)))) / 2, so the mirrored situation values
    "left" exactly as the original values "right", and the policy cannot prefer one side.
    """

    def __init__(self, hidden: tuple[int, ...], obs_scaling: bool, mirror_symmetric: bool):
        super().__init__()
        self.scaler = ObservationScaler(obs_scaling)
        self.net = mlp([C.OBS_SIZE, *hidden, NUM_ACTIONS])
        self.mirror_symmetric = mirror_symmetric

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        q = self.net(self.scaler(obs))
        if self.mirror_symmetric:
            q = 0.5 * (q + self.net(self.scaler(mirror_obs(obs)))[:, _SWAP_ACTIONS])
        return q


def build_policy(config: DQNConfig) -> QNetwork:
    return QNetwork(tuple(config.hidden), config.obs_scaling, config.mirror_symmetric)


# --- the agent ----------------------------------------------------------------------------------------
class DQNAgent(Agent):
    state_names = ("q_network", "target_network", "optimizer")
    action_shape = ()  # an action index
    action_dtype = np.int64

    def __init__(self, config: DQNConfig, seed: int = 0):
        super().__init__(config, seed)
        self.q_network = build_policy(config)
        self.target_network = copy.deepcopy(self.q_network)
        self.optimizer = torch.optim.Adam(self.q_network.parameters(), lr=config.lr)

    @property
    def policy(self) -> QNetwork:
        return self.q_network

    @property
    def epsilon(self) -> float:
        cfg = self.config
        return max(cfg.epsilon_end, cfg.epsilon_start * cfg.epsilon_decay**self.transitions)

    def learning(self, episodes_done: int) -> bool:
        return self.buffer.size >= self.config.batch_size

    def act(self, obs: np.ndarray, *, explore: bool, episodes_done: int = 0) -> np.ndarray:
        """Action indices (N,): epsilon-greedy when exploring, greedy otherwise."""
        with torch.no_grad():
            greedy = self.q_network(torch.as_tensor(obs, dtype=torch.float32)).argmax(dim=1).numpy()
        if not explore:
            return greedy
        random = self.rng.integers(0, NUM_ACTIONS, size=len(obs))
        return np.where(self.rng.random(len(obs)) < self.epsilon, random, greedy)

    @staticmethod
    def mirror_actions(actions: torch.Tensor) -> torch.Tensor:
        return NUM_ACTIONS - 1 - actions  # left and right swapped

    def update(self) -> dict[str, float]:
        """One gradient step on the TD error; a hard target copy every target_update_interval steps."""
        cfg = self.config
        b = self.sample()
        with torch.no_grad():
            next_q_target = self.target_network(b["next_obs"])
            if cfg.double_dqn:
                next_actions = self.q_network(b["next_obs"]).argmax(dim=1, keepdim=True)
                next_value = next_q_target.gather(1, next_actions).squeeze(1)
            else:
                next_value = next_q_target.max(dim=1).values
            target_q = b["rewards"] + cfg.gamma * (1.0 - b["terminals"]) * next_value
        q = self.q_network(b["obs"]).gather(1, b["actions"].unsqueeze(1)).squeeze(1)
        loss = F.smooth_l1_loss(q, target_q) if cfg.huber_loss else F.mse_loss(q, target_q)
        gradient_step(self.optimizer, loss, self.q_network.parameters(), cfg.grad_clip_norm)
        self.gradient_steps += 1
        if self.gradient_steps % cfg.target_update_interval == 0:
            self.target_network.load_state_dict(self.q_network.state_dict())
        return {"loss": loss.item(), "q": q.mean().item(), "epsilon": self.epsilon}


ALGORITHM = Algorithm("dqn", DQNConfig, DQNAgent, PRESETS, build_policy,
                      C.dqn_angular_velocity)  # action indices (N,) -> rad/s
