"""Statistics of the robot table: Wilson intervals for rates, means with intervals."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ((0, 1) for no trials)."""
    if trials == 0:
        return 0.0, 1.0
    ci = stats.binomtest(successes, trials).proportion_ci(confidence_level=confidence,
                                                          method="wilson")
    return float(ci.low), float(ci.high)


def mean_interval(values: list[float], confidence: float = 0.95) -> tuple[float, float, float]:
    """Mean and its t interval; (nan, nan, nan) for no values."""
    if not values:
        return math.nan, math.nan, math.nan
    array = np.asarray(values, dtype=float)
    mean = float(array.mean())
    if len(array) < 2:
        return mean, mean, mean
    half = float(stats.sem(array) * stats.t.ppf((1 + confidence) / 2, len(array) - 1))
    return mean, mean - half, mean + half


def fisher_exact(events_a: int, trials_a: int, events_b: int, trials_b: int) -> float:
    """Two-sided Fisher's exact test p-value of two event rates (double picks per attempt)."""
    table = [[events_a, trials_a - events_a], [events_b, trials_b - events_b]]
    return float(stats.fisher_exact(table, alternative="two-sided").pvalue)


def mann_whitney(values_a: list[float], values_b: list[float]) -> float:
    """Two-sided Mann-Whitney U p-value (sealed cups per lifted grasp); nan if one is empty."""
    if not values_a or not values_b:
        return math.nan
    return float(stats.mannwhitneyu(values_a, values_b, alternative="two-sided").pvalue)


def fisher_greater(events_a: int, trials_a: int, events_b: int, trials_b: int) -> float:
    """One-sided Fisher's exact test p-value that rate a exceeds rate b."""
    table = [[events_a, trials_a - events_a], [events_b, trials_b - events_b]]
    return float(stats.fisher_exact(table, alternative="greater").pvalue)


def _likely_counts(rate: float, trials: int) -> tuple[np.ndarray, np.ndarray]:
    """The counts of a binomial that hold all but 1e-12 of its mass, and their pmf."""
    top = int(stats.binom.isf(1e-12, trials, rate)) + 1
    counts = np.arange(min(top, trials) + 1)
    return counts, stats.binom.pmf(counts, trials, rate)


def fisher_power(base_rate: float, new_rate: float, base_trials: int, new_trials: int,
                 alpha: float = 0.05) -> float:
    """Probability that the one-sided Fisher test (new > base) rejects at `alpha` when the
    two counts are binomial with these rates: exact, summed over the likely outcomes.

    Given the total t of events, Fisher's test is the hypergeometric tail, so it rejects
    exactly when the new count reaches a threshold c(t); the sum runs over (base, new)."""
    base, base_pmf = _likely_counts(base_rate, base_trials)
    new, new_pmf = _likely_counts(new_rate, new_trials)
    totals = np.arange(base[-1] + new[-1] + 1)
    threshold = np.full(len(totals), new_trials + 1)
    population = base_trials + new_trials
    for t in totals:
        x = np.arange(max(0, t - base_trials), min(t, new_trials) + 1)
        tail = stats.hypergeom.sf(x - 1, population, t, new_trials)
        hits = x[tail <= alpha]
        if len(hits):
            threshold[t] = hits[0]
    reject = new[None, :] >= threshold[base[:, None] + new[None, :]]
    return float((base_pmf[:, None] * new_pmf[None, :] * reject).sum())


def detectable_rate(base_rate: float, trials: int, alpha: float = 0.05,
                    power: float = 0.8) -> float:
    """The smallest rate a model may rise to from `base_rate` that a one-sided Fisher test
    on `trials` attempts each detects with probability `power` (bisection to 1e-4)."""
    low, high = base_rate, 1.0
    while high - low > 1e-4:
        mid = (low + high) / 2
        low, high = (low, mid) if fisher_power(base_rate, mid, trials, trials, alpha) >= power \
            else (mid, high)
    return high
