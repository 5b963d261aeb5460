"""`--conditions NAME` on racer evaluate, sil and train: an unknown name is one line and exit 2; the
name chosen is recorded (the evaluation JSON, the checkpoint, the ONNX training metadata)."""

from __future__ import annotations

import json

import pytest
import torch

from onboard.cli import main as racer
from onboard.control.policy import load_policy


@pytest.mark.parametrize("argv", [
    ["evaluate", "pursuit", "--suite", "segments", "--conditions", "dusk"],
    ["sil", "pursuit", "--track", "0x8", "--start", "C", "--conditions", "dusk"],
    ["train", "--algo", "td3", "--out", "never", "--conditions", "dusk"],
])
def test_an_unknown_name_is_one_line_and_exit_2(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert racer(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "unknown conditions 'dusk': choose one of ideal, lab, dim, bright, random" in err[0]
    assert not (tmp_path / "never").exists()


def test_the_evaluation_json_records_the_conditions(tmp_path, capsys):
    out = tmp_path / "lab.json"
    assert racer(["evaluate", "pursuit", "--track", "0x6", "--runs", "1", "--noise", "off",
                  "--conditions", "lab", "--json", str(out)]) == 0
    assert "world conditions lab" in capsys.readouterr().out
    assert json.loads(out.read_text())["settings"]["conditions"] == "lab"


def test_training_under_random_records_it_in_the_checkpoint_and_the_policy(tmp_path, capsys):
    run = tmp_path / "run"
    assert racer(["train", "--algo", "td3", "--episodes", "3", "--seed", "1", "--select", "last",
                  "--conditions", "random", "--out", str(run)]) == 0
    checkpoint = torch.load(run / "checkpoint.pt", weights_only=False)
    assert checkpoint["conditions"] == "random"
    policy = tmp_path / "td3.onnx"
    assert racer(["export", str(run), "--out", str(policy)]) == 0
    assert load_policy(policy).contract.metadata["training_conditions"] == "random"
    # Resuming under other conditions is refused.
    assert racer(["train", "--algo", "td3", "--episodes", "4", "--seed", "1", "--select", "last",
                  "--conditions", "lab", "--out", str(run), "--resume"]) == 2
    assert "conditions 'random' (asked 'lab')" in capsys.readouterr().err
