"""The networks' building blocks: observation scaling, the mirror image of an observation, the MLP,
and their updates: the gradient step and the soft target update.

Mirror symmetry: the track seen in a mirror is another valid track. Mirroring negates every marker's
lateral x (z and the ascending-z order stay), swaps the roles of left and right markers, negates the
heading error and keeps the reward. So a mirrored transition (obs with x negated, turn negated) is as
true as the original; the agents use this to remove any left/right bias (mirror-symmetric networks,
mirrored replay batches).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from onboard import contract as C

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


def mlp(sizes: list[int], activation=nn.ReLU) -> nn.Sequential:
    """Linear layers of the given sizes with `activation` between them (none after the last)."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(activation())
    return nn.Sequential(*layers)


def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """target <- tau * source + (1 - tau) * target, parameter by parameter."""
    with torch.no_grad():
        torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)


def gradient_step(optimizer: torch.optim.Optimizer, loss: torch.Tensor, parameters, clip_norm: float) -> None:
    """Backpropagate `loss` and step `optimizer`, the gradient norm of `parameters` clipped at clip_norm
    first (0: no clipping)."""
    optimizer.zero_grad()
    loss.backward()
    if clip_norm > 0:
        nn.utils.clip_grad_norm_(parameters, clip_norm)
    optimizer.step()
