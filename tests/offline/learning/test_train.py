"""The training loop end to end on tiny runs (through `racer train`): rewards.csv / rewards.png /
checkpoint, the validated choice, resume and its refusals."""

from __future__ import annotations

import csv

import pytest
import torch

from offline.learning.checkpoints import load_policy_module, read_checkpoint
from offline.learning.validation import VALIDATION_GROUPS
from onboard.cli import main


def rows(out):
    with open(out / "rewards.csv", newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("algo", ["td3", "dqn"])
def test_tiny_run_writes_rewards_and_a_resumable_checkpoint(algo, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--algo", algo, "--episodes", "3", "--seed", "2", "--out", str(out)]) == 0
    assert "trained" in capsys.readouterr().out
    first = rows(out)
    assert len(first) >= 3 and list(first[0]) == ["episode", "reward", "steps", "progress", "finished",
                                                  "segments"]
    assert all(int(r["steps"]) > 0 and 0.0 <= float(r["progress"]) <= 1.0 for r in first)
    assert all(r["segments"] for r in first)  # the track spec of each episode
    assert (out / "rewards.png").stat().st_size > 1000 and (out / "replay.npz").is_file()
    checkpoint = read_checkpoint(out / "checkpoint.pt")
    assert checkpoint["episodes"] == len(first) and checkpoint["seed"] == 2
    # the exported policy is chosen on the validation tracks (here: the only, final, validation)
    selection = checkpoint["selection"]
    assert selection["rule"] == "best validation" and selection["episode"] == len(first)
    assert set(selection["validation"]) == {name for name, *_ in VALIDATION_GROUPS} | {"score"}
    assert all(0.0 <= v <= 100.0 for v in selection["validation"].values())
    module, meta = load_policy_module(out / "checkpoint.pt")
    assert meta["algo"] == algo and meta["preset"] == "fast" and meta["config"]["tracks"] == "randomised"
    slim, slim_meta = load_policy_module(out / "policy.pt")  # the shippable checkpoint: same policy
    assert slim_meta == meta and "agent_state" not in read_checkpoint(out / "policy.pt")
    for name, tensor in module.state_dict().items():
        assert torch.equal(slim.state_dict()[name], tensor)

    # a second run into the same directory must be asked to resume, and resuming continues the log
    more = len(first) + 5  # robots end episodes together, so the first run may have overshot 3
    again = ["train", "--algo", algo, "--episodes", str(more), "--seed", "2", "--out", str(out)]
    assert main(again) != 0
    assert "--resume" in capsys.readouterr().err
    assert main([*again, "--resume"]) == 0
    resumed = rows(out)
    assert len(resumed) >= more and resumed[: len(first)] == first
    assert read_checkpoint(out / "checkpoint.pt")["total_env_steps"] > checkpoint["total_env_steps"]


def test_resume_refuses_other_settings_and_missing_checkpoints(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--algo", "td3", "--episodes", "1", "--select", "last", "--out", str(out)]) == 0
    checkpoint = read_checkpoint(out / "checkpoint.pt")
    assert checkpoint["selection"] == {"rule": "last"} and checkpoint["config"]["validate_every"] == 0
    capsys.readouterr()
    assert main(["train", "--algo", "td3", "--noise", "--episodes", "2", "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("racer train: error:") and "noise" in err and len(err.splitlines()) == 1
    assert main(["train", "--algo", "td3", "--out", str(tmp_path / "empty"), "--resume"]) == 2
    assert "no checkpoint" in capsys.readouterr().err
