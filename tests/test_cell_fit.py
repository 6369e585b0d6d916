"""The leak fit and the claims judgements, on hand-made numbers with known answers."""

import numpy as np
import pytest
from cell_fit import cell_with, fit, fit_line
from claims import Run, claims, fewer_cups, fewer_doubles

from picksim.errors import UsageError


def test_the_line_meets_the_target_where_it_should():
    values = np.array([6.0, 8.0, 10.0])
    means = 7.0 - 0.25 * values  # 5.5, 5.0, 4.5: 4.76 at 8.96
    assert fit_line(values, means, np.full(3, 0.1), 4.76) == pytest.approx(8.96)
    with pytest.raises(UsageError, match="do not fall"):
        fit_line(values, 4.0 + 0.1 * values, np.full(3, 0.1), 4.76)


def test_the_bootstrap_interval_holds_the_value_and_narrows_with_more_episodes():
    rng = np.random.default_rng(0)

    def episodes(mean, n):
        return [rng.normal(mean, 1.0, 10) for _ in range(n)]
    values = [6.0, 10.0]
    few = fit(values, [episodes(5.5, 10), episodes(4.5, 10)], 5.0, np.random.default_rng(1))
    many = fit(values, [episodes(5.5, 200), episodes(4.5, 200)], 5.0, np.random.default_rng(1))
    for found in (few, many):
        lo, hi = found["ci95"]
        assert lo < found["value"] < hi
    assert many["ci95"][1] - many["ci95"][0] < few["ci95"][1] - few["ci95"][0]
    assert many["value"] == pytest.approx(8.0, abs=0.5)


def test_a_fitted_cell_has_its_one_leak_only():
    cell = cell_with("edge", 0.01)
    assert cell.leaks.edge_leak_length == 0.01 and cell.leaks.film_crease_density == 0.0
    with pytest.raises(UsageError, match="edge_leak_length"):
        cell_with("edge", 0.5)


def run(doubles, attempts, cups):
    return Run({"double_picks": doubles, "attempts": attempts, "dpr": doubles / attempts,
                "dpr_ci95": [0.0, 1.0], "mean_sealed_cups": float(np.mean(cups)),
                "sealed_cups_ci95": [0.0, 9.0]}, list(cups))


def test_the_tests_are_one_sided():
    assert fewer_doubles(run(1, 500, [5]), run(20, 500, [5])) < 0.001
    assert fewer_doubles(run(20, 500, [5]), run(1, 500, [5])) > 0.99
    low, high = [4, 5] * 100, [6, 7] * 100
    assert fewer_cups(run(0, 1, low), run(0, 1, high)) < 0.001
    assert fewer_cups(run(0, 1, high), run(0, 1, low)) > 0.99


def test_each_claim_is_judged_on_its_own_runs():
    """A cell where erosion works and the latents do not: the verdicts say so claim by claim."""
    cups = [5, 4, 6, 5] * 60
    runs = {"maskrcnn": run(20, 500, cups), "maskrcnn-erode2": run(8, 500, [c - 1 for c in cups]),
            "maskrcnn-erode3": run(4, 500, [c - 2 for c in cups])}
    runs |= {n: run(21, 500, cups) for n in ("latent-p0.9", "latent-conv-p0.9",
                                             "latent-placed-p0.9", "latent-spatial-p0.9")}
    verdicts = {c.text: c.judge(runs)[0] for c in claims()}
    assert verdicts["MaskRCNN double-picks within the real cell's band (2-8 %)"]
    assert verdicts["MaskRCNN seals 4-6 cups per lift (the real cell: 4.76)"]
    assert verdicts["eroding MaskRCNN's masks 3 px lowers its double picks"]
    assert verdicts["eroding MaskRCNN's masks 2 px costs sealed cups"]
    assert not verdicts["latent (p = 0.9) double-picks less than MaskRCNN"]
    assert verdicts["latent seals at least MaskRCNN's cups less 0.1"]
    assert not verdicts["latent-placed double-picks less than MaskRCNN eroded 2 px, at no "
                        "fewer cups"]
