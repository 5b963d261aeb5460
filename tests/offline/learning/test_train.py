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


def test_a_run_stops_once_its_validation_has_gone_stale(tmp_path, monkeypatch):
    from offline.learning import validation
    from offline.learning.train import train
    from offline.learning.validation import PolicySelection

    monkeypatch.setattr(validation, "VALIDATION_ROBOTS", 6)  # small and short validations: seconds
    monkeypatch.setattr(validation, "VALIDATION_MAX_STEPS", 60)
    cap = 400
    checkpoint = train("td3", episodes=cap, out=tmp_path / "run", progress=False,
                       overrides={"num_envs": 8, "max_steps": 40, "warmup_episodes": 0, "batch_size": 32,
                                  "validate_every": 4, "validation_patience": 2, "early_stop_min_score": 0.0})
    history = checkpoint["selection"]["history"]
    stale_at = [PolicySelection(record={"history": history[:i]}).stale(2, 0.0)
                for i in range(1, len(history) + 1)]
    # it stopped at the first validation that left the best two validations behind, long before the cap
    assert stale_at[-1] and not any(stale_at[:-1])
    assert checkpoint["episodes"] == history[-1][0] < cap
    best = max(score for _, score in history)
    assert checkpoint["selection"]["validation"]["score"] == best


def test_the_fast_td3_stops_early_and_the_others_train_every_episode():
    from offline.learning.agents import ALGORITHMS

    fast = ALGORITHMS["td3"].presets["fast"]
    assert (fast.validate_every, fast.validation_patience) == (125, 4)
    assert fast.gradient_steps_per_transition == 0.125
    assert fast.early_stop_min_score == 50.0
    assert ALGORITHMS["dqn"].presets["fast"].validation_patience == 0
    assert all(ALGORITHMS[a].presets["paper"].validation_patience == 0 for a in ("td3", "dqn"))
