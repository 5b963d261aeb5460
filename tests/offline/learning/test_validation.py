"""Choosing the exported policy: the best validation score so far, a later policy winning a tie."""

from __future__ import annotations

import torch
from torch import nn

from offline.learning.validation import (
    VALIDATION_GROUPS,
    VALIDATION_ROBOTS,
    PolicySelection,
    make_validation_sims,
)


def _policy(value: float) -> nn.Module:
    module = nn.Linear(1, 1)
    with torch.no_grad():
        module.weight.fill_(value)
    return module


def test_the_best_score_is_kept_a_tie_goes_to_the_later_policy_and_the_history_grows():
    selection = PolicySelection()
    assert selection.policy_state is None and selection.record is None  # nothing validated: the current one
    for episode, (value, score) in enumerate([(1.0, 40.0), (2.0, 70.0), (3.0, 55.0), (4.0, 70.0)], start=1):
        selection.consider(_policy(value), 250 * episode, {"score": score})
    assert selection.record["rule"] == "best validation" and selection.record["episode"] == 1000
    assert selection.policy_state["weight"].item() == 4.0
    assert selection.record["history"] == [[250, 40.0], [500, 70.0], [750, 55.0], [1000, 70.0]]


def test_the_chosen_state_is_a_copy_and_a_resumed_selection_continues():
    policy = _policy(1.0)
    selection = PolicySelection()
    selection.consider(policy, 250, {"score": 50.0})
    with torch.no_grad():
        policy.weight.fill_(9.0)  # training goes on
    assert selection.policy_state["weight"].item() == 1.0
    checkpoint = {"policy_state": selection.policy_state, "selection": selection.record}
    resumed = PolicySelection.from_checkpoint(checkpoint)
    resumed.consider(_policy(2.0), 500, {"score": 10.0})
    assert resumed.record["episode"] == 250 and resumed.record["history"] == [[250, 50.0], [500, 10.0]]
    assert PolicySelection.from_checkpoint({"selection": {"rule": "last"}}).record is None


def test_validation_has_one_simulator_of_its_robots_per_group():
    sims = make_validation_sims(noise=False)
    assert len(sims) == len(VALIDATION_GROUPS)
    assert all(sim.num_envs == VALIDATION_ROBOTS for sim in sims)
    assert [sim.width for sim in sims] == [group[5] for group in VALIDATION_GROUPS]


def test_the_selection_goes_stale_after_patience_validations_without_a_better_score():
    selection = PolicySelection()
    scores = [40.0, 70.0, 55.0, 70.0, 60.0]
    stale = []
    for episode, score in enumerate(scores, start=1):
        selection.consider(_policy(score), 125 * episode, {"score": score})
        stale.append(selection.stale(3))
    # 70 at the second validation; a tie (the fourth) does not beat it, so the fifth is the third without
    assert stale == [False, False, False, False, True]
    assert not selection.stale(0) and not PolicySelection().stale(3)
    assert not selection.stale(3, min_score=75.0)  # a best below the floor is no peak to stop after
    selection.consider(_policy(1.0), 750, {"score": 80.0})
    assert not selection.stale(3)


def test_the_stress_groups_see_their_own_worlds_whatever_the_run_trains_on():
    groups = {name: (sim, group) for sim, (name, *group) in zip(make_validation_sims(noise=False),
                                                                VALIDATION_GROUPS, strict=True)}
    narrow = groups["width 1.5, track noise"][0]
    assert narrow.track_noise and narrow.width == 1.5
    assert not groups["long chains"][0].track_noise
    assert groups["random conditions"][0]._dynamics is not None  # the random world: limiter, latency, ...
    assert groups["long chains"][0]._dynamics is None  # the ideal world
    bends_sim = groups["tight bends"][0]
    bends_sim.reset(seed=0)
    bends = bends_sim.track_specs  # robot i drives the group's track i
    for spec in bends:  # a 5-pair lead-in, then an S of 45-90 degrees or one turn of 90-180 degrees
        lead_in, *turns = spec.split(",")
        assert lead_in == "0x5"
        angles = [int(part.split("@")[0]) for part in turns if "@" in part]
        radii = {float(part.split("@")[1]) for part in turns if "@" in part}
        assert len(radii) == 1 and 4.0 <= radii.pop() <= 6.0
        if len(angles) == 2:
            assert angles[0] == -angles[1] and 45 <= abs(angles[0]) <= 90
        else:
            assert len(angles) == 1 and 90 <= abs(angles[0]) <= 180 and turns[-1] == "0x6"
    assert sum(len(spec.split(",")) == 3 and spec.endswith("0x6") for spec in bends) == len(bends) // 2
