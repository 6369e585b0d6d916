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
