"""`racer export`: a checkpoint (or a training directory) to a policy file carrying its training settings;
a missing or foreign checkpoint is one line of error and no file."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from offline.learning.export import random_observations
from onboard.cli import main as racer
from onboard.control.policy import load_policy


@pytest.mark.parametrize("algo", ["td3", "dqn"])
def test_racer_export_writes_a_checkpoints_policy_with_its_training_settings(tmp_path, algo, capsys):
    import dataclasses

    from offline.learning.agents import ALGORITHMS
    from offline.learning.checkpoints import load_policy_module

    config = ALGORITHMS[algo].config_class(obs_scaling=True, mirror_symmetric=True)
    module = ALGORITHMS[algo].build_policy(config)
    (tmp_path / "run").mkdir()
    checkpoint = tmp_path / "run" / "checkpoint.pt"
    torch.save({"algo": algo, "preset": "fast", "noise": False, "seed": 5, "episodes": 12,
                "config": dataclasses.asdict(config), "policy_state": module.state_dict()}, checkpoint)
    out = tmp_path / "models" / f"{algo}.onnx"
    given = checkpoint if algo == "dqn" else checkpoint.parent  # a training directory works as well
    assert racer(["export", str(given), "--out", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out

    policy = load_policy(out)
    assert policy.contract.algorithm == algo
    meta = policy.contract.metadata
    assert (meta["training_preset"], meta["training_noise"], meta["training_seed"]) == ("fast", "false", "5")
    assert json.loads(meta["training_config"])["obs_scaling"] is True
    obs = random_observations(500, seed=3)
    reference, _ = load_policy_module(checkpoint)
    with torch.no_grad():
        expected = reference(torch.from_numpy(obs)).numpy()
    assert np.max(np.abs(policy.outputs(obs) - expected)) <= 1e-5 * max(1.0, np.abs(expected).max())


def test_racer_export_refuses_a_missing_or_foreign_checkpoint(tmp_path, capsys):
    assert racer(["export", str(tmp_path / "none.pt"), "--out", str(tmp_path / "p.onnx")]) == 2
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": [1, 2, 3]}, foreign)
    assert racer(["export", str(foreign), "--out", str(tmp_path / "p.onnx")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("racer export: error:") for line in err)
    assert not (tmp_path / "p.onnx").exists()


def test_racer_export_of_a_directory_without_a_checkpoint_takes_its_policy(tmp_path, capsys):
    shipped = Path(__file__).resolve().parents[3] / "models" / "td3" / "policy.pt"
    (tmp_path / "td3").mkdir()
    shutil.copy(shipped, tmp_path / "td3" / "policy.pt")
    out = tmp_path / "td3.onnx"
    assert racer(["export", str(tmp_path / "td3"), "--out", str(out)]) == 0
    exported = load_policy(out).contract.metadata
    ships = load_policy(shipped.parents[1] / "td3.onnx").contract.metadata
    for key in ("training_seed", "training_conditions", "training_episodes"):
        assert exported[key] == ships[key]
