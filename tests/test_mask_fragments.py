"""The mask classes and bag fates of experiments/mask_fragments.py, on hand-made masks."""

import importlib.util

import numpy as np

from picksim.provenance import ROOT

spec = importlib.util.spec_from_file_location(
    "mask_fragments", ROOT / "experiments" / "mask_fragments.py")
fragments = importlib.util.module_from_spec(spec)
spec.loader.exec_module(fragments)


def two_bags() -> tuple[np.ndarray, list[np.ndarray]]:
    """Bag 0 at columns 0-39, a joined pack (bag 1) at 41-120 whose seal is at column 80."""
    items = np.zeros((2, 20, 128), bool)
    items[0, :, 0:40] = True
    items[1, :, 41:121] = True
    halves = [np.zeros((20, 128), bool), np.zeros((20, 128), bool)]
    halves[0][:, 41:81] = True
    halves[1][:, 81:121] = True
    return items, halves


def box(lo: int, hi: int) -> np.ndarray:
    mask = np.zeros((20, 128), bool)
    mask[:, lo:hi] = True
    return mask


def test_each_kind_of_mask_is_told_apart():
    items, halves = two_bags()
    assert fragments.mask_kind(box(0, 40), items, halves) == "whole"
    assert fragments.mask_kind(box(0, 81), items, halves) == "merge"  # 100 % and 50 %
    assert fragments.mask_kind(box(41, 81), items, halves) == "compartment"
    assert fragments.mask_kind(box(0, 15), items, halves) == "part"
    assert fragments.mask_kind(box(121, 128), items, halves) == "other"  # background


def test_a_bag_is_whole_before_merged_and_missed_only_where_no_mask_touches_it():
    items, halves = two_bags()
    merge, part = box(0, 81), box(100, 110)
    masks = np.stack([merge, part])
    kinds = [fragments.mask_kind(m, items, halves) for m in masks]
    assert fragments.bag_fate(items[0], masks, kinds) == "in a merge"
    assert fragments.bag_fate(items[1], masks[1:], kinds[1:]) == "only in parts"
    assert fragments.bag_fate(items[0], masks[1:], kinds[1:]) == "missed"
    whole = np.stack([merge, box(0, 40)])
    kinds = [fragments.mask_kind(m, items, halves) for m in whole]
    assert fragments.bag_fate(items[0], whole, kinds) == "whole"
