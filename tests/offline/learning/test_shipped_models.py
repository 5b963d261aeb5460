"""The ONNX policies shipped in models/: they load through the runtime and drive a short evaluation."""

from pathlib import Path

import numpy as np
import pytest

from offline.learning.evaluate import evaluate
from onboard import contract as C
from onboard.control.policy import load_policy

MODELS = Path(__file__).resolve().parents[3] / "models"
SHIPPED = {"td3.onnx": ("td3", False), "td3_noise.onnx": ("td3", True), "dqn.onnx": ("dqn", False),
           "dqn_noise.onnx": ("dqn", True)}
# A short evaluation: a straight, both 90-degree turns and an S-bend, from every start, clean and noisy.
SHORT_TRACKS = ["0", "-90", "90", "-45,45"]



def shipped(name: str) -> Path:
    path = MODELS / name
    if not path.exists():
        pytest.skip(f"models/{name} is not trained yet")
    return path


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_model_speaks_the_contract_it_claims(name):
    algorithm, noise = SHIPPED[name]
    policy = load_policy(shipped(name))
    meta = policy.contract.metadata
    assert policy.contract.algorithm == algorithm
    assert meta["training_preset"] == "fast"
    assert meta["training_noise"] == ("true" if noise else "false")
    assert policy.contract.control_rate_hz == C.CONTROL_RATE_HZ
    state = np.tile(np.array([C.PAD_X, C.PAD_Z], dtype=np.float32), (4, C.MARKER_COUNT))
    w = policy.act(state, np.zeros(4))
    assert w.shape == (4,) and np.all(np.abs(w) <= C.TD3_MAX_ANGULAR_VELOCITY + 1e-9)


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_model_finishes_a_short_evaluation(name):
    result = evaluate(str(shipped(name)), suites=["track"], tracks=SHORT_TRACKS, noise="both", runs=1, seed=0)
    groups = result["suites"]["track"]["groups"]
    finished = sum(g["finished"] for g in groups.values())
    episodes = sum(g["episodes"] for g in groups.values())
    assert episodes == 2 * len(SHORT_TRACKS) * 3
    assert finished == episodes, {k: g["finishes_per_start"] for k, g in groups.items()}


def test_the_shipped_racing_model_sets_its_speed_and_laps_a_straight_to_the_finish_line():
    from offline.world.sim import BatchSim

    policy = load_policy(shipped("td3_race.onnx"))
    contract = policy.contract
    assert contract.learned_speed and contract.contract_version == 2
    meta = contract.metadata
    assert meta["training_preset"] == "race" and meta["training_conditions"] == "random"
    sim = BatchSim(3, tracks=["0"], starts=["L", "C", "R"], finish="line", autoreset=False, seed=0)
    obs = sim.reset(seed=0)
    for _ in range(400):
        w, v = contract.speeds(policy.outputs(obs))
        assert np.all((v >= 0.0) & (v <= C.RACE_MAX_SPEED_UNITS_S)) and np.all(np.abs(w) <= 0.8)
        obs, _, _, _, info = sim.step(w, v)
    assert not np.isnan(info["lap_time_s"]).any()  # every start crossed the line
    speed_units_s = info["distance_units"] / info["lap_time_s"]
    assert np.all(speed_units_s > C.LINEAR_SPEED_UNITS_S)  # faster than the paper's constant speed
