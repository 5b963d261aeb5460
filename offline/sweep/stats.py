"""Statistics across the seeds of one configuration, as Agarwal et al. advise ("Deep reinforcement
learning at the edge of the statistical precipice", NeurIPS 2021; the rliable library).

The scores are a table: one row per seed (a trial), one column per task (an evaluation row, e.g.
"segments: noise track"), each a finish %. The interquartile mean (IQM) is the mean of the middle 50 %
of all the table's scores (scipy.stats.trim_mean(x, 0.25): a quarter cut at each end), less swayed by
one lucky or broken seed than the mean and less coarse than the median. Their 95 % confidence
intervals come from a stratified bootstrap: every resample draws the seeds again with replacement
within each task separately (scipy.stats.bootstrap with one sample per task, percentile intervals),
with a fixed random state so that a report is reproducible. The performance profile gives, for each
threshold tau, the fraction of all scores at or above tau, with the same bootstrap's band.
A configuration of a single seed has no interval (None).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence

import numpy as np

CONFIDENCE = 0.95
RESAMPLES = 2000
RANDOM_STATE = 20_260_101  # the bootstrap's seed: the same scores give the same intervals
PROFILE_TAUS = tuple(float(t) for t in range(0, 101, 2))  # finish % thresholds of the performance profile


def iqm(scores, axis=None) -> float | np.ndarray:
    """The interquartile mean: the mean of the scores left after cutting 25 % from each end."""
    from scipy.stats import trim_mean

    return trim_mean(np.asarray(scores, dtype=float), 0.25, axis=axis)


def _pooled(statistic: Callable) -> Callable:
    """A statistic of all tasks' scores together, vectorised as scipy.stats.bootstrap calls it."""

    def pooled(*samples, axis=-1):
        return statistic(np.concatenate(samples, axis=axis), axis=axis)

    return pooled


def stratified_ci(samples: Sequence[Sequence[float]], statistic: Callable) -> tuple[float, float] | None:
    """The 95 % stratified-bootstrap interval of statistic(all scores, axis); samples: one per task."""
    from scipy.stats import bootstrap

    arrays = tuple(np.asarray(s, dtype=float) for s in samples)
    if not arrays or min(len(a) for a in arrays) < 2:
        return None
    with warnings.catch_warnings():  # equal scores give a zero-width interval, which is the right answer
        warnings.simplefilter("ignore")
        result = bootstrap(arrays, _pooled(statistic), n_resamples=RESAMPLES, confidence_level=CONFIDENCE,
                           method="percentile", vectorized=True, paired=False,
                           rng=np.random.default_rng(RANDOM_STATE))
    low, high = result.confidence_interval
    return float(low), float(high)


def _mean(x, axis=None):
    return np.mean(x, axis=axis)


def aggregates(per_task: dict[str, Sequence[float]]) -> dict:
    """IQM and mean of every score of a configuration, each with its interval: {"iqm": {value, ci}, ...}."""
    samples = list(per_task.values())
    scores = np.concatenate([np.asarray(s, dtype=float) for s in samples]) if samples else np.array([])
    if not len(scores):
        return {"iqm": None, "mean": None}
    return {name: {"value": float(statistic(scores)), "ci": stratified_ci(samples, statistic)}
            for name, statistic in (("iqm", iqm), ("mean", _mean))}


def performance_profile(per_task: dict[str, Sequence[float]], taus: Sequence[float] = PROFILE_TAUS) -> dict:
    """{tau, fraction, low, high}: the share of scores >= each tau and its band (None for one seed)."""
    samples = [np.asarray(s, dtype=float) for s in per_task.values()]
    scores = np.concatenate(samples)
    profile = {"tau": list(taus), "fraction": [float(np.mean(scores >= tau)) for tau in taus],
               "low": [], "high": []}
    for tau in taus:
        ci = stratified_ci(samples, lambda x, axis=None, tau=tau: np.mean(x >= tau, axis=axis))
        profile["low"].append(None if ci is None else ci[0])
        profile["high"].append(None if ci is None else ci[1])
    return profile
