"""The training tracks: random track specs the parser accepts, and the robots split over the groups."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from offline.learning.agents import ALGORITHMS
from offline.learning.training_tracks import (
    RANDOMISED_GROUPS,
    TIGHT_GROUPS,
    make_training_sims,
    random_chain_specs,
    random_track_specs,
)
from offline.world.track import parse_spec
from onboard.errors import ConfigError


def test_random_tracks_are_two_segments_within_their_ranges_and_repeat_for_a_seed():
    specs = random_track_specs(np.random.default_rng(5), 200)
    assert specs == random_track_specs(np.random.default_rng(5), 200)
    for spec in specs:
        segments = parse_spec(spec)
        assert len(segments) == 2
        assert all(abs(s.angle_deg) <= 180 and s.angle_deg % 15 == 0 for s in segments)
    assert any(abs(s.angle_deg) > 90 for spec in specs for s in parse_spec(spec))  # beyond the paper's


def test_random_chains_are_six_paper_segments():
    for spec in random_chain_specs(np.random.default_rng(1), 20):
        angles = [s.angle_deg for s in parse_spec(spec)]
        assert len(angles) == 6 and all(abs(a) <= 90 and a % 15 == 0 for a in angles)


@pytest.mark.parametrize("num_envs", [64, 13, 5])
def test_randomised_tracks_split_the_robots_over_the_groups(num_envs):
    config = replace(ALGORITHMS["td3"].presets["fast"], num_envs=num_envs)
    sims = make_training_sims(config, noise=False, seed=3)
    assert sum(sim.num_envs for sim in sims) == num_envs
    if num_envs == 64:
        assert len(sims) == len(RANDOMISED_GROUPS) and {sim.width for sim in sims} == {1.5, 1.75, 2.0, 2.5}


def test_the_racing_set_up_adds_tight_bends_and_keeps_the_randomised_groups_tracks():
    fast = replace(ALGORITHMS["td3"].presets["fast"], num_envs=80)
    randomised = make_training_sims(fast, noise=False, seed=3)
    racing = make_training_sims(replace(fast, tracks="racing"), noise=False, seed=3)
    assert len(racing) == len(RANDOMISED_GROUPS) + len(TIGHT_GROUPS)
    assert sum(sim.num_envs for sim in racing) == 80 and {sim.num_envs for sim in racing} == {8}
    for plain, race in zip(randomised, racing[: len(RANDOMISED_GROUPS)], strict=True):
        assert plain._bank.specs == race._bank.specs  # the same tracks for the same seed
    for sim in racing[len(RANDOMISED_GROUPS):]:
        for spec in sim._bank.specs:
            segments = parse_spec(spec)
            assert all(4.0 <= s.inner_radius <= 6.0 and 90 <= abs(s.angle_deg) <= 180 for s in segments)


def test_the_paper_set_up_is_one_simulator_and_an_unknown_one_is_refused():
    config = ALGORITHMS["dqn"].presets["paper"]
    (sim,) = make_training_sims(config, noise=True, seed=0)
    assert sim.num_envs == 1
    with pytest.raises(ConfigError, match="unknown training track set-up 'spiral'"):
        make_training_sims(replace(config, tracks="spiral"), noise=False, seed=0)
