"""The measures of experiments/draw_response.py on hand-made codes and reads."""

import importlib.util

import numpy as np
import pytest

from picksim.provenance import ROOT

spec = importlib.util.spec_from_file_location("draw_response",
                                              ROOT / "experiments" / "draw_response.py")
draw_response = importlib.util.module_from_spec(spec)
spec.loader.exec_module(draw_response)


def test_the_kinds_codes_sit_at_0_and_1_and_a_move_across_the_step_does_not_count():
    singles, two_packs = np.array([1.0, 0.0, 0.0]), np.array([1.0, 2.0, 0.0])
    z = np.array([singles, two_packs, [1.0, 1.0, 5.0], [0.0, 3.0, 0.0]])
    assert draw_response.step_position(z, singles, two_packs) == pytest.approx([0, 1, 0.5, 1.5])


def test_a_read_that_follows_t_in_every_tote_is_explained_by_it_whatever_each_totes_level():
    rng = np.random.default_rng(0)
    ts = [rng.normal(size=16) for _ in range(5)]
    ys = [0.3 * t + level for t, level in zip(ts, (0.0, 0.2, 0.5, 0.7, 0.9), strict=True)]
    fit = draw_response.within_tote_fit(ts, ys)
    assert fit["slope"] == pytest.approx(0.3, abs=1e-4) and fit["r2"] == pytest.approx(1.0)


def test_totes_that_differ_in_both_t_and_level_make_no_within_tote_slope():
    # Across totes y rises with t, within each it is noise: the pooled slope must not see it.
    rng = np.random.default_rng(1)
    ts = [rng.normal(size=64) + shift for shift in (0.0, 5.0, 10.0)]
    ys = [rng.normal(size=64) + shift for shift in (0.0, 5.0, 10.0)]
    fit = draw_response.within_tote_fit(ts, ys)
    assert abs(fit["slope"]) < 0.3 and fit["r2"] < 0.05


def test_constant_draws_give_no_slope_and_no_explained_share():
    fit = draw_response.within_tote_fit([np.zeros(4)], [np.arange(4.0)])
    assert np.isnan(fit["slope"]) and fit["r2"] == 0.0


def test_the_response_is_binned_by_position_with_open_ends_and_empty_bins():
    t = np.array([-0.5, 0.1, 0.3, 0.35, 2.0])
    y = np.array([1.0, 0.8, 0.4, 0.2, 0.0])
    rows = draw_response.binned_response(t, y)
    assert [r["draws"] for r in rows] == [2, 2, 0, 0, 1]
    assert rows[0]["t_from"] is None and rows[-1]["t_to"] is None
    assert rows[0]["mean"] == pytest.approx(0.9) and rows[1]["mean"] == pytest.approx(0.3)
    assert rows[2]["mean"] is None
