"""The seam kinds of experiments/spread_where_ambiguous.py, on hand-made label maps."""

import importlib.util

import numpy as np

from picksim.provenance import ROOT

spec = importlib.util.spec_from_file_location(
    "spread_where_ambiguous", ROOT / "experiments" / "spread_where_ambiguous.py")
spread = importlib.util.module_from_spec(spec)
spec.loader.exec_module(spread)


def three_bags():
    """Bag 1 long along x; bag 2 after it along x (1 px gap); bag 3 beside it along y."""
    parts = np.zeros((64, 128), int)
    parts[10:30, 10:60] = 1
    parts[10:30, 61:111] = 2
    parts[31:51, 10:60] = 3
    return parts


def test_a_bag_along_the_long_axis_is_end_to_end_and_one_across_it_side_by_side():
    parts = three_bags()
    assert spread.lie_end_to_end(parts == 1, parts == 2)
    assert not spread.lie_end_to_end(parts == 1, parts == 3)


def test_seams_are_told_apart_by_item_height_and_direction():
    parts = three_bags()
    flat = np.zeros(parts.shape)
    places = spread.seam_pixels(parts, flat, {1: 1, 2: 2, 3: 3})
    assert places["flush_end"][10:30, 58:63].any() and places["flush_side"][28:33, 10:60].any()
    assert not places["seal"].any() and not places["step"].any()
    packed = spread.seam_pixels(parts, flat, {1: 1, 2: 1, 3: 3})  # 1 and 2 one pack
    assert packed["seal"][10:30, 58:63].any() and not packed["flush_end"].any()
    raised = flat.copy()
    raised[parts == 3] = 0.03
    stepped = spread.seam_pixels(parts, raised, {1: 1, 2: 2, 3: 3})
    assert stepped["step"][28:33, 10:60].any() and not stepped["flush_side"].any()
