"""The separation measures of experiments/tote_bit.py on hand-made codes."""

import importlib.util

import numpy as np
import pytest

from picksim.provenance import ROOT

spec = importlib.util.spec_from_file_location("tote_bit", ROOT / "experiments" / "tote_bit.py")
tote_bit = importlib.util.module_from_spec(spec)
spec.loader.exec_module(tote_bit)


def test_direction_points_from_singles_to_two_packs():
    codes = np.array([[0.0, 1.0], [0.0, -1.0], [2.0, 1.0], [2.0, -1.0]])
    kind = np.array([False, False, True, True])
    assert tote_bit.lda_direction(codes, kind, 0.1) == pytest.approx([1.0, 0.0])


def test_the_discriminant_discounts_a_noisy_dimension_the_mean_step_follows():
    # The kinds differ by 1 in a quiet dimension and, by chance, by 2 in a noisy one: the
    # discriminant weighs the quiet one, the plain step between means the noisy one.
    rng = np.random.default_rng(0)
    kind = np.arange(400) % 2 == 0
    codes = np.stack([kind + 0.1 * rng.standard_normal(400),
                      2.0 * kind + 10.0 * rng.standard_normal(400)], axis=1)
    w = tote_bit.lda_direction(codes, kind, 0.01)
    assert abs(w[0]) > 0.9 and w[0] > 0


def test_cross_validation_picks_little_shrinkage_where_the_noise_is_uneven():
    rng = np.random.default_rng(1)
    kind = np.arange(200) % 2 == 0
    codes = np.stack([kind + 0.1 * rng.standard_normal(200),
                      *(10.0 * rng.standard_normal(200) for _ in range(5))], axis=1)
    assert tote_bit.chosen_shrinkage(codes, kind) <= 0.1


def test_prior_draws_all_on_one_side_or_half_each():
    direction = np.array([1.0, 0.0])
    narrow = tote_bit.two_pack_side_share(np.array([[3.0, 0.0]]), np.array([[0.01, 1.0]]),
                                          direction, 0.0, np.random.default_rng(0))
    assert narrow.tolist() == [1.0]
    wide = tote_bit.two_pack_side_share(np.zeros((200, 2)), np.ones((200, 2)), direction, 0.0,
                                        np.random.default_rng(0))
    assert 0.45 < wide.mean() < 0.55


def test_separation_of_apart_and_mixed_kinds():
    kind = np.array([True, True, True, False, False, False])
    apart = tote_bit.separation(np.array([3.0, 4.0, 5.0, 0.0, 1.0, 2.0]), kind)
    assert apart["auc"] == 1.0
    assert apart["gap"] == pytest.approx(3.0)
    assert apart["gap_in_sd"] == pytest.approx(3.0)  # within-kind sd 1
    mixed = tote_bit.separation(np.array([0.0, 1.0, 2.0, 0.0, 1.0, 2.0]), kind)
    assert mixed["auc"] == 0.5 and mixed["gap"] == 0.0
