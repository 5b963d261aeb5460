"""The statistics across seeds, on cases worked by hand and against scipy itself."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.stats

from offline.sweep import stats


def test_iqm_is_the_mean_of_the_middle_half():
    assert stats.iqm(range(1, 9)) == pytest.approx(4.5)  # (3 + 4 + 5 + 6) / 4
    assert stats.iqm([0, 100, 100, 100]) == pytest.approx(100.0)  # one broken seed of four is cut
    assert stats.iqm([10, 20, 30, 40, 1000, -1000, 25, 35]) == pytest.approx(np.mean([20, 25, 30, 35]))


def test_equal_scores_have_a_zero_width_interval_and_one_seed_has_none():
    result = stats.aggregates({"a": [100.0, 100.0, 100.0], "b": [90.0, 90.0, 90.0]})
    # every seed agrees within each task, and the bootstrap resamples seeds within tasks: no spread at all
    assert result["mean"] == {"value": pytest.approx(95.0), "ci": (pytest.approx(95.0), pytest.approx(95.0))}
    same = stats.aggregates({"a": [97.0, 97.0]})
    assert same["iqm"]["ci"] == (pytest.approx(97.0), pytest.approx(97.0))
    single = stats.aggregates({"a": [80.0], "b": [60.0]})
    assert single["mean"] == {"value": 70.0, "ci": None} and single["iqm"]["ci"] is None


def test_a_single_task_interval_is_scipys_percentile_bootstrap():
    scores = [99.4, 100.0, 97.6, 88.2, 100.0, 95.3]
    ours = stats.stratified_ci([scores], stats.iqm)
    def iqm(x, axis):
        return scipy.stats.trim_mean(x, 0.25, axis=axis)

    theirs = scipy.stats.bootstrap((np.array(scores),), iqm, n_resamples=stats.RESAMPLES, method="percentile",
                                   rng=np.random.default_rng(stats.RANDOM_STATE)).confidence_interval
    assert ours == (pytest.approx(theirs.low), pytest.approx(theirs.high))
    assert ours[0] <= stats.iqm(scores) <= ours[1]


def test_the_bootstrap_is_stratified_by_task_and_reproducible():
    per_task = {"segments": [100.0, 99.0, 98.0, 60.0], "oval": [100.0, 100.0, 50.0, 100.0]}
    first = stats.aggregates(per_task)
    assert first == stats.aggregates(per_task)  # fixed random state
    # a hand-written stratified bootstrap: seeds drawn again within each task, the mean of all scores
    rng = np.random.default_rng(0)
    a, b = (np.array(v) for v in per_task.values())
    means = [np.mean(np.concatenate([rng.choice(a, len(a)), rng.choice(b, len(b))])) for _ in range(20000)]
    low, high = np.percentile(means, [2.5, 97.5])
    assert first["mean"]["value"] == pytest.approx(np.mean([*a, *b]))
    assert first["mean"]["ci"][0] == pytest.approx(low, abs=1.0)
    assert first["mean"]["ci"][1] == pytest.approx(high, abs=1.0)
    # every resample of a stratified bootstrap keeps each task's share: 4 of 8 scores from each. Pooled
    # resampling would sometimes draw 8 oval scores of 100; the stratified bound stays below that.
    assert first["mean"]["ci"][1] < 100.0


def test_the_performance_profile_counts_scores_at_or_above_each_threshold():
    per_task = {"a": [100.0, 50.0, 0.0], "b": [100.0, 100.0, 75.0]}
    profile = stats.performance_profile(per_task, taus=(0.0, 50.0, 75.0, 100.0))
    assert profile["tau"] == [0.0, 50.0, 75.0, 100.0]
    assert profile["fraction"] == pytest.approx([1.0, 5 / 6, 4 / 6, 3 / 6])
    for low, fraction, high in zip(profile["low"], profile["fraction"], profile["high"], strict=True):
        assert 0.0 <= low <= fraction <= high <= 1.0
    assert profile["low"][0] == profile["high"][0] == 1.0  # every score is >= 0
    assert stats.performance_profile({"a": [90.0]}, taus=(50.0,))["low"] == [None]
