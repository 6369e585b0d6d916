import math

import pytest

from picksim.bench.stats import mean_interval, wilson_interval


def test_wilson_by_hand():
    # 4 of 100 at 95 %: centre (k + z^2/2) / (n + z^2), the textbook figures.
    z = 1.959963984540054
    n, k = 100, 4
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(centre - half) and hi == pytest.approx(centre + half)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    assert wilson_interval(0, 50)[0] == 0.0


def test_mean_interval():
    mean, lo, hi = mean_interval([4.0, 5.0, 6.0])
    assert mean == 5.0 and lo < 5.0 < hi
    assert math.isnan(mean_interval([])[0])


def test_fisher_on_known_tables():
    from scipy import stats

    from picksim.bench.stats import fisher_exact, mann_whitney
    # Fisher's tea-tasting table: 3 of 4 right against 1 of 4, p = 0.486.
    assert fisher_exact(3, 4, 1, 4) == pytest.approx(0.4857142857)
    assert fisher_exact(11, 250, 2, 244) == pytest.approx(
        stats.fisher_exact([[11, 239], [2, 242]]).pvalue)
    assert fisher_exact(0, 10, 0, 10) == 1.0
    assert mann_whitney([5, 6, 7, 8], [1, 2, 3, 4]) < 0.05
    assert math.isnan(mann_whitney([], [1.0]))
