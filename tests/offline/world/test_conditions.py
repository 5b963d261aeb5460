"""The named world conditions: each draws within its ranges, reproducibly from a seed; ideal is ideal;
unknown names are a one-line error."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from offline.world.conditions import CONDITIONS, IDEAL_SAMPLE, conditions, range_names
from onboard.errors import ConfigError


@pytest.mark.parametrize("name", list(CONDITIONS))
def test_each_condition_draws_within_its_ranges_and_reproducibly(name):
    named = conditions(name)
    first = [named.draw(np.random.default_rng(7)) for _ in range(1)]
    rng_a, rng_b = np.random.default_rng(11), np.random.default_rng(11)
    a = [named.draw(rng_a) for _ in range(200)]
    b = [named.draw(rng_b) for _ in range(200)]
    assert a == b and first[0] == named.draw(np.random.default_rng(7))
    for field in range_names():
        low, high = getattr(named, field)
        values = np.array([getattr(s, field) for s in a])
        assert np.all((low <= values) & (values <= high)), field
        if high > low:  # a range, not a fixed value: it is actually drawn over
            assert values.std() > 0.1 * (high - low) / np.sqrt(12), field
    assert all(s.acceleration_limits == named.acceleration_limits for s in a)
    assert all(s.name == name for s in a)


def test_ideal_changes_nothing_and_random_covers_every_other_condition():
    assert conditions("ideal").fixed()
    assert conditions("ideal").draw(np.random.default_rng(0)).is_ideal
    assert IDEAL_SAMPLE.exposure_ms == IDEAL_SAMPLE.latency_ms == IDEAL_SAMPLE.read_noise == 0.0
    wide = conditions("random")
    for name in ("lab", "dim", "bright"):
        other = conditions(name)
        assert not other.draw(np.random.default_rng(0)).is_ideal
        for field in range_names():
            assert getattr(wide, field)[0] <= getattr(other, field)[0], (name, field)
            assert getattr(other, field)[1] <= getattr(wide, field)[1], (name, field)


def test_lab_is_the_papers_room():
    lab = conditions("lab")
    assert lab.exposure_ms == (20.0, 33.0)  # indoor auto exposure at 30 fps
    assert lab.rolling_shutter_ms[0] > 0 and lab.latency_ms[0] > 0
    assert lab.acceleration_limits and lab.placement_error_m[0] > 0


def test_an_unknown_name_is_a_config_error_naming_the_choices():
    with pytest.raises(ConfigError, match="unknown conditions 'dusk': choose one of ideal, lab, dim"):
        conditions("dusk")
    assert ConfigError.exit_code == 2


def test_a_range_must_be_ordered():
    with pytest.raises(ValueError, match="latency_ms range"):
        dataclasses.replace(conditions("lab"), latency_ms=(50.0, 10.0))
