"""The evaluation suites: pursuit and exported policies through onboard.control.policy in the batched
simulator; deterministic under a seed."""


import pytest
import torch
from torch import nn

from offline.learning.evaluate import STRESS, evaluate
from offline.learning.export import export_module
from onboard import contract as C


def constant_turn():
    """A TD3 'policy' that always steers fully left (tanh(10) = 1 - 4e-9): it cannot follow a straight."""
    net = nn.Sequential(nn.Linear(12, 1), nn.Tanh())
    with torch.no_grad():
        net[0].weight.zero_()
        net[0].bias.fill_(10.0)
    return net


@pytest.fixture(scope="module")
def always_left(tmp_path_factory):
    path = tmp_path_factory.mktemp("left") / "left.onnx"
    return str(export_module(constant_turn(), path, C.PolicyContract("td3")))


def test_pursuit_through_load_policy_finishes_a_straight_from_every_start():
    result = evaluate("pursuit", suites=["track"], tracks=["0"], noise="off", runs=1, seed=0)
    (group,) = result["suites"]["track"]["groups"].values()
    assert group["episodes"] == 3
    assert group["finishes_per_start"] == {"L": 1, "C": 1, "R": 1}
    assert group["finish_pct"] == 100.0 and group["avg_distance_pct"] == 100.0
    assert group["deviation"] < 0.5  # it stays near the centre line
    assert group["mean_steps"] > 100  # 15 units at 0.1 units per step


def test_a_policy_that_only_turns_left_fails_and_never_changes_its_command(always_left):
    result = evaluate(always_left, suites=["track"], tracks=["0"], noise="off", runs=1, seed=0)
    (group,) = result["suites"]["track"]["groups"].values()
    assert group["finish_pct"] == 0.0
    assert group["avg_distance_pct"] < 50.0
    assert group["jitter"] == 0.0  # a constant command has no step-to-step change


def test_evaluation_is_deterministic_under_a_seed():
    kwargs = dict(suites=["track"], tracks=["-45,45"], noise="on", runs=2)
    first = evaluate("pursuit", seed=3, **kwargs)
    again = evaluate("pursuit", seed=3, **kwargs)
    other = evaluate("pursuit", seed=4, **kwargs)
    assert first == again
    (a,), (b,) = (r["suites"]["track"]["groups"].values() for r in (first, other))
    assert a["deviation"] != b["deviation"]  # other marker noise, other path





def test_segments_suite_runs_the_169_tracks_and_splits_them_by_turn_direction():
    result = evaluate("pursuit", suites=["segments"], tracks=[], noise="off", seed=0)
    groups = result["suites"]["segments"]["groups"]
    assert groups["no-noise track"]["episodes"] == 169
    left, right = groups["no-noise track, turning left"], groups["no-noise track, turning right"]
    assert left["episodes"] == right["episodes"] == 78  # 169 minus the 13 whose angles cancel, halved
    assert left["mean_steps"] == pytest.approx(right["mean_steps"], rel=0.02)  # mirror images


def test_oval_suite_counts_finishes_per_direction_and_start():
    result = evaluate("pursuit", suites=["oval"], tracks=[], noise="off", runs=1, seed=0)
    groups = result["suites"]["oval"]["groups"]
    assert set(groups) == {"no-noise track, CW", "no-noise track, ACW", "no-noise track, total"}
    assert groups["no-noise track, total"]["episodes"] == 6
    for direction in ("CW", "ACW"):
        g = groups[f"no-noise track, {direction}"]
        assert set(g["finishes_per_start"]) == {"L", "C", "R"}
        assert sum(g["finishes_per_start"].values()) == g["finished"]
        assert g["mean_steps"] > 900  # 90 pairs at 0.1 units per step


def test_stress_suite_finds_where_the_baseline_breaks():
    result = evaluate("pursuit", suites=["stress"], tracks=[], noise="off", runs=1, seed=0)
    groups = result["suites"]["stress"]["groups"]
    assert len(groups) == len(STRESS) == 10
    tight = groups["no-noise track, tight S-bends, inner radius 4"]
    assert tight["episodes"] == 12 and tight["finish_pct"] < 100.0
    assert groups["no-noise track, segments, width 1.5"]["condition"] == "camera paper, width 1.5"
    noisy = groups["no-noise track, segments, detection noise 0.1"]
    clean = groups["no-noise track, segments, d435 camera"]
    assert noisy["jitter"] > clean["jitter"]  # noisy detections make the steering change more
