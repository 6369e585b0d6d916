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
    assert tote_bit.fitted_direction(codes, kind) == pytest.approx([1.0, 0.0])


def test_separation_of_apart_and_mixed_kinds():
    kind = np.array([True, True, True, False, False, False])
    apart = tote_bit.separation(np.array([3.0, 4.0, 5.0, 0.0, 1.0, 2.0]), kind)
    assert apart["auc"] == 1.0
    assert apart["gap"] == pytest.approx(3.0)
    assert apart["gap_in_sd"] == pytest.approx(3.0)  # within-kind sd 1
    mixed = tote_bit.separation(np.array([0.0, 1.0, 2.0, 0.0, 1.0, 2.0]), kind)
    assert mixed["auc"] == 0.5 and mixed["gap"] == 0.0
