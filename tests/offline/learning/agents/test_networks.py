"""The networks' building blocks: mirror symmetry by construction, observation scaling."""

from __future__ import annotations

import numpy as np
import torch

from offline.learning.agents import dqn, td3
from offline.learning.agents.networks import ObservationScaler
from onboard import contract as C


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


def test_observation_scaler_maps_the_observation_box_to_minus_one_one_and_can_be_off():
    corners = torch.tensor([[-2.0, 0.0] * C.MARKER_COUNT, [2.0, C.PAD_Z] * C.MARKER_COUNT])
    scaled = ObservationScaler(True)(corners)
    expected = torch.tensor([[-1.0, -1.0] * C.MARKER_COUNT, [1.0, 1.0] * C.MARKER_COUNT])
    torch.testing.assert_close(scaled, expected)
    torch.testing.assert_close(ObservationScaler(False)(corners), corners)
