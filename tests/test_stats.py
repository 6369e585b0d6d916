import math

import pytest

from picksim.stats import mean_interval, wilson_interval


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
